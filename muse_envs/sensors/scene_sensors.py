"""Adapters from a live MuJoCo scene to the acoustic and radar physics cores.

- :func:`acoustic_sources`: the episode's ringing phones as :class:`AcousticSource` (position of the phone
  body now, its :class:`Ringtone`, and the fabric layers lying over it NOW, so lifting a towel off the
  phone raises the level).
- :class:`RadarSceneModel` / :func:`radar_scatterers`: every visible surface (the placed objects, a finite
  table patch, the basket and the hand) as physical-optics facets (``sensors.scattering``), sampled once
  per geom in its local frame and moved with ``data.geom_xpos`` / ``geom_xmat`` at each read, with their
  image paths via the table and the boxes' floors and walls, and the two-way loss of the walls and cloth
  between the radar and each point (opaque items hide what lies behind them).
- :class:`GatedRadarImager`: the env's radar map, range-compensated and gated per pixel to the box
  volume above the table (WORKSPACE_Z_M), beamformed only at the pixels the RGB warp reads.
- :func:`mic_pose`, :func:`radar_pose`: the sensors' poses on the rig (``muse_envs.scene.builder``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from muse_envs.objects import BOX_OUTER
from muse_envs.scene import builder as _builder
from muse_envs.scene.builder import MIC_OFFSET, RIG_ROT, TABLE_HALF, TABLE_TOP_Z, rig_point
from muse_envs.sensors.acoustic import AcousticSource, Ringtone
from muse_envs.sensors import scattering as _scattering
from muse_envs.sensors.boxes import (LEAN_TOP_M, WARP_LIMIT_PER_M, bend_facets, draw_box_builds, draw_box_shapes,
                                     mirror_warp, panel_patches, patch_facets)
from muse_envs.sensors.beamforming import DB_FLOOR_POWER, PixelBeamformer, SensorGrid, SensorPose, power_to_db
from muse_envs.sensors.geometry import facet_curvatures, sample_geom_facets
from muse_envs.sensors.kernels import (back_project_max, covering_layer_count, group_cache_hits, lit_facets,
                                      occluder_frames, occluder_overlaps, place_samples, segment_losses, tile_overlaps,
                                      wall_losses)
from muse_envs.sensors.materials import (BOX_FLOOR_ON_TABLE, DENSE_BOARD, MATERIALS, board_surface, floor_surface,
                                         material)
from muse_envs.sensors.radar import MmWaveRadar, RadarConfig, Scatterers
from muse_envs.sensors.scattering import ScatteringModel

G = mujoco.mjtGeom
# Cached radar profiles are reused while every relevant geom stays within this of its cached pose
# (metres for positions, unitless for rotation-matrix entries): 2e-5 m of path is 1.4 deg of 60 GHz phase.
POSE_TOL = 1e-5
# Wall-loss slab test: boxes shrunk by 0.1 mm, and a point within 0.1 mm of a box (on its surface) not
# behind it, as geometry.segments_cross_boxes's default: a wall's own scatterers are not behind that wall.
SLAB_INSET_M = 1e-4
TILE_M = 0.1  # table tiles (10 x 10 cm, 25 cells) whose shadow losses are cached separately

# Surface facets of object geoms: 2 cm on flat faces, at most sqrt(r lambda / 2) round a cylinder (9 mm on a
# can) and sqrt(r lambda / 4) on doubly curved surfaces (geometry.sample_geom_facets). Each facet carries its
# physical-optics integral to second order in its size (sensors.scattering: its surface's curvatures and
# each leg's spherical wavefront, in sub-cells where that phase exceeds 0.05 rad), so the facets' sum
# follows the surface integral in the near field (tests/sensors/test_scattering.py checks it against a
# lambda / 8-sampled integral on a box scene).
OBJECT_SPACING_M = 0.02
# The table top: 2 cm facets of the same kind (its own facets' sum is the table's PO integral; after the
# empty-table background is subtracted only the table cells whose path a wall or an item changed remain).
TABLE_SPACING_M = 0.02
# Table points farther than the range gate's far edge plus this margin are dropped: the Hann-windowed range
# DFT's sidelobes are below -31 dB two bins (7.5 cm) away, so they cannot reach the gated bins.
RANGE_MARGIN_M = 0.1
TABLE_GEOM = "table"  # the collision plane (its size is the table top's half extent)
BASKET_PREFIX = "basket_"
COVER_GAP_M = 0.03  # a fabric geom counts as lying over a sound source when it starts <= 3 cm above it
# Real boxes (``sensors.boxes``): each box panel warped and each wall leaning, drawn per scene, for the
# radar's facets and mirror faces. False: flat, square panels (an ablation).
BOX_SHAPES = True
# Each box's own board (``sensors.boxes.draw_box_builds``: C-flute calipers and pitch drawn in their cited
# ranges, the ITU-R P.2040-3 cellulose liners). True: every box of the previous fixed 5.0 mm stack of
# 2.5 - 0.15j liners (``materials.DENSE_BOARD``, -7.2 dB at normal incidence: the upper bound there, not at
# the corners' oblique incidences).
BOARD_DENSE = False
# Box corners as boxes have them (``sensors.boxes``), each an ablation when False: the floor's minor flaps
# one caliper above the major ones, the glued manufacturer's joint at one vertical corner, the faces flat
# only up to a fold radius (one caliper) short of the folds.
BOX_FLAPS = True
BOX_GLUE_JOINT = True
BOX_FOLD_RADII = True
# Multi-bounce paths inside a box (``scattering.double_image_facets`` and the walls' mirrors of their own
# box): its inner corners (wall-wall, wall-wall-floor) and an item's corners with a wall and the floor.
# False: single bounces only, the inner walls mirroring only the items (an ablation).
CORNER_PATHS = True


def mic_pose() -> SensorPose:
    """The microphone array on the rig (origin = array centre, columns = right, up, forward)."""
    return SensorPose(origin=rig_point(MIC_OFFSET), rotation=RIG_ROT)


def radar_pose() -> SensorPose:
    """The radar's virtual-array centre on its bracket (columns = right, up, forward; builder.RADAR_POS /
    RADAR_ROT, read at call time)."""
    return SensorPose(origin=np.array(_builder.RADAR_POS, dtype=float), rotation=np.array(_builder.RADAR_ROT))


# ---------------------------------------------------------------------------------------- acoustic
# Spectra of SoundSource kinds: (fundamental Hz, partials). "ringtone": the phone's harmonic ringtone
# (acoustic.Ringtone's default, 1-4 kHz). "beep": a kitchen timer's piezo buzzer, a disc driven at its
# resonance (piezo transducers resonate at ~2-4 kHz; 3.2 kHz is a common part) with a square wave whose odd
# harmonics (9.6 kHz up) fall above the analysed 1-4 kHz band: one tone in band.
SOUND_KINDS: dict[str, tuple[float, tuple[int, ...]]] = {"ringtone": (200.0, tuple(range(5, 21))),
                                                         "beep": (3200.0, (1,))}


def ringtone_of(source) -> Ringtone:
    """A :class:`Ringtone` from a task's ``SoundSource`` (spectrum of its kind, level at 1 m, pulse period,
    on time, start)."""
    try:
        f0, partials = SOUND_KINDS[source.kind]
    except KeyError:
        raise ValueError(f"unknown sound source kind {source.kind!r}; known: {sorted(SOUND_KINDS)}") from None
    return Ringtone(fundamental_hz=f0, harmonics=partials, level_db_spl_1m=float(source.level_db),
                    period_s=float(source.period_s), on_s=float(source.on_s), start_s=float(source.start_s))


def _geom_half_extent(model: mujoco.MjModel, g: int) -> np.ndarray:
    """(3,) half sizes of the geom's oriented bounding box in its own frame."""
    t, s = int(model.geom_type[g]), model.geom_size[g]
    if t == G.mjGEOM_BOX or t == G.mjGEOM_ELLIPSOID:
        return s[:3].copy()
    if t == G.mjGEOM_SPHERE:
        return np.full(3, s[0])
    if t == G.mjGEOM_CYLINDER:
        return np.array([s[0], s[0], s[1]])
    if t == G.mjGEOM_CAPSULE:
        return np.array([s[0], s[0], s[1] + s[0]])
    # Meshes and others: MuJoCo's bounding-box half sizes (geom_aabb[3:]).
    return model.geom_aabb[g, 3:].copy()


def covering_layers(env, point: np.ndarray) -> int:
    """Fabric layers lying over ``point`` (3,) world m now: the acoustic layers of every placed geom
    whose xy footprint (its oriented bounding box, seen from above) contains the point's xy and that lies
    on it (the vertical through the point enters the geom at most COVER_GAP_M above the point). A towel's
    folded centre counts 2 (materials.py), a flap or sleeve 1."""
    gs, half, layer_count = _covering_table(env)
    if len(gs) == 0:
        return 0
    d = env.data
    # The vertical line through the point against each geom's box, in its frame (kernels.covering_layer_count):
    # exact for tilted (draped) flaps too. It lies over the source only if it enters the geom no more than
    # COVER_GAP_M above the point (a towel held 10 cm above the phone no longer muffles it as a layer lying
    # on it does; the spec's insertion loss is for fabric over the source).
    return int(covering_layer_count(np.asarray(point, dtype=np.float64), d.geom_xpos[gs], d.geom_xmat[gs], half,
                                    layer_count, COVER_GAP_M))


def _covering_table(env) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(geoms (G,), half extents (G, 3), acoustic layers (G,)) of :func:`_covering_geoms`, kept per episode."""
    cached = getattr(env.scene, "_covering_table_cache", None)
    if cached is not None and cached[0] is env.episode:
        return cached[1]
    gs = np.asarray(_covering_geoms(env), dtype=int)
    table = (gs, np.array([_geom_half_extent(env.model, int(g)) for g in gs]).reshape(-1, 3),
             np.array([material(env.scene.geom_material[g]).acoustic_layers for g in gs], dtype=int))
    env.scene._covering_table_cache = (env.episode, table)
    return table


def _covering_geoms(env) -> list[int]:
    """Geoms of placed instances whose material has acoustic layers (the fabrics)."""
    out = []
    for inst in env.episode.placements:
        for g in env.scene.instance_geoms[inst]:
            if material(env.scene.geom_material[g]).acoustic_layers > 0:
                out.append(int(g))
    return out


def acoustic_sources(env) -> list[AcousticSource]:
    """The episode's sound sources as the microphone array sees them now.

    Position: the source body's position (the phone's body frame sits on its base; the speaker is at the
    body centre, 4 mm up). Layers: :func:`covering_layers` at that point.
    """
    out = []
    for src in env.episode.hidden.sound_sources:
        body = env.scene.instance_body[src.instance]
        geoms = env.scene.instance_geoms[src.instance]
        pos = env.data.geom_xpos[geoms[0]].copy() if len(geoms) else env.data.xpos[body].copy()
        out.append(AcousticSource(pos, ringtone=ringtone_of(src), covering_layers=covering_layers(env, pos)))
    return out


# ---------------------------------------------------------------------------------------- radar
def _gain(loss_db: np.ndarray) -> np.ndarray:
    """Field amplitude factor 10^(-L/20) of a two-way loss (dB); 0 behind an opaque item (L = inf)."""
    finite = np.isfinite(loss_db)
    return np.where(finite, 10 ** (-np.where(finite, loss_db, 0.0) / 20), 0.0)


@dataclass
class _GeomSamples:
    """One geom's surface facets in its local frame, fixed for the life of the env."""

    points: np.ndarray  # (n, 3) m, geom frame (facet centres)
    normals: np.ndarray  # (n, 3), geom frame
    tangents: np.ndarray  # (n, 3), geom frame
    du: np.ndarray  # (n,) m facet side along the tangent
    dv: np.ndarray  # (n,) m facet side along normal x tangent
    curv: np.ndarray  # (n, 3) 1/m: normal curvatures along the tangent and normal x tangent, geodesic one
    phase: np.ndarray  # (n,) rad: the fixed phase of each facet's diffuse part (one seed per geom)


# The radar surfaces of every material (reflection and transmission tables, roughness), built once.
SCATTERING = ScatteringModel({**{name: m.radar for name, m in MATERIALS.items()}, "box_floor": BOX_FLOOR_ON_TABLE})
# Wall mirrors of a box (objects._build_box): the inner face of each wall geom, (part, axis, sign); the
# floor's top face mirrors every facet above it (its own walls too), the walls only the items in the box.
BOX_FLOOR = ("bottom", 2, 1.0)
BOX_WALLS = (("front", 1, 1.0), ("back", 1, -1.0), ("left", 0, 1.0), ("right", 0, -1.0))
PANEL_PARTS = ("bottom", "front", "back", "left", "right")


class RadarSceneModel:
    """The radar's view of a live scene: scatterers of every visible surface, with wall losses.

    Which geoms: the geoms of the episode's placed instances, the basket walls and the hand (all
    primitives), plus a finite table patch (the table's collision plane is infinite for MuJoCo's
    renderer-free code, so its extent ``TABLE_HALF`` is sampled directly). The floor (1.3 m+ away, beyond
    the 0.9 m range gate) and the parking shelf (outside every frustum) are left out.

    Echoes: each geom is cut into physical-optics facets (``geometry.sample_geom_facets``), and each lit
    facet's amplitude (coherent PO integral x Beckmann factor, plus its diffuse part) follows from its
    material's 60 GHz layer stack and roughness at its incidence (``scattering.ScatteringModel``); the
    placed objects' and the basket's facets also echo via the table top, each box's floor (board lying on
    the table) and, for the items in a box, its inner walls (image paths; not the hand's), and via two of a
    box's faces (its inner corners, an item's corner with a wall and the floor: ``CORNER_PATHS``), the
    radar's field carried through every bounce (``scattering.POLARISATION_CARRIED``). Boxes are built as
    real ones (``sensors.boxes``): each of its own drawn C-flute board (``BOARD_DENSE`` the previous fixed
    one), its panels warped and its walls leaning (``BOX_SHAPES``), the floor's flaps (``BOX_FLAPS``), the
    glued joint (``BOX_GLUE_JOINT``) and the faces flat only up to a fold radius short of the folds
    (``BOX_FOLD_RADII``), drawn per scene; visibility and wall losses use the model's flat slabs, echoes the
    real shapes.
    An image path's loss is that of each of its legs (half the facet's direct two-way loss, then every
    segment radar -> bounce -> ... -> facet through the occluders, ``kernels.segment_losses``).

    Wall losses: ``radar.two_way_wall_loss_db`` over the oriented bounding boxes of those geoms, each with
    its material's one-way transmission loss at the incidence of the radar's ray on its slab face
    (a box's board 0.4-1.1 dB at normal incidence; cloth ~1 dB; plastic sheet 0.3 dB), or
    np.inf for opaque stacks (metal, water, wood, the hand), which hides what lies behind them. Cylinders,
    capsules and spheres are represented by their bounding boxes here (a few mm too large at the corners).

    Background: :meth:`table_scatterers` is the empty table; the env captures it at reset and subtracts
    it from every frame (spec: "subtract an empty-scene capture"). Because the range profile is linear in
    the scatterers, frame - background = profile(objects) + profile(table points whose path changed,
    with amplitude a (10^(-L/20) - 1)) + noise - background noise, exactly; :meth:`residual_scatterers`
    returns those scatterers, so a read costs the objects plus the shadowed table cells instead of the
    whole table (tests/sensors/test_scene_physics.py checks the identity against the full computation).
    """

    def __init__(self, env, config: RadarConfig | None = None, object_spacing_m: float = OBJECT_SPACING_M,
                 table_spacing_m: float = TABLE_SPACING_M) -> None:
        self.env = env
        self.config = config or RadarConfig()
        self.pose = radar_pose()
        self.object_spacing_m = object_spacing_m
        # Read once: ablations flip the module's defaults before an env's model is built.
        self.box_shapes, self.corner_paths = BOX_SHAPES, CORNER_PATHS
        self.warp_limit_per_m, self.lean_top_m = WARP_LIMIT_PER_M, LEAN_TOP_M
        self.board_dense, self.flaps, self.glue_joint, self.fold_radii = (BOARD_DENSE, BOX_FLAPS, BOX_GLUE_JOINT,
                                                                          BOX_FOLD_RADII)
        self.carry_pol, self.divergence = _scattering.POLARISATION_CARRIED, _scattering.MIRROR_DIVERGENCE
        # The scene's surfaces: every material's, and each box's own board (``reset``).
        self.scattering = SCATTERING
        model = env.model
        self._samples: dict[int, _GeomSamples] = {}
        self._half = np.array([_geom_half_extent(model, g) for g in range(model.ngeom)])  # (ngeom, 3)
        # Each geom's radar surface (index into self.scattering; a box's geoms get its own board at reset) and,
        # for the wall-loss test, its slab axis (the thinnest one: a wall's loss is that of its layer stack
        # along the ray's incidence on that face).
        self._base_mat = np.array([SCATTERING.index[env.scene.geom_material[g]] for g in range(model.ngeom)])
        self._mat = self._base_mat.copy()
        self._slab_axis = np.argmin(self._half, axis=1)
        # The radar's E field direction, world (scattering.POLARISATION_SENSOR, read when the model is built).
        self._pol = self.pose.rotation @ _scattering.POLARISATION_SENSOR
        names = [model.geom(g).name for g in range(model.ngeom)]
        self._basket = [g for g, n in enumerate(names) if n.startswith(BASKET_PREFIX)]
        self._hand = [int(g) for g in env.hand.geom_ids] if hasattr(env.hand, "geom_ids") else \
            [g for g in range(model.ngeom) if env.scene.geom_material[g] == "robot"]
        self._hand = [g for g in self._hand if model.geom_type[g] != G.mjGEOM_MESH]
        self._table = self._table_patch(names.index(TABLE_GEOM), table_spacing_m)
        tp = self.pose.to_sensor(self._table.positions)
        tu, tv = tp[:, 0] / tp[:, 2], tp[:, 1] / tp[:, 2]
        # Tiles of the table for the shadow cache: (T, 5) u/v rectangle and farthest depth of each tile's cells.
        xy = self._table.positions[:, :2]
        cell = np.floor((xy - xy.min(axis=0)) / TILE_M).astype(int)
        _, self._tile_of = np.unique(cell[:, 0] * 10_000 + cell[:, 1], return_inverse=True)
        n_tiles = int(self._tile_of.max()) + 1
        self._tile_rects = np.array([[tu[self._tile_of == t].min(), tu[self._tile_of == t].max(),
                                      tv[self._tile_of == t].min(), tv[self._tile_of == t].max(),
                                      tp[self._tile_of == t, 2].max()] for t in range(n_tiles)])
        self._table_loss: np.ndarray | None = None
        self._groups: list[np.ndarray] = []
        self._stacks: dict[bytes, tuple] = {}  # stacked geom-frame samples per member set
        self._geoms: np.ndarray = np.zeros(0, dtype=int)
        self._reset_group_cache()
        self._episode = None  # the episode whose geoms are selected (radar_model re-selects on a new one)

    # -- geometry ---------------------------------------------------------------------------------
    def _table_patch(self, g: int, spacing: float) -> Scatterers:
        """The table top as 2 cm physical-optics facets (static: amplitudes computed once), kept where the
        range gate can see them."""
        model = self.env.model
        centre = model.geom_pos[g]
        hx, hy = TABLE_HALF
        x = np.arange(-hx + spacing / 2, hx, spacing) + centre[0]
        y = np.arange(-hy + spacing / 2, hy, spacing) + centre[1]
        gx, gy = (a.reshape(-1) for a in np.meshgrid(x, y))
        pts = np.column_stack([gx, gy, np.full(len(gx), centre[2])])
        r = np.linalg.norm(pts - self.pose.origin, axis=1)
        keep = r <= self.config.range_gate_m[1] + RANGE_MARGIN_M
        pts = pts[keep]
        nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
        tan = np.tile([1.0, 0.0, 0.0], (len(pts), 1))
        side = np.full(len(pts), spacing)
        phase = 2 * np.pi * np.random.default_rng(7919).random(len(pts))
        amp = SCATTERING.monostatic(pts, nrm, tan, side, side, np.full(len(pts), SCATTERING.index["table"]), phase,
                                    self.pose.origin, self._pol)
        # Omnidirectional points (zero normals): each facet's amplitude already holds its pattern.
        return Scatterers(pts, np.zeros_like(pts), amp, 0.0)

    def _geom_samples(self, g: int) -> _GeomSamples:
        s = self._samples.get(g)
        if s is None:
            model = self.env.model
            facets = sample_geom_facets(int(model.geom_type[g]), model.geom_size[g], self.object_spacing_m,
                                        self.config.wavelength_m)
            curv = facet_curvatures(int(model.geom_type[g]), model.geom_size[g], facets)
            phase = 2 * np.pi * np.random.default_rng(100_003 + g).random(len(facets[0]))
            s = _GeomSamples(*facets, curv, phase)
            self._samples[g] = s
        return s

    def reset(self) -> None:
        """Select this episode's geoms (placed instances, basket, hand) and clear the profile cache."""
        env = self.env
        self._episode = env.episode
        groups: list[np.ndarray] = []
        model = env.model
        for inst in env.episode.placements:
            # Visual-only meshes (a box's drawn shell) duplicate the collision primitives the radar samples.
            gs = [g for g in env.scene.instance_geoms[inst] if model.geom_type[g] != G.mjGEOM_MESH]
            groups.append(np.asarray(gs, dtype=int))
        groups += [np.asarray(self._basket, dtype=int), np.asarray(self._hand, dtype=int)]
        groups = [gr for gr in groups if len(gr)]
        self._geoms = np.array(sorted({int(g) for gr in groups for g in gr}), dtype=int)
        pos = {int(g): k for k, g in enumerate(self._geoms)}
        self._groups = [np.array([pos[int(g)] for g in gr]) for gr in groups]  # indices into self._geoms
        self._reset_group_cache()
        for g in self._geoms:
            self._geom_samples(int(g))
        self._stacks: dict[bytes, tuple] = {}
        # Image paths: every placed instance's and the basket's facets via the table top, each box's floor
        # and (for the other instances' facets) its inner walls; not the hand's (its images would double its
        # cost per read, and it is no part of what a box holds).
        self._geom_group = np.zeros(len(self._geoms), dtype=np.int64)
        for gi, members in enumerate(self._groups):
            self._geom_group[members] = gi
        hand = set(self._hand)
        self._image_ok = np.array([int(g) not in hand for g in self._geoms], dtype=bool)
        self._box_builds()
        self._shape_panels()
        # Mirror rows: (selected geom, axis, sign, is wall, group, warp along the normal, warp axis flag, row
        # centre along u and v, half sizes along u and v, raise, warp offset, warp half size, panel); a panel
        # face cut into patches (a floor's flaps, a wall's glue tab) gives one row per patch.
        rows = []
        self._panel_of = np.full((len(self._geoms), 3, 2), -1, dtype=np.int64)  # (geom, axis, sign > 0) -> panel
        n_panels = 0
        for inst in env.episode.placements:
            for part, axis, sign in (BOX_FLOOR,) + BOX_WALLS:
                name = f"{inst}_{part}"
                g = next((int(x) for x in env.scene.instance_geoms[inst] if model.geom(int(x)).name == name), None)
                if g is None or g not in pos:
                    continue
                k = pos[g]
                self._panel_of[k, axis, int(sign > 0)] = n_panels
                warp, flag = mirror_warp(self._shapes.get(name), axis, sign)
                half = self._half[g]
                plane = [a for a in range(3) if a != axis]
                e = np.eye(3)
                vsign = float(np.cross(sign * e[axis], e[plane[0]]) @ e[plane[1]])  # v = n x u along +-plane[1]
                big = half[plane[int(flag)]]
                for pt in self._patches.get(g, {}).get(sign, [None]):
                    lo = (-half[plane[0]], -half[plane[1]]) if pt is None else pt.lo
                    hi = (half[plane[0]], half[plane[1]]) if pt is None else pt.hi
                    uc, vc = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
                    off = uc if flag == 0 else vsign * vc
                    rows.append((k, axis, sign, part != BOX_FLOOR[0], int(self._geom_group[k]), warp, flag, uc,
                                 vsign * vc, 0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1]),
                                 0.0 if pt is None else pt.raise_m, off, big, n_panels))
                n_panels += 1
        self._mirror_rows = np.array(rows, dtype=float).reshape(-1, 15)
        # A box's floor mirrors as its board lying on the table; its walls as its board in air.
        self._mirror_mats = np.array([self._mat[self._geoms[int(r[0])]] if r[3] else self._floor_mat(int(r[0]))
                                      for r in rows], dtype=np.int64)
        self._table_loss, self._table_ref, self._table_ov, self._table_prof = None, None, None, None
        self._table_sum: np.ndarray | None = None

    def _box_builds(self) -> None:
        """This scene's boxes as built (``sensors.boxes.draw_box_builds``: each box's board and glue joint)
        and the scene's surfaces with each box's own board (``self.scattering``, ``self._mat``)."""
        env, model = self.env, self.env.model
        self._box_geoms: dict[str, list[str]] = {}
        for inst in env.episode.placements:
            names = [model.geom(int(g)).name for g in env.scene.instance_geoms[inst]]
            if f"{inst}_bottom" in names:
                self._box_geoms[inst] = names
        self._builds = draw_box_builds(env.episode, list(self._box_geoms), self.board_dense)
        surfaces = {**{name: m.radar for name, m in MATERIALS.items()}, "box_floor": BOX_FLOOR_ON_TABLE}
        if self.board_dense:  # every board of the scene (a tape roll's core too) the previous stack
            surfaces["cardboard"], surfaces["box_floor"] = board_surface(DENSE_BOARD), floor_surface(DENSE_BOARD)
        for inst, build in self._builds.items():
            layers = build.board.layers
            surfaces[f"cardboard@{inst}"] = board_surface(layers)
            surfaces[f"box_floor@{inst}"] = floor_surface(layers)
        self.scattering = ScatteringModel(surfaces)
        self._mat = self._base_mat.copy()
        for inst in self._builds:
            for g in env.scene.instance_geoms[inst]:
                if env.scene.geom_material[g] == "cardboard":
                    self._mat[int(g)] = self.scattering.index[f"cardboard@{inst}"]

    def _shape_panels(self) -> None:
        """This scene's box shapes (``sensors.boxes``): each panel's warped and leaned facets in its geom
        frame, shaped by its faces' patches (flaps, glue tab, fold radii; ``_bent``), each selected geom's
        lean as a rigid map (``_lean_r``, ``_lean_t``) and its faces' patches (``_patches``)."""
        env, model = self.env, self.env.model
        n = len(self._geoms)
        self._lean_r = np.tile(np.eye(3), (n, 1, 1))
        self._lean_t = np.zeros((n, 3))
        self._bent: dict[int, tuple[np.ndarray, ...]] = {}
        self._shapes = {}
        self._patches: dict[int, dict] = {}
        self._is_bent = np.zeros(n, dtype=bool)
        halves = {model.geom(int(g)).name: self._half[int(g)] for g in self._geoms}
        if self.box_shapes:
            self._shapes = draw_box_shapes(env.episode, self._box_geoms, halves, self.warp_limit_per_m, self.lean_top_m)
        shaped = self.flaps or self.glue_joint or self.fold_radii
        for k, g in enumerate(self._geoms):
            name = model.geom(int(g)).name
            inst, _, part = name.rpartition("_")
            shape = self._shapes.get(name)
            build = self._builds.get(inst)
            if shaped and build is not None and part in PANEL_PARTS:
                box_halves = {pt: self._half[model.geom(f"{inst}_{pt}").id] for pt in ("bottom", "front")}
                box_halves[part] = self._half[int(g)]
                self._patches[int(g)] = panel_patches(part, box_halves, build, self.flaps, self.glue_joint,
                                                      self.fold_radii)
            if shape is None and int(g) not in self._patches:
                continue
            sm = self._samples[int(g)]
            pts, du, dv = sm.points, sm.du, sm.dv
            if int(g) in self._patches:
                slab = int(np.argmin(self._half[int(g)]))
                pts, du, dv = patch_facets(pts, sm.normals, du, dv, self._patches[int(g)], slab)
            nrm, tan, curv = sm.normals, sm.tangents, sm.curv
            if shape is not None:
                pts, nrm, tan, curv = bend_facets(pts, nrm, tan, curv, self._half[int(g)], shape)
                self._lean_r[k], self._lean_t[k] = shape.lean(self._half[int(g)])
            self._bent[int(g)] = (pts, nrm, tan, curv, du, dv)
            self._is_bent[k] = True

    # -- occlusion --------------------------------------------------------------------------------
    def _occluders(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """World centres (M, 3), rotations (M, 3, 3), half sizes (M, 3), one-way loss (M,) of all geoms.

        The one-way loss of a slab geom (cardboard, cloth, plastic) is its material's layer-stack
        transmission (``ScatteringModel.one_way_db``) at the incidence of the radar's ray to the geom's
        centre on its slab face (the thinnest axis), for the radar's polarisation; opaque geoms: inf."""
        d = self.env.data
        gs = self._geoms
        centres, rots = d.geom_xpos[gs], d.geom_xmat[gs].reshape(-1, 3, 3)
        ray = centres - self.pose.origin
        ray = ray / np.linalg.norm(ray, axis=1, keepdims=True)
        slab_n = rots[np.arange(len(gs)), :, self._slab_axis[gs]]
        one_way = self.scattering.one_way_db(self._mat[gs], slab_n, ray, self._pol)
        return centres, rots, self._half[gs], one_way

    def _mirrors(self, centres: np.ndarray, rots: np.ndarray, halves: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Mirror faces now (``scattering.image_facets``): rows (K, MIRROR_COLS), surface (K,), group (K,),
        is-wall (K,), the selected geom each belongs to (K,; -1 for the table top, first) and the panel each
        is part of (K,; -2 for the table)."""
        tg = self.env.model.geom(TABLE_GEOM)
        hx, hy = TABLE_HALF
        table_row = np.r_[tg.pos, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, hx, hy, 0.0, 0.0, 0.0, hx]
        mr = self._mirror_rows
        k = len(mr)
        geom, axis = mr[:, 0].astype(int), mr[:, 1].astype(int)
        other = np.array([[1, 2], [0, 2], [0, 1]])[axis]  # (K, 2) the face's in-plane axes
        rows = np.arange(k)
        r = rots[geom]
        lr, lt = self._lean_r[geom], self._lean_t[geom]  # each face's lean in its geom frame
        n_l = mr[:, 2:3] * lr[rows, :, axis]
        u_l = lr[rows, :, other[:, 0]]
        v_l = np.cross(n_l, u_l)  # the kernel's v = n x u
        # The patch's centre on its face, raised along the face's normal by what lies on it.
        c_l = lt + (halves[geom, axis] + mr[:, 11])[:, None] * n_l + mr[:, 7:8] * u_l + mr[:, 8:9] * v_l
        n = np.einsum("kij,kj->ki", r, n_l)
        c = centres[geom] + np.einsum("kij,kj->ki", r, c_l)
        u = np.einsum("kij,kj->ki", r, u_l)
        face = np.column_stack([c, n, u, mr[:, 9], mr[:, 10], mr[:, 5], mr[:, 6], mr[:, 12], mr[:, 13]])
        mats = np.r_[SCATTERING.index["table"], self._mirror_mats]
        return (np.vstack([table_row, face]), mats, np.r_[-1, mr[:, 4]].astype(np.int64),
                np.r_[False, mr[:, 3] > 0], np.r_[-1, geom], np.r_[-2, mr[:, 14]].astype(np.int64))

    def _floor_mat(self, k: int) -> int:
        """Surface index of selected geom k's floor lying on the table: its box's board over the chipboard."""
        name = self.env.model.geom(int(self._geoms[k])).name
        inst = name.rpartition("_")[0]
        key = f"box_floor@{inst}"
        return self.scattering.index[key] if key in self.scattering.index else self.scattering.index["box_floor"]

    def _frame(self) -> tuple[np.ndarray, ...]:
        """The occluders now: :meth:`_occluders` plus their angular rectangles and depth spans (M, 6: u_min,
        u_max, v_min, v_max in the radar's tangent plane x/z, y/z, nearest and farthest corner depth) and
        their slab-test rows (M, 27), both from ``kernels.occluder_frames``, computed once per read."""
        centres, rots, halves, one_way = self._occluders()
        rects, table = occluder_frames(self.pose.origin, self.pose.rotation, np.ascontiguousarray(centres),
                                       np.ascontiguousarray(rots), np.ascontiguousarray(halves), SLAB_INSET_M)
        return centres, rots, halves, one_way, rects, table

    def _losses(self, points: np.ndarray, occluders: np.ndarray | None = None,
                frame: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
        """(N,) two-way loss (dB) for world points, against all geoms or the given subset (indices into
        the selected geoms). Pruned by each occluder's angular rectangle and depth before the exact test.
        ``frame``: this read's :meth:`_frame` (computed here when not given)."""
        _, _, _, one_way, r, table = frame if frame is not None else self._frame()
        if occluders is not None:
            one_way, r, table = one_way[occluders], r[occluders], table[occluders]
        if len(points) == 0 or len(table) == 0:
            return np.zeros(len(points))
        return wall_losses(np.ascontiguousarray(points, dtype=np.float64), self.pose.origin, self.pose.rotation,
                           np.ascontiguousarray(r), np.ascontiguousarray(table), np.ascontiguousarray(one_way))

    # -- scatterers -------------------------------------------------------------------------------
    def _stacked_samples(self, members: np.ndarray) -> tuple[np.ndarray, ...]:
        """Geom-frame facets of the selected geoms ``members``, stacked: points (n, 3), normals (n, 3),
        tangents (n, 3), du (n,), dv (n,), curvatures (n, 3), diffuse phases (n,), and the row of each
        facet's geom in ``members`` (n,). Built once per member set."""
        key = np.asarray(members, dtype=np.int64).tobytes()
        hit = self._stacks.get(key)
        if hit is None:
            parts = [self._samples[int(self._geoms[k])] for k in members]
            if parts:
                rows = np.concatenate([np.full(len(sm.points), i) for i, sm in enumerate(parts)])
                hit = tuple(np.ascontiguousarray(np.concatenate([getattr(sm, f) for sm in parts]))
                            for f in ("points", "normals", "tangents", "du", "dv", "curv", "phase")) + (rows,)
            else:
                hit = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 3)),
                       np.zeros(0), np.zeros(0, dtype=int))
            self._stacks[key] = hit
        return hit

    def _group_scatterers(self, members: np.ndarray, occluders: np.ndarray | None = None,
                          frame: tuple[np.ndarray, ...] | None = None, split: bool = False
                          ) -> Scatterers | dict[str, Scatterers]:
        """Echoing facets of the selected geoms ``members`` (indices into the selected geoms), with losses:
        each lit facet's monostatic PO + diffuse amplitude, and its image paths via the mirror faces of the
        geoms in ``members`` and ``occluders`` (all geoms when None) and the table top. ``split``: the
        parts by kind instead, {"direct", "single" (one bounce on a face), "corner" (two)}."""
        d = self.env.data
        local, local_n, local_t, du, dv, curv, phase, rows = self._stacked_samples(members)
        if len(local) == 0:
            return {} if split else Scatterers.concat()
        if frame is None:
            frame = self._frame()
        members = np.asarray(members, dtype=int)
        g = self._geoms[members]
        one_way, r, table = frame[3], frame[4], frame[5]
        if occluders is not None:
            one_way, r, table = one_way[occluders], r[occluders], table[occluders]
        # Back faces and facets hidden behind an opaque item cannot echo: they are dropped (placing, the
        # wall-loss test and the masks in one compiled pass) before the costly PO integrals, which are
        # computed for the lit facets only (each facet's amplitude depends on that facet alone). Visibility
        # and wall losses come from the model's flat slabs; the echoes from the panels' real shapes.
        xpos, xmat = d.geom_xpos[g], d.geom_xmat[g]
        points, normals, tangents, du_f, dv_f, curv_f, phase_f, rows_f, loss, kept = lit_facets(
            local, local_n, local_t, du, dv, curv, phase, rows, xpos, xmat, self.pose.origin,
            self.pose.rotation, np.ascontiguousarray(r), np.ascontiguousarray(table), np.ascontiguousarray(one_way))
        sel = members[rows_f]  # each facet's selected geom
        flat_normals = normals
        if self._is_bent[members].any():
            bp, bn, bt, bc, bu, bv = self._stacked_bent(members)
            points, normals, tangents, _ = place_samples(bp[kept], bn[kept], bt[kept], rows_f, xpos, xmat,
                                                         self.pose.origin)
            curv_f, du_f, dv_f = bc[kept], bu[kept], bv[kept]
        mats = self._mat[self._geoms[sel]]
        sc = self.scattering
        amp = sc.monostatic(points, normals, tangents, du_f, dv_f, mats, phase_f, self.pose.origin, self._pol, curv_f,
                            carry=self.carry_pol)
        parts = {"direct": Scatterers(points, np.zeros_like(points), amp, loss)}
        ok = self._image_ok[sel]
        if ok.any():
            mir, mir_mat, mir_group, mir_wall, mir_geom, mir_panel = self._mirrors(frame[0], frame[1], frame[2])
            keep = np.ones(len(mir), dtype=bool)
            if occluders is not None:
                allowed = np.zeros(len(self._geoms) + 1, dtype=bool)
                allowed[members] = True
                allowed[np.asarray(occluders, dtype=int)] = True
                allowed[-1] = True  # the table (mir_geom -1)
                keep = allowed[mir_geom]
                mir, mir_mat, mir_group, mir_wall, mir_geom, mir_panel = (
                    mir[keep], mir_mat[keep], mir_group[keep], mir_wall[keep], mir_geom[keep], mir_panel[keep])
            idx = np.flatnonzero(ok)
            args = (points[idx], normals[idx], tangents[idx], du_f[idx], dv_f[idx], mats[idx],
                    self._geom_group[sel[idx]], self.pose.origin, self._pol, mir, mir_mat, mir_group, mir_wall)
            face = self._facet_panels(sel[idx], flat_normals[idx], frame[1]) if self.corner_paths else None
            opts = dict(mirror_panel=mir_panel, carry=self.carry_pol, divergence=self.divergence)
            src, txp, rxp, iamp, bnc = sc.images(*args, curv_f[idx], facet_face=face, bounces=True, **opts)
            paths = [("single", src, txp, rxp, iamp, bnc[:, None, :3], bnc[:, 3:4])]
            if self.corner_paths:
                src, txp, rxp, iamp, bnc = sc.double_images(*args, face, curv_f[idx], **opts)
                paths.append(("corner", src, txp, rxp, iamp, np.stack([bnc[:, :3], bnc[:, 3:6]], axis=1),
                              bnc[:, 6:8]))
            sub = np.arange(len(self._geoms)) if occluders is None else np.asarray(occluders, dtype=int)
            for kind, src, txp, rxp, iamp, xs, mj in paths:
                if len(src):
                    ploss = self._path_losses(points[idx][src], sel[idx][src], loss[idx][src], xs,
                                              mir_geom[mj.astype(int)], frame, sub)
                    parts[kind] = Scatterers(txp, np.zeros_like(txp), iamp, ploss, rx_positions=rxp)
        if split:
            return parts
        return parts["direct"] if len(parts) == 1 else Scatterers.concat(*parts.values())

    def _stacked_bent(self, members: np.ndarray) -> tuple[np.ndarray, ...]:
        """The real-shape (``sensors.boxes``) geom-frame points, normals, tangents, curvatures and sides du,
        dv of :meth:`_stacked_samples`' facets (the flat ones where a geom is no box panel)."""
        key = b"bent" + np.asarray(members, dtype=np.int64).tobytes()
        hit = self._stacks.get(key)
        if hit is None:
            parts = []
            for k in members:
                g = int(self._geoms[k])
                sm = self._samples[g]
                parts.append(self._bent.get(g, (sm.points, sm.normals, sm.tangents, sm.curv, sm.du, sm.dv)))
            hit = tuple(np.ascontiguousarray(np.concatenate([p[i] for p in parts])) for i in range(6))
            self._stacks[key] = hit
        return hit

    def _facet_panels(self, sel: np.ndarray, normals: np.ndarray, rots: np.ndarray) -> np.ndarray:
        """(N,) the panel (ids of the mirror rows' last column) each facet lies on, -1 for none: a facet of a
        box panel's mirror face (its geom, its flat normal's axis and sign in the geom frame)."""
        local = np.einsum("nji,nj->ni", rots[sel], normals)  # R^T n
        axis = np.argmax(np.abs(local), axis=1)
        sign = local[np.arange(len(sel)), axis] > 0
        return self._panel_of[sel, axis, sign.astype(int)]

    def _path_losses(self, points: np.ndarray, facet_geom: np.ndarray, direct: np.ndarray, bounces: np.ndarray,
                     mirror_geom: np.ndarray, frame: tuple[np.ndarray, ...], sub: np.ndarray) -> np.ndarray:
        """(P,) two-way loss (dB) of image paths, leg by leg: half the facet's direct two-way loss (its own
        ray to the radar), and the one-way loss of each segment radar -> first bounce -> ... -> facet
        through the occluders ``sub`` (selected geoms), a leg never counting the faces it reflects on or
        the facet's own geom. ``bounces`` (P, B, 3) in order from the radar; ``mirror_geom`` (P, B) the
        selected geom of each (-1: the table)."""
        centres, rots, halves, one_way = frame[0][sub], frame[1][sub], frame[2][sub], frame[3][sub]
        pos = np.full(len(self._geoms) + 1, -1, dtype=np.int64)  # selected geom -> row of ``sub`` (-1 row: -1)
        pos[sub] = np.arange(len(sub))
        mg = pos[mirror_geom]
        fg = pos[facet_geom]
        none = np.full(len(points), -1, dtype=np.int64)
        n_b = bounces.shape[1]
        starts = [np.broadcast_to(self.pose.origin, points.shape)] + [bounces[:, b] for b in range(n_b)]
        ends = [bounces[:, b] for b in range(n_b)] + [points]
        skip_a = [none] + [mg[:, b] for b in range(n_b)]
        skip_b = [mg[:, 0]] + [mg[:, b + 1] for b in range(n_b - 1)] + [fg]
        total = 0.5 * direct
        for a0, b0, sa, sb in zip(starts, ends, skip_a, skip_b):
            total = total + segment_losses(np.ascontiguousarray(a0), np.ascontiguousarray(b0), np.ascontiguousarray(sa),
                                           np.ascontiguousarray(sb), np.ascontiguousarray(centres),
                                           np.ascontiguousarray(rots), np.ascontiguousarray(halves),
                                           np.ascontiguousarray(one_way), SLAB_INSET_M)
        return total

    def object_scatterers(self) -> Scatterers:
        """Scatterers of the placed objects, the basket and the hand, in world coordinates, with wall losses:
        each group with the occluders (and mirrors) :meth:`residual_profile` gives it."""
        frame = self._frame()
        near = self._near(frame)
        return Scatterers.concat(*(self._group_scatterers(members, np.flatnonzero(near[gi]), frame)
                                   for gi, members in enumerate(self._groups)))

    def _near(self, frame: tuple[np.ndarray, ...]) -> np.ndarray:
        """(G, M) bool: the selected geoms whose angular rectangle overlaps (and may occlude or mirror
        for) each group (``kernels.occluder_overlaps``)."""
        return occluder_overlaps(self._member, np.ascontiguousarray(frame[4]))

    def table_scatterers(self) -> Scatterers:
        """The empty table (what the background capture sees), no losses."""
        return self._table

    def table_now(self) -> Scatterers:
        """The table as it echoes now: each cell with the loss of whatever lies between it and the radar."""
        t = self._table
        return Scatterers(t.positions, t.normals, t.amplitude, self._losses(t.positions))

    def scatterers(self) -> Scatterers:
        """The full scene now: objects, basket, hand and the (partly shadowed) table."""
        return Scatterers.concat(self.table_now(), self.object_scatterers())

    def _table_residual(self, loss: np.ndarray) -> Scatterers:
        """Table cells whose path a wall or an item changed, with amplitude a (10^(-L/20) - 1)."""
        t = self._table
        changed = loss > 0
        amplitude = t.amplitude[changed] * (_gain(loss[changed]) - 1.0)
        return Scatterers(t.positions[changed], t.normals[changed], amplitude, 0.0)

    def residual_scatterers(self) -> Scatterers:
        """Scatterers whose sum equals scene - empty table exactly (see the class docstring)."""
        return Scatterers.concat(self._table_residual(self._losses(self._table.positions)), self.object_scatterers())

    def residual_profile(self, radar: MmWaveRadar) -> np.ndarray:
        """(B, 16) complex64 clean range profile of :meth:`residual_scatterers`, from per-group caches.

        Groups: each placed instance, the basket, the hand, and the table's shadow. A group's profile is
        recomputed only when its geoms or an occluder whose angular rectangle overlaps it moved by more
        than POSE_TOL (1e-5 m, 1e-5 in the rotation matrix: a 2e-5 m path change is 1.4 deg of carrier
        phase); otherwise the cached profile is reused. Equal to ``radar.range_profiles(
        self.residual_scatterers(), pose, None, noise=False)`` up to that tolerance.
        """
        frame = self._frame()
        centres, rots, rects = frame[0], frame[1], frame[4]  # rects (M, 6)
        poses = np.concatenate([centres, rots.reshape(-1, 9)], axis=1)  # (M, 12)
        n_bins = len(radar.range_bins)
        if self._cache_prof is None or self._cache_prof.shape[1] != n_bins:
            self._cache_prof = np.zeros((len(self._groups), n_bins, 16), dtype=np.complex64)
            self._cache_valid[:] = False
        # All groups at once: near[g] = the geoms that may occlude group g, key[g] = those and its own.
        near = self._near(frame)
        key = near | self._member
        hit = group_cache_hits(self._cache_valid, self._cache_key, key, self._cache_pose, poses, POSE_TOL)
        total = self._cache_prof[hit].sum(axis=0) if hit.any() else np.zeros((n_bins, 16), dtype=np.complex64)
        pending = [(gi, self._group_scatterers(self._groups[gi], np.flatnonzero(near[gi]), frame))
                   for gi in np.flatnonzero(~hit)]  # groups to recompute: (group, scatterers)
        step = self._table_shadow_step(poses, frame)
        # Every recomputed group and the table's update in one pass of the radar core (linear in the
        # scatterers: the same profiles as one range_profiles call each).
        parts = [sc for _, sc in pending] + ([step] if step is not None else [])
        profs = radar.range_profiles_split(parts, self.pose) if parts else []
        for (gi, _), prof in zip(pending, profs):
            self._cache_key[gi], self._cache_pose[gi], self._cache_prof[gi] = key[gi], poses, prof
            self._cache_valid[gi] = True
            total += prof
        if step is not None:
            self._add_table_step(profs[-1])
        return total + self._table_prof

    def _add_table_step(self, prof: np.ndarray) -> None:
        """Add a :meth:`_table_shadow_step` profile to the complex128 running sum (None: the first read)."""
        prof = prof.astype(np.complex128)
        self._table_sum = prof if self._table_sum is None else self._table_sum + prof
        self._table_prof = self._table_sum.astype(np.complex64)

    def _table_shadow_step(self, poses: np.ndarray, frame: tuple[np.ndarray, ...]) -> Scatterers | None:
        """Update the shadowed table cells' losses; returns the scatterers whose profile is to be added to
        the table's shadow profile (``_table_sum``), or None when it is unchanged.

        The cells' losses are kept per TILE_M tile: a tile is recomputed only when an occluder that
        overlaps it (at its new or its previous pose) moved by more than POSE_TOL since its losses were
        computed, so a hand moving above the table costs the tiles under it, not the whole table. The
        profile is linear in the cells' gains g = 10^(-L/20) (0 behind an opaque item), so it is updated by
        the cells whose loss changed, with amplitude a (g_new - g_old), and kept in complex128 so the
        updates of a long episode do not drift (tests/sensors/test_scene_physics.py compares it with the
        full computation after the hand moved). On the first read of an episode the step is every
        shadowed cell (``_table_sum`` starts from it).
        """
        rects = frame[4]
        tr = self._tile_rects  # (T, 5)
        ov = tile_overlaps(tr, np.ascontiguousarray(rects))  # (T, M): occluder m may shadow tile t
        t = self._table
        step = None
        if self._table_loss is None:
            self._table_loss = self._losses(t.positions, frame=frame)
            self._table_ref = poses.copy()
            self._table_sum = None
            step = self._table_residual(self._table_loss)
        else:
            moved = np.abs(poses - self._table_ref).max(axis=1) > POSE_TOL  # (M,)
            if not moved.any():
                return None
            dirty = np.flatnonzero((ov[:, moved] | self._table_ov[:, moved]).any(axis=1))
            is_dirty = np.zeros(len(tr), dtype=bool)
            is_dirty[dirty] = True
            cells = np.flatnonzero(is_dirty[self._tile_of])  # the cells of the dirty tiles, in index order
            if len(cells):
                new = self._losses(t.positions[cells], frame=frame)
                changed = new != self._table_loss[cells]
                if changed.any():
                    c = cells[changed]
                    delta = _gain(new[changed]) - _gain(self._table_loss[c])
                    step = Scatterers(t.positions[c], t.normals[c], t.amplitude[c] * delta, 0.0)
                    self._table_loss[c] = new[changed]
            self._table_ref[moved] = poses[moved]
        self._table_ov = ov
        return step

    def _reset_group_cache(self) -> None:
        """Empty per-group profile cache: for group g, its key (the group and its possible occluders, (M,)
        bool), their poses when cached (M, 12), its profile (B, 16), and whether it holds one."""
        n_groups, m = len(self._groups), len(self._geoms)
        self._member = np.zeros((n_groups, m), dtype=bool)
        for gi, members in enumerate(self._groups):
            self._member[gi, members] = True
        self._cache_valid = np.zeros(n_groups, dtype=bool)
        self._cache_key = np.zeros((n_groups, m), dtype=bool)
        self._cache_pose = np.zeros((n_groups, m, 12))
        self._cache_prof: np.ndarray | None = None  # (G, B, 16), allocated on the first read


_CACHE_ATTR = "_radar_scene_model"  # the model is cached on the env's Scene (one per compiled scene)


def radar_model(env) -> RadarSceneModel:
    """The env's cached :class:`RadarSceneModel` (geom samples are computed once per env)."""
    rm = getattr(env.scene, _CACHE_ATTR, None)
    if rm is None or rm.env is not env:
        rm = RadarSceneModel(env)
        setattr(env.scene, _CACHE_ATTR, rm)
    if rm._episode is not env.episode:
        rm.reset()
    return rm


def radar_scatterers(env) -> Scatterers:
    """Every visible surface of the scene now as radar scatterers (objects, basket, hand, table)."""
    return radar_model(env).scatterers()


# ---------------------------------------------------------------------------------------- radar imaging
# The 2 x 8 virtual array resolves azimuth (~14 deg) but hardly elevation (2 rows: ~60 deg lobes), so a
# plain max over the range gate paints every object at a given azimuth (the basket in front of a box, the
# table behind it) into every elevation of that column. Looking down at a table, range does what the
# elevation aperture cannot: each map direction crosses the workspace at a known span of ranges. The
# volume-gated map keeps, per pixel, only the range bins where that pixel's ray is inside the slab
# WORKSPACE_Z_M above the table, and takes their max: range-azimuth back-projection onto the workspace
# (the spec's "range bins chosen just under the lids", per pixel).
#
# The slab runs from the table top to the top of a closed box (objects.BOX_OUTER: 14 cm): everything a
# radar task asks about (the boxes and what they hold, the drinks) stands on the table below that height,
# so a bin whose range puts the pixel's ray above the boxes or under the table top holds only things in
# front of or behind the workspace along that look direction (the basket's rim, the table's far edge).
# It is rig and catalog geometry, the same for every box and episode; no margin is added, because the
# Hann range response already spreads a scatterer over +-1 bin (3.75 cm).
WORKSPACE_Z_M = (TABLE_TOP_Z, TABLE_TOP_Z + BOX_OUTER[2])
# The range gate is RadarConfig's default (0.3-1.2 m for this rig; the reasons are written there).
RANGE_GATE_M = RadarConfig().range_gate_m


# The radar's sweep (start, bandwidth): RadarConfig's 58-62 GHz. A what-if may widen it (the band is 57-64 GHz).
SWEEP_HZ = (RadarConfig().start_hz, RadarConfig().bandwidth_hz)


def scene_radar_config() -> RadarConfig:
    """The radar config the env uses: the core's defaults with the rig's range gate (RANGE_GATE_M) and sweep
    (SWEEP_HZ, read at call time)."""
    return RadarConfig(range_gate_m=RANGE_GATE_M, start_hz=SWEEP_HZ[0], bandwidth_hz=SWEEP_HZ[1])


def workspace_bin_mask(radar: MmWaveRadar, pose: SensorPose,
                       z_range_m: tuple[float, float] | None = None) -> np.ndarray:
    """(B, H*W) bool: the range bins each map pixel keeps, those where its ray lies inside the slab
    ``z_range_m`` (world z, m; default WORKSPACE_Z_M as it is when called). Rays that never cross the slab
    inside the gate keep every bin."""
    if z_range_m is None:
        z_range_m = WORKSPACE_Z_M
    grid = radar.config.grid
    d = grid.directions().reshape(-1, 3) @ pose.rotation.T  # (HW, 3) world directions
    z_lo, z_hi = z_range_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo = (z_lo - pose.origin[2]) / d[:, 2]  # range along each ray to the plane z = z_lo
        t_hi = (z_hi - pose.origin[2]) / d[:, 2]
    t_near, t_far = np.minimum(t_lo, t_hi), np.maximum(t_lo, t_hi)
    down = np.isfinite(t_near) & (t_far > 0)
    r = radar.bin_ranges_m[:, None]
    keep = (r >= t_near[None, :]) & (r <= t_far[None, :]) & down[None, :]
    keep[:, ~keep.any(axis=0)] = True  # the slab lies outside the gate for this ray: fall back to every bin
    return keep


def range_compensation(radar: MmWaveRadar) -> np.ndarray:
    """(B,) float32 power gain (R_b / ref_range_m)^4 per kept bin.

    A point echo's power falls as R^-4 (two-way spreading, the core's 1 / (d_tx d_rx) amplitude). The
    scene map multiplies each range bin by R^4 / R_ref^4 (range normalisation, the usual step when a
    radar image should show how strongly things scatter rather than how far they are), so a pixel reads
    the echo relative to the reference can AT THE SAME RANGE: boxes 0.8 or 1.0 m away, or the lid and
    the floor of one box, are compared by what they are, not by the few dB their range costs.
    """
    return ((radar.bin_ranges_m / radar.config.ref_range_m) ** 4).astype(np.float32)


def gated_bin_weights(radar: MmWaveRadar, pose: SensorPose) -> np.ndarray:
    """(B, H*W) float32: range compensation where :func:`workspace_bin_mask` keeps a bin, 0 elsewhere."""
    return np.where(workspace_bin_mask(radar, pose), range_compensation(radar)[:, None], 0.0).astype(np.float32)


class GatedRadarImager:
    """The env's radar map: range-compensated, volume-gated beam powers (see WORKSPACE_Z_M).

    ``pixels``: flat indices of the map pixels to compute (``calibration.warp_source_pixels``: the part of
    the 120 x 90 deg grid inside the RGB view); the others hold the -120 dB floor. Range bins that no
    computed pixel keeps are not beamformed at all.
    """

    def __init__(self, radar: MmWaveRadar, pose: SensorPose, pixels: np.ndarray | None = None) -> None:
        grid = radar.config.grid
        self._bf = PixelBeamformer(radar.virtual_xy, np.array([radar.config.wavelength_m]), grid, pixels)
        weights = gated_bin_weights(radar, pose)[:, self._bf.pixels]  # (B, P)
        self._bins = np.flatnonzero(weights.any(axis=1))  # bins some computed pixel keeps
        self._weights = np.ascontiguousarray(weights[self._bins])  # (B', P) float32

    def heatmap_db(self, profiles: np.ndarray) -> np.ndarray:
        """(H, W) float32 dB re the reference can at the same range, from (B, 16) range profiles."""
        powers = self._bf.powers(profiles[self._bins])  # (B', P) float32
        combined = (powers * self._weights).max(axis=0)
        return self._bf.to_grid(power_to_db(combined), fill=10 * np.log10(DB_FLOOR_POWER))


def gated_heatmap_db(radar: MmWaveRadar, profiles: np.ndarray, pose: SensorPose) -> np.ndarray:
    """(H, W) float32 dB: the full-grid map of :class:`GatedRadarImager` (every pixel computed)."""
    return GatedRadarImager(radar, pose).heatmap_db(profiles)


class BackProjectionImager:
    """The env's radar map on the RGB pixel grid, by back-projection into the workspace volume.

    A real imaging radar focuses its channels on points of the scene. Here each RGB pixel's ray (the
    ``head_rgb`` camera's pinhole) is followed through the slab WORKSPACE_Z_M (table top to box top, the
    volume where what the radar tasks ask about lies), sampled at its ends and range-bin crossings; each
    sample point is
    mapped through the radar's CALIBRATED pose (``calibration.Calibration.sensor_pose``: the lobe direction
    and range of the corner-reflector markers, rigidly fitted) to its radar direction (nearest pixel of the
    radar's beam grid, 3.1 x 2.4 deg, a fifth of its 14 deg beam) and its range (the beam power linearly
    between the two range bins round it), range-compensated to ref_range_m, and the pixel keeps the maximum
    over its samples. So an echo is painted where the RGB camera sees the 3-D point it came from, whatever
    its height in the band (depth-aware: with the radar on its own bracket a homography is exact for one
    plane only, and a point 7 cm off it lands ~11 RGB px away at 128 px), and only from ranges where the
    RGB pixel's own ray is inside the band (range-gated per pixel). The samples are the band segment's ends
    and its crossings of the range bins' centres (see ``__init__``). Samples outside the radar's grid or
    range gate are skipped; a pixel with none holds the -120 dB floor.

    ``rgb_pose``, ``rgb_grid``: the RGB camera (``calibration.scene_rig``); ``radar_pose``: the radar's
    calibrated pose. The beam powers are computed only at the radar pixels and range bins some sample reads.
    """

    def __init__(self, radar: MmWaveRadar, radar_pose: SensorPose, rgb_pose: SensorPose, rgb_grid: SensorGrid,
                 z_range_m: tuple[float, float] | None = None) -> None:
        z_lo, z_hi = WORKSPACE_Z_M if z_range_m is None else z_range_m
        self.shape = (rgb_grid.height, rgb_grid.width)
        d = rgb_grid.directions().reshape(-1, 3) @ rgb_pose.rotation.T  # (Q, 3) world ray directions
        o = rgb_pose.origin
        with np.errstate(divide="ignore", invalid="ignore"):
            t_lo, t_hi = (z_lo - o[2]) / d[:, 2], (z_hi - o[2]) / d[:, 2]
        t0 = np.clip(np.minimum(t_lo, t_hi), 0.0, None)
        t1 = np.maximum(t_lo, t_hi)
        ok_ray = np.isfinite(t0) & np.isfinite(t1) & (t1 > t0)
        t0, t1 = np.where(ok_ray, t0, 0.0), np.where(ok_ray, t1, 0.0)
        # Samples: the in-band segment's two ends and every point where its radar range crosses a range
        # bin's centre (|o + t d - c| = R_b, a quadratic in t). Between two such crossings the power read
        # linearly between bins is linear in range, so its maximum along the segment is at a crossing or
        # an end: these samples find the segment's maximum of the range response exactly (up to the
        # radar pixel and the R^4 weight changing along it), with ~6 samples a ray.
        res = radar.config.range_resolution_m
        r_bins = radar.bin_ranges_m  # (B,)
        oc = o - radar_pose.origin
        beta = d @ oc  # (Q,)
        gamma = oc @ oc
        disc = beta[:, None] ** 2 - gamma + r_bins[None, :] ** 2  # (Q, B)
        with np.errstate(invalid="ignore"):
            root = np.sqrt(disc)
        cand = np.concatenate([t0[:, None], t1[:, None], -beta[:, None] - root, -beta[:, None] + root], axis=1)
        inside = np.isfinite(cand) & (cand >= t0[:, None]) & (cand <= t1[:, None]) & ok_ray[:, None]
        cand = np.sort(np.where(inside, cand, np.inf), axis=1)
        k = max(int(inside.sum(axis=1).max()), 1)
        t = cand[:, :k]  # (Q, K), inf = no sample
        has = np.isfinite(t)
        pts = o + np.where(has, t, 0.0)[..., None] * d[:, None, :]  # (Q, K, 3)
        local = radar_pose.to_sensor(pts.reshape(-1, 3))
        grid = radar.config.grid
        uv = grid.project(local)
        col, row = np.rint(uv[:, 0]), np.rint(uv[:, 1])
        r = np.linalg.norm(local, axis=1)
        fb = np.round(r / res - radar.range_bins[0], 9)  # fractional index into the gated bins (crossings: whole)
        ok = (np.isfinite(col) & (col >= 0) & (col < grid.width) & (row >= 0) & (row < grid.height)
              & (fb >= 0) & (fb <= len(radar.range_bins) - 1) & has.reshape(-1))
        flat = np.where(ok, row * grid.width + col, 0).astype(np.int64)
        b0 = np.where(ok, np.minimum(np.floor(fb), len(radar.range_bins) - 2), 0).astype(np.int64)
        frac = np.where(ok, fb - b0, 0.0)
        weight = np.where(ok, (r / radar.config.ref_range_m) ** 4, 0.0)
        # Only the radar pixels and bins some sample reads are beamformed.
        self._pixels, pix = np.unique(flat[ok], return_inverse=True)
        pix_all = np.zeros(len(flat), dtype=np.int64)
        pix_all[ok] = pix
        lo_bin = int(b0[ok].min()) if ok.any() else 0
        hi_bin = int(b0[ok].max()) + 2 if ok.any() else 2
        self._bins = np.arange(lo_bin, hi_bin)
        q = len(d)
        n_pix = max(len(self._pixels), 1)
        self._index = np.ascontiguousarray(((b0 - lo_bin) * n_pix + pix_all).reshape(q, k), dtype=np.int32)
        self._w_lo = np.ascontiguousarray((weight * (1 - frac)).reshape(q, k), dtype=np.float32)
        self._w_hi = np.ascontiguousarray((weight * frac).reshape(q, k), dtype=np.float32)
        self._bf = PixelBeamformer(radar.virtual_xy, np.array([radar.config.wavelength_m]), grid,
                                   self._pixels if len(self._pixels) else np.array([0]))

    def heatmap_db(self, profiles: np.ndarray) -> np.ndarray:
        """(H, W) float32 dB re the reference can at the same range, on the RGB grid, from (B, 16) profiles."""
        powers = np.ascontiguousarray(self._bf.powers(profiles[self._bins]))  # (B', P) float32
        return back_project_max(powers, self._index, self._w_lo, self._w_hi).reshape(self.shape)
