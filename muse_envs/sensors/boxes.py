"""Real cardboard boxes for the radar: warped panels and leaning walls, drawn per scene.

The MuJoCo boxes (``objects._build_box``) are ideal: flat 5 mm slabs meeting at exactly 90 degrees, so to
a 5 mm wave every box is a perfect corner reflector (its walls with the table, its inner corners). Real
corrugated boxes are not, and at 60 GHz millimetres matter (a 1.25 mm height change is a quarter wave of
two-way path). This module gives each panel of each box in a scene the shape a folded corrugated box has,
for the radar's facets and mirror faces only (contacts keep the flat slabs: a few mm change no grasp):

- Warp. Corrugated board curls as the liner and medium dry unevenly; the usual measure is the curvature
  1/R of the sheet (the SUW "EU-warp", m^-1), a cylindrical bow along one direction. TAPPI TIP 0304-13
  (statistical process control for warp) accepts up to 1/4 inch of sag over a 12 inch span, i.e.
  1/R = 8 h / c^2 = 0.55 m^-1. DEFAULT: each panel's warp is drawn uniformly in [0, WARP_LIMIT_PER_M]
  (a box anywhere inside that acceptance limit; no survey of its distribution was found), along one of its
  two in-plane axes (which of machine / cross direction the blank was cut in), bowing either way; a box's
  floor bows only up, so the box stands on its edges as boxes on a table do. A 22 cm panel at the median
  warp sags 1.7 mm. The alternative: a supplier's planarity tolerance for corrugated board of +-15 mm per
  metre (Klug-Conservation production tolerances), 1/R = 0.12 m^-1, is printed beside the default by
  ``python -m benchmarks.studies.scene_sensors --warp-limit-per-m 0.12``.
- Lean. A wall folded up on its score stands off vertical by what the blank's cutting tolerance leaves:
  +-3 mm for corrugated board (Klug-Conservation; FEFCO-code boxes are made to similar size tolerances).
  DEFAULT: each wall's top is displaced by a uniform draw in +-LEAN_TOP_M (1.2 deg on the 14 cm carton,
  1.7 deg on the 10 cm shoe box), as a rotation about its bottom edge.

- Board (``draw_box_builds``). Each box is cut from one sheet of C-flute board whose liner, medium and
  combined calipers and flute pitch are drawn inside their cited ranges (``materials.LINER_CALIPER_M`` ...):
  its layer stack (``materials.corrugated_board``) sets every reflection and wall loss of that box, and its
  caliper t the size of the features below. ``BOARD_DENSE``: the previous fixed 5.0 mm stack of
  2.5 - 0.15j liners for every box (the upper bound on the board's echo at normal incidence, -7.2 dB; not at
  the corners' 50-57 deg, where its liners' echoes partly cancel: TE -14.5 dB at 50 deg against the drawn
  boards' -8.3 on average).
- Flaps (``BOX_FLAPS``). The floor is a regular slotted container's bottom (FEFCO 0201: "all flaps are the
  same depth, and the two outer flaps (normally the lengthwise flaps) are one-half the container's width,
  so that they meet in the center"; "the only overlaps are the flap for a glued or stitched manufacturer's
  joint and the inner (or minor) flaps", Fibre Box Association's RSC description). The minor flaps, folded
  in first from the two end walls, lie over the major ones: from inside, the floor is two bands, each half
  the box's width deep from an end wall (the minor flaps), and between them the major flaps one board
  caliper t lower. The minor flaps are put at the MuJoCo floor slab's top, where the items stand (most of
  the floor: 16 of the carton's 22 cm), the major band t under it.
- Manufacturer's joint (``BOX_GLUE_JOINT``). The blank's two ends are glued at one vertical corner by a tab
  "scored and folded to form one corner of the box", joined "to either the inside or the outside" (Fibre
  Box Association, box basics); carriers' rules ask for at least a 1-1/4 in overlap (NMFC Item 222).
  DEFAULT: the corner uniform over the four, the tab on either of its two panels, inside or outside with
  equal odds, 1-1/4 to 1-1/2 in wide (no survey of any of these found): a strip of that panel's face,
  full height, raised by t.
- Fold radii (``BOX_FOLD_RADII``). A score folds the board round about its own thickness (the issue's
  "fold radii of about one board thickness", ~0.8 lambda; no measurement of the radius found: DEFAULT
  r = t), so each panel face is flat only up to r short of every folded edge (the walls' vertical edges and
  bottom edge, the floor's four): the mirrors and the PO facets stop there (the visible faces also stop
  where the neighbouring panels hide them). The rounded strips' own echo is left out: a concave quarter
  cylinder of r ~ lambda along the edge returns only near its own broadside plane, which the diagonal
  view never meets.

Per scene: the draws come from a generator seeded by the episode's box placements (a function of the
scene seed, so a restored state or a re-made env gets the same boxes); the shapes, the boards and the
joints each from their own stream, so one lever ablated leaves the others' draws as they were.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from muse_envs.sensors.materials import (BOARD_CALIPER_M, DENSE_BOARD, FLUTE_PITCH_M, LINER_CALIPER_M,
                                         MEDIUM_CALIPER_M, corrugated_board)
from muse_envs.sensors.scattering import Layer

# TAPPI TIP 0304-13: 1/4 in (6.35 mm) over a 12 in (304.8 mm) chord, as a curvature 8 h / c^2 (1/m).
WARP_LIMIT_PER_M = 8 * 6.35e-3 / 0.3048 ** 2
# Corrugated board cutting tolerance (+-3 mm) at a wall's top, as a lean about its bottom edge.
LEAN_TOP_M = 3e-3

# A box's panels (objects._build_box's geom names after the instance): (slab axis, is a wall, floor).
PANELS = {"bottom": (2, False, True), "front": (1, True, False), "back": (1, True, False),
          "left": (0, True, False), "right": (0, True, False), "lid_top": (2, False, False)}


@dataclass(frozen=True)
class PanelShape:
    """One panel's departure from a flat slab, in its geom frame.

    ``warp_per_m`` w: the panel is displaced along its slab axis by h(s) = w (S^2 - s^2) / 2, s the
    coordinate along ``warp_axis`` (S its half size there), so its edges stay where the folds hold them;
    ``lean_rad``: a wall's rotation about its in-plane horizontal axis through its bottom edge."""

    slab_axis: int
    warp_axis: int
    warp_per_m: float
    lean_rad: float = 0.0

    def lean(self, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), t (3,)): the lean as the rigid map x -> R x + t of geom-frame points."""
        if self.lean_rad == 0.0:
            return np.eye(3), np.zeros(3)
        axis = 1 - self.slab_axis  # a wall's horizontal in-plane axis
        c, s = np.cos(self.lean_rad), np.sin(self.lean_rad)
        r = np.eye(3)
        i, j = [a for a in range(3) if a != axis]  # rotate in the (i, j) plane about ``axis``
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        edge = np.zeros(3)
        edge[2] = -half[2]  # the bottom edge line, through z = -half_z
        return r, edge - r @ edge


def draw_box_shapes(episode, instance_geoms: dict[str, list[str]], halves: dict[str, np.ndarray],
                    warp_limit_per_m: float = WARP_LIMIT_PER_M, lean_top_m: float = LEAN_TOP_M
                    ) -> dict[str, PanelShape]:
    """{panel geom name: its PanelShape} for every box of the episode.

    ``instance_geoms``: {box instance: its geom names}; ``halves``: {geom name: half sizes (3,)}. The
    generator is seeded by the box instances' names and placements (positions and yaw to 1 um / 1 urad)."""
    out: dict[str, PanelShape] = {}
    for inst in sorted(instance_geoms):
        pl = episode.placements[inst]
        key = np.round(np.r_[np.asarray(pl.pos, dtype=float), float(pl.yaw)] * 1e6).astype(np.int64)
        rng = np.random.default_rng([zlib.crc32(inst.encode()), zlib.crc32(key.tobytes())])
        for part, (slab, wall, floor) in PANELS.items():
            name = f"{inst}_{part}"
            if name not in instance_geoms[inst]:
                continue
            plane = [a for a in range(3) if a != slab]
            warp_axis = plane[int(rng.integers(2))]
            w = float(rng.uniform(0.0, warp_limit_per_m))
            if not floor and rng.random() < 0.5:
                w = -w
            lean = 0.0
            if wall:
                height = 2 * float(halves[name][2])
                lean = float(np.arctan2(rng.uniform(-lean_top_m, lean_top_m), height))
            out[name] = PanelShape(slab, warp_axis, w, lean)
    return out


def bend_facets(points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, curv: np.ndarray,
                half: np.ndarray, shape: PanelShape) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A panel's geom-frame facets (points, normals, tangents (n, 3), curvatures (n, 3) as
    ``geometry.facet_curvatures``) warped and leaned by ``shape``.

    Warp: the map x -> x + h(s) e_slab moves each facet centre; normals go with its inverse transpose
    (n - h'(s) (n . e_slab) e_s), tangents with it (re-orthogonalised), and the bow's own curvature w
    (towards -n on the face whose normal is +e_slab) is added along whichever facet axis runs along s."""
    e_slab = np.eye(3)[shape.slab_axis]
    e_s = np.eye(3)[shape.warp_axis]
    big = float(half[shape.warp_axis])
    s = np.clip(points[:, shape.warp_axis], -big, big)
    w = shape.warp_per_m
    h = 0.5 * w * (big * big - s * s)
    slope = -w * s
    p = points + h[:, None] * e_slab
    n_slab = normals @ e_slab
    n = normals - (slope * n_slab)[:, None] * e_s
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = tangents + (slope * (tangents @ e_s))[:, None] * e_slab
    t -= np.sum(t * n, axis=1, keepdims=True) * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    c = curv.copy()
    c[:, 0] += w * n_slab * (t @ e_s) ** 2
    c[:, 1] += w * n_slab * (b @ e_s) ** 2
    r, off = shape.lean(half)
    return p @ r.T + off, n @ r.T, t @ r.T, c


def mirror_warp(shape: PanelShape | None, axis: int, sign: float) -> tuple[float, float]:
    """(warp along the face's normal (1/m), warp axis flag 0: u / 1: v) of face ``sign`` * ``axis`` of a
    panel, for ``scattering.image_facets``' mirror rows (u is the face's first in-plane axis)."""
    if shape is None or axis != shape.slab_axis:
        return 0.0, 0.0
    plane = [a for a in range(3) if a != axis]
    return sign * shape.warp_per_m, float(plane.index(shape.warp_axis))



# ------------------------------------------------------------------------------------------ board and build
# NMFC Item 222's minimum glued overlap 1-1/4 in, to 1-1/2 in (DEFAULT range, see the module docstring).
GLUE_TAB_M = (1.25 * 0.0254, 1.5 * 0.0254)
WALLS = ("front", "back", "left", "right")


@dataclass(frozen=True)
class Board:
    """One box's board: liner, medium and combined calipers and flute pitch (m)."""

    liner_m: float
    caliper_m: float
    medium_m: float
    pitch_m: float
    dense: bool = False  # the previous fixed stack (DENSE_BOARD) instead

    @property
    def layers(self) -> tuple[Layer, ...]:
        if self.dense:
            return DENSE_BOARD
        return corrugated_board(self.liner_m, self.caliper_m, self.medium_m, self.pitch_m)

    @property
    def thickness_m(self) -> float:
        return float(sum(layer.thickness_m for layer in self.layers))


@dataclass(frozen=True)
class BoxBuild:
    """How one box is made: its board and its manufacturer's joint (corner signs in the box frame, the panel
    the tab lies on, inside or outside, tab width)."""

    board: Board
    joint_corner: tuple[int, int]
    joint_panel: str
    joint_inside: bool
    joint_tab_m: float


def _box_rng(episode, inst: str, stream: int) -> np.random.Generator:
    """The generator of box ``inst``'s draws of kind ``stream`` (0: shapes, 1: board, 2: joint), seeded by
    its name and placement (positions and yaw to 1 um / 1 urad)."""
    pl = episode.placements[inst]
    key = np.round(np.r_[np.asarray(pl.pos, dtype=float), float(pl.yaw)] * 1e6).astype(np.int64)
    seed = [zlib.crc32(inst.encode()), zlib.crc32(key.tobytes())]
    return np.random.default_rng(seed if stream == 0 else seed + [stream])


def draw_box_builds(episode, boxes: list[str], dense: bool = False) -> dict[str, BoxBuild]:
    """{box instance: its BoxBuild}: the board's calipers and pitch uniform in their cited ranges, the
    joint as the module docstring says; ``dense``: every box of the previous fixed board."""
    out = {}
    for inst in sorted(boxes):
        rb = _box_rng(episode, inst, 1)
        board = Board(float(rb.uniform(*LINER_CALIPER_M)), float(rb.uniform(*BOARD_CALIPER_M)),
                      float(rb.uniform(*MEDIUM_CALIPER_M)), float(rb.uniform(*FLUTE_PITCH_M)), dense)
        rj = _box_rng(episode, inst, 2)
        corner = (int(rj.choice([-1, 1])), int(rj.choice([-1, 1])))
        y_wall = "front" if corner[1] < 0 else "back"
        x_wall = "left" if corner[0] < 0 else "right"
        panel = y_wall if rj.random() < 0.5 else x_wall
        out[inst] = BoxBuild(board, corner, panel, bool(rj.random() < 0.5), float(rj.uniform(*GLUE_TAB_M)))
    return out


@dataclass(frozen=True)
class FacePatch:
    """A rectangle of one panel face in its geom frame: the face (slab axis and sign), its bounds along the
    face's two in-plane axes (``[a for a in range(3) if a != axis]``), and how far it stands out along the
    face's outward normal (a flap or a glue tab lying on it)."""

    axis: int
    sign: float
    lo: tuple[float, float]
    hi: tuple[float, float]
    raise_m: float = 0.0


def panel_patches(part: str, halves: dict[str, np.ndarray], build: BoxBuild | None, flaps: bool, joint: bool,
                  folds: bool) -> dict[float, list[FacePatch]]:
    """{face sign: its patches} of a box panel's two large faces, for the radar: the face's visible flat part
    (with ``folds``: r = t short of each folded edge and of where the neighbouring panels cover it; else
    the whole geom face, the ideal box), cut where a minor flap (``flaps``, the floor's inner face) or the
    glue tab (``joint``) lies on it. ``halves``: {part: geom half sizes} of the box's panels (bottom, front,
    left: the box's outer half sizes hx, hy, hz and the wall half thickness follow). Patches tile the face's
    visible part; facets outside them (trimmed by the folds) do not echo."""
    hx, hy, w = (float(v) for v in halves["bottom"])
    hz = float(halves["front"][2])
    slab, wall, floor = PANELS[part]
    t = build.board.thickness_m if build is not None else 0.0
    r = t if folds else 0.0
    cover = 2 * w if folds else 0.0  # a neighbouring panel's thickness covering the face's edge
    half = np.asarray(halves[part], dtype=float)
    out: dict[float, list[FacePatch]] = {}
    for sign in (1.0, -1.0):
        plane = [a for a in range(3) if a != slab]
        lo = [-half[plane[0]], -half[plane[1]]]
        hi = [half[plane[0]], half[plane[1]]]
        inner = (floor and sign > 0) or (wall and sign == _inner_sign(part))
        if floor and sign < 0:
            out[sign] = [FacePatch(slab, sign, tuple(lo), tuple(hi))]  # lies on the table: never seen
            continue
        if folds and (floor or wall):
            if floor:  # the walls stand on it; the visible floor ends r short of their inner faces
                lo = [lo[0] + cover + r, lo[1] + cover + r]
                hi = [hi[0] - cover - r, hi[1] - cover - r]
            else:
                k = 0  # the horizontal in-plane axis (x of front/back, y of left/right), then z
                covered = cover if (inner and part in ("front", "back")) else 0.0
                lo[k], hi[k] = lo[k] + covered + r, hi[k] - covered - r
                lo[1] = lo[1] + (cover if inner else 0.0) + r  # the floor (inside) / the table (outside) fold
        patches = [FacePatch(slab, sign, tuple(lo), tuple(hi))]
        if flaps and floor and inner and build is not None:
            length = 0 if hx > hy else 1  # RSC: the major flaps on the length panels, minors from the ends
            edge = (hx, hy)[length] - min(hx, hy)  # a minor flap is half the box's width deep
            # The minor flaps at the slab's top, where MuJoCo's items stand, the major band one caliper
            # lower: an item over a flap stands on it, one over the band a caliper above it (never inside).
            patches = _split(patches[0], length, (-edge, edge), (0.0, -t, 0.0))
        if joint and wall and build is not None and part == build.joint_panel and inner == build.joint_inside:
            corner = build.joint_corner[0] if part in ("front", "back") else build.joint_corner[1]
            p = patches[0]
            if corner > 0:
                patches = _split(p, 0, (p.hi[0] - build.joint_tab_m,), (0.0, t))
            else:
                patches = _split(p, 0, (p.lo[0] + build.joint_tab_m,), (t, 0.0))
        out[sign] = patches
    return out


def _inner_sign(part: str) -> float:
    """The sign (along its slab axis) of a wall's face towards the box's inside."""
    return 1.0 if part in ("front", "left") else -1.0


def _split(p: FacePatch, k: int, cuts: tuple[float, ...], raises: tuple[float, ...]) -> list[FacePatch]:
    """Patch p cut along its in-plane axis k at ``cuts`` (ascending) into len(cuts) + 1 patches raised by
    ``raises``; pieces outside p are dropped."""
    edges = [p.lo[k]] + [min(max(c, p.lo[k]), p.hi[k]) for c in cuts] + [p.hi[k]]
    out = []
    for a, b, rz in zip(edges[:-1], edges[1:], raises):
        if b - a <= 1e-9:
            continue
        lo, hi = list(p.lo), list(p.hi)
        lo[k], hi[k] = a, b
        out.append(FacePatch(p.axis, p.sign, tuple(lo), tuple(hi), rz))
    return out


def patch_facets(points: np.ndarray, normals: np.ndarray, du: np.ndarray, dv: np.ndarray,
                 faces: dict[float, list[FacePatch]], slab: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box panel's geom-frame facets (points, outward normals, du, dv: ``geometry.sample_geom_facets``'s
    cells, du along the face's first in-plane axis) shaped by its faces' patches: each cell on a large face
    clipped to the patches' extent (zero area when outside: it no longer echoes) and moved out by the
    raise of the patch holding its centre. Facets on the panel's narrow edge faces are left as they are."""
    p, du, dv = points.copy(), du.copy(), dv.copy()
    for sign, patches in faces.items():
        on = normals[:, slab] * sign > 0.5
        if not on.any():
            continue
        plane = [a for a in range(3) if a != slab]
        lo = np.min([pt.lo for pt in patches], axis=0)
        hi = np.max([pt.hi for pt in patches], axis=0)
        for k, size in ((0, du), (1, dv)):
            c = p[on, plane[k]]
            a = np.clip(c - size[on] / 2, lo[k], hi[k])
            b = np.clip(c + size[on] / 2, lo[k], hi[k])
            size[on] = b - a
            p[on, plane[k]] = np.where(b > a, (a + b) / 2, c)
        idx = np.flatnonzero(on)
        for pt in patches:
            if pt.raise_m == 0.0:
                continue
            inside = np.ones(len(idx), dtype=bool)
            for k in range(2):
                c = p[idx, plane[k]]
                inside &= (c >= pt.lo[k]) & (c <= pt.hi[k])
            p[idx[inside], slab] += sign * pt.raise_m
    return p, du, dv
