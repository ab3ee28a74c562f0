"""Real boxes for the radar (sensors.boxes) and the multi-bounce paths inside them (scattering)."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import muse_envs  # noqa: F401
from muse_envs.sensors import scene_sensors
from muse_envs.sensors.boxes import LEAN_TOP_M, WARP_LIMIT_PER_M, PanelShape, bend_facets
from muse_envs.sensors.geometry import facet_curvatures, sample_geom_facets, segments_cross_boxes
from muse_envs.sensors.kernels import segment_losses
from muse_envs.sensors.scattering import REF_RCS_M2, RadarSurface, ScatteringModel, _specular, face_mirror

G = mujoco.mjtGeom
MODEL = ScatteringModel({"pec": RadarSurface((), "pec", 0.0)})
LAM = 2 * np.pi / MODEL.k
POL = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)


def _db(x):
    return 10 * np.log10(x)


def _field(tx, rx, amp, radar, dist):
    d1, d2 = np.linalg.norm(tx - radar, axis=1), np.linalg.norm(rx - radar, axis=1)
    return np.sum(amp * np.exp(-1j * MODEL.k * (d1 + d2)) * dist ** 2 / (d1 * d2))


# ------------------------------------------------------------------------------------------ triple bounce
def _trihedral(a):
    """Three metal squares of side a meeting at the origin (floor z = 0, walls x = 0 and y = 0): their
    inner faces' facets, the face each lies on, and the three mirror rows (floor first, as a box's)."""
    parts = []
    for face, axis in enumerate((2, 0, 1)):
        half = np.full(3, a / 2)
        half[axis] = 1e-4
        c = np.full(3, a / 2)
        c[axis] = -1e-4
        f = sample_geom_facets(G.mjGEOM_BOX, half, LAM / 2, LAM)
        keep = f[1][:, axis] > 0.5
        curv = facet_curvatures(G.mjGEOM_BOX, half, f)
        parts.append((f[0][keep] + c, f[1][keep], f[2][keep], f[3][keep], f[4][keep], curv[keep],
                      np.full(keep.sum(), face), face_mirror(c, np.eye(3), half, axis, 1.0)))
    facets = [np.concatenate([p[i] for p in parts]) for i in range(7)]
    return facets, np.array([p[7] for p in parts])


def _trihedral_rcs(a, direction, dist=300.0, triple=True, double=True):
    (p, n, t, du, dv, curv, face), mir = _trihedral(a)
    radar = dist * np.asarray(direction, float) / np.linalg.norm(direction)
    mats, groups = np.zeros(len(p), dtype=int), np.zeros(len(p), dtype=int)
    mm, mg, mw = np.zeros(3, dtype=int), np.zeros(3, dtype=int), np.array([False, True, True])
    tx, rx = [p], [p]
    amp = [MODEL.monostatic(p, n, t, du, dv, mats, np.zeros(len(p)), radar, POL, curv)]
    if double:
        _, a1, a2, am = MODEL.images(p, n, t, du, dv, mats, groups, radar, POL, mir, mm, mg, mw, curv, facet_face=face)
        tx, rx, amp = tx + [a1], rx + [a2], amp + [am]
    if triple:
        _, a1, a2, am, _ = MODEL.double_images(p, n, t, du, dv, mats, groups, radar, POL, mir, mm, mg, mw, face, curv)
        tx, rx, amp = tx + [a1], rx + [a2], amp + [am]
    f = _field(np.vstack(tx), np.vstack(rx), np.concatenate(amp), radar, dist)
    return float(abs(f) ** 2 * REF_RCS_M2)


def test_square_trihedral_returns_its_po_rcs_on_boresight():
    """A metal square trihedral (edge a) seen along its symmetry axis, far field: sigma = 12 pi a^4 /
    lambda^2 (the triple bounce through its effective aperture). Each corner path counted once: twice
    would read 6 dB high. Measured -0.4 dB."""
    a = 0.05
    want = 12 * np.pi * a ** 4 / LAM ** 2
    assert _db(_trihedral_rcs(a, [1, 1, 1])) == pytest.approx(_db(want), abs=1.0)
    # Single and double bounces alone: the faces and their dihedrals are off their specular directions.
    assert _trihedral_rcs(a, [1, 1, 1], triple=False) < want / 1000


def test_trihedral_pattern_falls_off_its_axis():
    """A trihedral is a wide-angle retroreflector: within 3 dB of its peak 15 deg off the axis in
    elevation, and well down 35 deg off it (its effective aperture shrinks to nothing)."""
    a = 0.05

    def at(el_deg):
        e = np.radians(el_deg)
        return _trihedral_rcs(a, [np.cos(e) / np.sqrt(2), np.cos(e) / np.sqrt(2), np.sin(e)])

    peak = at(35.26)
    assert _db(peak) - _db(at(20.26)) < 4.5
    assert _db(peak) - _db(at(70.26)) > 10


# ------------------------------------------------------------------------------------------ warped panels
def _plate_field(shape, spacing, radar):
    """Near-field two-way field of a warped 20 x 14 cm metal plate (its +z face), facets at ``spacing``."""
    half = np.array([0.1, 0.07, 1e-4])
    f = sample_geom_facets(G.mjGEOM_BOX, half, spacing, LAM)
    keep = f[1][:, 2] > 0.5
    p, n, t, du, dv = (x[keep] for x in f)
    curv = facet_curvatures(G.mjGEOM_BOX, half, f)[keep]
    p, n, t, curv = bend_facets(p, n, t, curv, half, shape)
    amp = MODEL.monostatic(p, n, t, du, dv, np.zeros(len(p), dtype=int), np.zeros(len(p)), radar, POL, curv)
    return _field(p, p, amp, radar, 1.0)


@pytest.mark.parametrize("w", [0.3, -0.5])
def test_warped_facets_match_a_fine_po_integral(w):
    """A warped plate's 2 cm facets (bent, tilted, with the bow's curvature) against the same warped
    surface sampled at lambda / 8, 0.6 m away, broadside and 10 deg off (measured within 0.1 dB; 20 deg
    off, 28 dB under the peak, even flat facets are 1.4 dB off): within 0.5 dB. The warp matters: a plate
    bowed towards the radar at the TAPPI limit spreads its specular flash (10 deg off broadside it echoes
    6.8 dB more than the flat plate), one bowed away focuses it (7.6 dB less there)."""
    shape = PanelShape(slab_axis=2, warp_axis=0, warp_per_m=w)
    for th in (0.0, np.radians(10)):
        radar = 0.6 * np.array([np.sin(th), 0.0, np.cos(th)])
        coarse = abs(_plate_field(shape, 0.02, radar)) ** 2
        fine = abs(_plate_field(shape, LAM / 8, radar)) ** 2
        assert _db(coarse) == pytest.approx(_db(fine), abs=0.5)
    radar = 0.6 * np.array([np.sin(np.radians(10)), 0.0, np.cos(np.radians(10))])
    flat, out, in_ = (_db(abs(_plate_field(PanelShape(2, 0, w_), 0.02, radar)) ** 2)
                      for w_ in (0.0, WARP_LIMIT_PER_M, -WARP_LIMIT_PER_M))
    assert out - flat > 5 and flat - in_ > 5


def test_a_warped_mirror_reflects_from_its_bowed_surface():
    """A warped face's specular point lies on the bowed surface h(s) = w (S^2 - s^2) / 2 and the law of
    reflection holds about its local normal there."""
    row = face_mirror(np.zeros(3), np.eye(3), np.array([0.1, 0.07, 0.0025]), 2, 1.0)
    row[11], row[12] = 0.5, 0.0  # warp along u (x)
    mirrors = np.ascontiguousarray(row[None, :])
    s, o = np.array([0.03, 0.01, 0.05]), np.array([-0.4, 0.2, 0.5])
    ok, x, img, nl = _specular(mirrors, 0, *s, *o)
    assert ok
    big = 0.1
    h = 0.5 * 0.5 * (big ** 2 - x[0] ** 2)
    assert x[2] - 0.0025 == pytest.approx(h, abs=2e-5)  # on the bowed surface (to first order)
    din, dout = (s - x) / np.linalg.norm(s - x), (o - x) / np.linalg.norm(o - x)
    bis = (din + dout) / np.linalg.norm(din + dout)
    assert np.degrees(np.arccos(min(1.0, bis @ nl))) < 0.05
    assert nl[0] == pytest.approx(0.5 * x[0], rel=0.05)  # tilted by the slope h' = -w s
    flat = mirrors.copy()
    flat[0, 11] = 0.0
    _, _, _, n0 = _specular(flat, 0, *s, *o)
    np.testing.assert_allclose(n0, [0, 0, 1])


def test_bend_keeps_edges_and_leans_about_the_bottom_edge():
    half = np.array([0.08, 0.0025, 0.07])
    f = sample_geom_facets(G.mjGEOM_BOX, half, 0.02, LAM)
    curv = facet_curvatures(G.mjGEOM_BOX, half, f)
    lean = np.arctan2(LEAN_TOP_M, 0.14)
    p, n, t, c = bend_facets(f[0], f[1], f[2], curv, half, PanelShape(1, 0, 0.4, lean))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    np.testing.assert_allclose(np.sum(n * t, axis=1), 0.0, atol=1e-12)
    # The top facets move by the warp h(x) = w (S^2 - x^2) / 2 along the slab axis and back by the lean
    # (3 mm at the top); the bottom face stays on the table.
    top = f[0][:, 2] > half[2] - 1e-9
    bottom = f[0][:, 2] < -half[2] + 1e-9
    h = 0.5 * 0.4 * (0.08 ** 2 - f[0][top, 0] ** 2)
    np.testing.assert_allclose(p[top, 1] - f[0][top, 1], h - 2 * half[2] * np.sin(lean), atol=5e-5)
    assert np.abs(p[bottom, 2] - f[0][bottom, 2]).max() < 1e-4


# ------------------------------------------------------------------------------------------ leg losses
def test_segment_losses_match_the_slab_test():
    """segment_losses against geometry.segments_cross_boxes on random segments and boxes."""
    rng = np.random.default_rng(3)
    m = 6
    centres = rng.uniform(-0.2, 0.2, (m, 3))
    rots = np.array([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(m)])
    halves = rng.uniform(0.01, 0.08, (m, 3))
    one_way = rng.uniform(0.5, 3.0, m)
    starts, ends = rng.uniform(-0.4, 0.4, (400, 3)), rng.uniform(-0.4, 0.4, (400, 3))
    none = np.full(400, -1, dtype=np.int64)
    got = segment_losses(starts, ends, none, none, centres, rots, halves, one_way, 1e-4)
    want = np.array([segments_cross_boxes(a, b[None], centres, rots, halves)[0] @ one_way
                     for a, b in zip(starts, ends)])
    np.testing.assert_allclose(got, want)
    assert (got > 0).sum() > 50  # the test crosses boxes
    skip = np.zeros(400, dtype=np.int64)  # box 0 skipped
    got0 = segment_losses(starts, ends, skip, none, centres, rots, halves, one_way, 1e-4)
    want0 = np.array([segments_cross_boxes(a, b[None], centres, rots, halves)[0, 1:] @ one_way[1:]
                      for a, b in zip(starts, ends)])
    np.testing.assert_allclose(got0, want0)


# ------------------------------------------------------------------------------------------ in the scenes
def _shapes(seed, env_id="MuseEnvs/RadarBoxOpen-v0"):
    env = gym.make(env_id)
    u = env.unwrapped
    u.reset(seed=seed)
    rm = scene_sensors.radar_model(u)
    out = dict(rm._shapes)
    env.close()
    return out


def test_box_shapes_are_drawn_per_scene_within_their_tolerances():
    a, b, c = _shapes(3), _shapes(3), _shapes(4)
    assert a == b and a != c
    boxes = {k.rsplit("_", 1)[0] for k in a if k.endswith("_bottom")}
    assert len(boxes) >= 2  # RadarBoxOpen: two or three boxes, each with its six panels
    assert len(a) == 6 * len(boxes)
    for name, sh in a.items():
        assert abs(sh.warp_per_m) <= WARP_LIMIT_PER_M
        if name.endswith("_bottom"):
            assert sh.warp_per_m >= 0  # a floor bows up: the box stands on its edges
        if name.endswith(("_front", "_back", "_left", "_right")):
            assert 0 < abs(sh.lean_rad) <= np.arctan2(LEAN_TOP_M, 0.09)
        else:
            assert sh.lean_rad == 0.0


# ------------------------------------------------------------------------------------------ divergence
def _bowed_row(centre, normal, u, half, w, axis_flag):
    row = np.zeros(15)
    row[:3], row[3:6], row[6:9] = centre, normal, u
    row[9], row[10], row[11], row[12] = half[0], half[1], w, axis_flag
    row[14] = half[axis_flag]
    return row


def _trace(p, d, rows, n_legs_after):
    """Exact ray trace through bowed mirror rows (h(s) = w (S^2 - s^2) / 2 towards the normal, s along the
    warp axis): Newton on the surface equation at each, reflection about the exact normal there, then a
    straight leg of ``n_legs_after`` m. Returns the end point, the final direction, the bounce points and
    their normals."""
    xs, ns = [], []
    for row in rows:
        c, m, u = row[:3], row[3:6], row[6:9]
        ax = u if row[12] == 0 else np.cross(m, u)
        w, big = row[11], row[14]
        t = -((p - c) @ m) / (d @ m)
        for _ in range(30):
            x = p + t * d
            s = (x - c) @ ax
            f = (x - c) @ m - 0.5 * w * (big ** 2 - s ** 2)
            df = d @ m + w * s * (d @ ax)
            t -= f / df
        x = p + t * d
        s = (x - c) @ ax
        n = m + w * s * ax
        n /= np.linalg.norm(n)
        d = d - 2 * (d @ n) * n
        p = x
        xs.append(x), ns.append(n)
    return p + n_legs_after * d, d, np.array(xs), np.array(ns)


def test_two_bowed_faces_spread_as_a_traced_ray_tube():
    """The divergence factor through two bowed faces (a box's inner corner: floor, then wall) against an
    independent geometrical-optics calculation, a ray tube traced exactly through the two bowed surfaces:
    the field goes as 1 / sqrt(tube area), and flat faces would spread it over the square of the unfolded
    path length, so DF = length / sqrt(area) at the facet. Within 0.1 % (measured 1e-6) for bows at the
    TAPPI limit either way (-0.7 and +1.0 dB) and at four times it (-3.6 dB)."""
    from muse_envs.sensors.scattering import _specular, _spreading
    radar = np.array([-0.5, -0.3, 0.35])
    facet = np.array([0.05, 0.04, 0.09])  # in front of the wall x = 0.1, above the floor z = 0
    for wa, wb in [(WARP_LIMIT_PER_M, -WARP_LIMIT_PER_M), (-WARP_LIMIT_PER_M, WARP_LIMIT_PER_M), (2.2, 2.2)]:
        floor = _bowed_row([0.0, 0.0, 0.0], [0, 0, 1.0], [1.0, 0, 0], (0.1, 0.12), wa, 0)
        wall = _bowed_row([0.1, 0.0, 0.07], [-1.0, 0, 0], [0, 1.0, 0], (0.12, 0.07), wb, 0)
        rows = np.array([floor, wall])
        # The kernel's chain: the facet lit from the radar's double image (floor a, then wall b).
        sa = (radar - rows[0, :3]) @ rows[0, 3:6]
        r1 = radar - 2 * sa * rows[0, 3:6]
        ok_b, xb, _, _ = _specular(rows, 1, *facet, *r1)
        ok_a, xa, _, _ = _specular(rows, 0, *xb, *radar)
        assert ok_a and ok_b
        # The central ray traced exactly from the radar through the kernel's first bounce point, and the
        # factor along it; then a tube of rays round it, traced to the same distance past the wall.
        d0 = (xa - radar) / np.linalg.norm(xa - radar)
        s3 = np.linalg.norm(facet - xb)
        end0, _, xs, ns = _trace(radar, d0, rows, s3)
        assert np.linalg.norm(end0 - facet) < 5e-3  # the kernel's specular points are the ray's, near enough
        axes = np.array([rows[0, 6:9], rows[1, 6:9]])
        df = _spreading(radar, xs, ns, np.array([wa, wb]), axes, end0)
        e1 = np.cross(d0, [0, 0, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d0, e1)
        eps = 1e-6

        def tube(rows_):
            end0, dend, _, _ = _trace(radar, d0, rows_, s3)
            cols = []
            for e in (e1, e2):
                dd = d0 + eps * e
                end = _trace(radar, dd / np.linalg.norm(dd), rows_, s3)[0]
                delta = end - end0
                cols.append(delta - (delta @ dend) * dend)  # across the final ray
            return np.linalg.norm(np.cross(cols[0], cols[1])) / eps ** 2
        # Flat faces would spread the tube to the square of the unfolded path length.
        length = np.linalg.norm(xs[0] - radar) + np.linalg.norm(xs[1] - xs[0]) + s3
        want = length / np.sqrt(tube(rows))
        assert abs(df) == pytest.approx(want, rel=1e-3), (wa, wb)
    assert abs(abs(df) - 1) > 0.1  # the strong bows change the spreading


# ------------------------------------------------------------------------------------------ boxes as built
def _scene_model(seed, env_id="MuseEnvs/RadarBoxOpen-v0", **levers):
    """A RadarSceneModel of a scene with some of its box levers set (flaps, glue_joint, fold_radii, ...)."""
    env = gym.make(env_id)
    u = env.unwrapped
    u.reset(seed=seed)
    rm = scene_sensors.RadarSceneModel(u, scene_sensors.scene_radar_config())
    for k, v in levers.items():
        setattr(rm, k, v)
    rm.reset()
    return env, u, rm


def _rows_of(rm, u, name):
    """The mirror rows (sensors.scene_sensors layout) of the panel geom ``name``."""
    k = list(rm._geoms).index(u.model.geom(name).id)
    return rm._mirror_rows[rm._mirror_rows[:, 0] == k]


def test_box_builds_are_drawn_per_scene_within_their_cited_ranges():
    from muse_envs.sensors import materials as mt
    from muse_envs.sensors.boxes import GLUE_TAB_M
    builds = []
    for seed in (3, 3, 4):
        env, u, rm = _scene_model(seed)
        builds.append(dict(rm._builds))
        env.close()
    assert builds[0] == builds[1] and builds[0] != builds[2]
    for b in builds[0].values():
        lo, hi = mt.LINER_CALIPER_M
        assert lo <= b.board.liner_m <= hi
        assert mt.BOARD_CALIPER_M[0] <= b.board.caliper_m <= mt.BOARD_CALIPER_M[1]
        assert mt.MEDIUM_CALIPER_M[0] <= b.board.medium_m <= mt.MEDIUM_CALIPER_M[1]
        assert mt.FLUTE_PITCH_M[0] <= b.board.pitch_m <= mt.FLUTE_PITCH_M[1]
        assert b.board.thickness_m == pytest.approx(b.board.caliper_m)
        assert GLUE_TAB_M[0] <= b.joint_tab_m <= GLUE_TAB_M[1]
        sx, sy = b.joint_corner
        assert b.joint_panel in ({"front" if sy < 0 else "back", "left" if sx < 0 else "right"})


def test_boxes_get_their_own_board():
    """Each box's panels reflect and transmit with its own drawn board; the previous dense board on request."""
    from muse_envs.sensors.scattering import normal_reflectivity_db
    env, u, rm = _scene_model(2)
    levels = {inst: normal_reflectivity_db(rm.scattering.surfaces[rm.scattering.index[f"cardboard@{inst}"]])
              for inst in rm._builds}
    g = u.model.geom(f"{next(iter(rm._builds))}_front").id
    assert rm.scattering.names[rm._mat[g]] == f"cardboard@{next(iter(rm._builds))}"
    assert len(set(np.round(list(levels.values()), 3))) == len(levels)  # boards differ box to box
    env.close()
    env, u, rm = _scene_model(2, board_dense=True)
    for inst in rm._builds:
        surf = rm.scattering.surfaces[rm.scattering.index[f"cardboard@{inst}"]]
        assert normal_reflectivity_db(surf) == pytest.approx(-7.2, abs=0.2)
    env.close()


def test_floor_flaps_follow_the_regular_slotted_container():
    """A box's floor from inside (FEFCO 0201): two minor-flap bands, each half the box's width deep from an
    end wall, at the slab top, and between them the major flaps one board caliper lower; the bands end a
    fold radius (one caliper) short of the walls' inner faces."""
    from muse_envs.objects import BOX_WALL
    env, u, rm = _scene_model(0)
    for inst, build in rm._builds.items():
        t = build.board.thickness_m
        hx, hy = rm._half[u.model.geom(f"{inst}_bottom").id][:2]
        rows = _rows_of(rm, u, f"{inst}_bottom")
        assert len(rows) == 3 and len(set(rows[:, 14])) == 1  # one panel
        k = 0 if hx > hy else 1  # the length axis (u: x, v: y for the floor's +z face)
        centre, half = rows[:, 7 + k], rows[:, 9 + k]
        order = np.argsort(centre)
        np.testing.assert_allclose(rows[order, 11], [0.0, -t, 0.0])
        big, small = max(hx, hy), min(hx, hy)
        np.testing.assert_allclose(half[order[1]], big - small)  # the major band between the minor flaps
        np.testing.assert_allclose((centre + half)[order[2]], big - BOX_WALL - t)  # a fold radius short
        np.testing.assert_allclose(rows[:, 10 - k], small - BOX_WALL - t)
    env.close()
    env, u, rm = _scene_model(0, flaps=False, fold_radii=False, glue_joint=False)
    for inst in rm._builds:
        rows = _rows_of(rm, u, f"{inst}_bottom")
        half = rm._half[u.model.geom(f"{inst}_bottom").id]
        assert len(rows) == 1 and rows[0, 11] == 0.0
        np.testing.assert_allclose(rows[0, 9:11], half[:2])  # the whole slab face: the previous model
    env.close()


def test_glue_joint_lies_on_one_wall():
    """The manufacturer's joint: one wall of each box carries the glue tab (1-1/4 to 1-1/2 in) at the joint's
    corner, full height, one caliper proud of its inner face (a mirror row of its own) or of its outer face
    (its facets there moved out)."""
    seen = set()
    for seed in range(6):
        env, u, rm = _scene_model(seed)
        for inst, b in rm._builds.items():
            t = b.board.thickness_m
            for part in ("front", "back", "left", "right"):
                rows = _rows_of(rm, u, f"{inst}_{part}")
                split = b.joint_inside and part == b.joint_panel
                assert len(rows) == (2 if split else 1)
                if split:
                    tab = rows[rows[:, 11] != 0.0]
                    assert len(tab) == 1 and tab[0, 11] == pytest.approx(t)
                    assert 2 * tab[0, 9] == pytest.approx(b.joint_tab_m)
            g = u.model.geom(f"{inst}_{b.joint_panel}").id
            sm = rm._samples[g]
            moved = np.linalg.norm(rm._bent[g][0] - sm.points, axis=1)
            seen.add(b.joint_inside)
            if not b.joint_inside:  # the tab on the outside: the outer face's facets there stand out by t
                slab = int(np.argmin(rm._half[g]))
                outer = sm.normals[:, slab] * (1.0 if b.joint_panel in ("back", "right") else -1.0) > 0.5
                assert (np.abs(moved[outer] - t) < 2e-3).sum() >= 2
        env.close()
    assert seen == {True, False}


def test_fold_radii_trim_the_walls():
    """Each wall's inner face is flat only up to a fold radius (one caliper) short of its folded edges: its
    two vertical corners (front and back walls also stop at the side walls' inner faces) and the floor;
    not at its free top edge."""
    from muse_envs.objects import BOX_WALL
    env, u, rm = _scene_model(1, glue_joint=False)
    for inst, b in rm._builds.items():
        t = b.board.thickness_m
        for part in ("front", "left"):
            half = rm._half[u.model.geom(f"{inst}_{part}").id]
            (row,) = _rows_of(rm, u, f"{inst}_{part}")
            horiz = half[0] if part == "front" else half[1]
            cover = BOX_WALL if part == "front" else 0.0
            assert row[9] == pytest.approx(horiz - cover - t)
            # Vertically from the floor's fold (the slab top BOX_WALL above the wall's bottom, then r) to
            # the free top edge: half height and centre offset (the v axis runs along +-z).
            assert 2 * row[10] == pytest.approx(2 * half[2] - BOX_WALL - t)
            assert abs(row[8]) == pytest.approx(0.5 * (BOX_WALL + t))
    env.close()


def _stepped_dihedral_field(step, trim=0.0, phi=np.radians(45.0), distance=2000.0):
    """Far-field amplitude of a metal dihedral (wall x = 0, PO facets, a = 8 cm along the fold y, b = 6 cm
    high; floor z = 0 mirror, 6 cm deep) whose floor's y > 0 half is raised by ``step`` (a flap lying on
    it: its own mirror row of the same panel), and whose faces stop ``trim`` short of the fold (a fold
    radius), seen perpendicular to the fold at ``phi`` above the floor."""
    from muse_envs.sensors.boxes import FacePatch, patch_facets
    a, b = 0.08, 0.06
    half = np.array([1e-4, a / 2, b / 2])
    f = sample_geom_facets(G.mjGEOM_BOX, half, LAM / 2, LAM)
    curv = facet_curvatures(G.mjGEOM_BOX, half, f)
    keep = f[1][:, 0] > 0.5
    p, n, t, du, dv, curv = f[0][keep], f[1][keep], f[2][keep], f[3][keep], f[4][keep], curv[keep]
    # The wall's face (+x; in-plane axes y, z) flat only from z = trim (its bottom fold) up, in the geom frame.
    patches = {1.0: [FacePatch(0, 1.0, (-a / 2, -b / 2 + trim), (a / 2, b / 2))]}
    p, du, dv = patch_facets(p, n, du, dv, patches, 0)
    p = p + np.array([0.0, 0.0, b / 2])
    rows = []
    for lo, hi, rz in ((-a / 2, 0.0, 0.0), (0.0, a / 2, step)):
        row = face_mirror(np.array([b / 2 + trim / 2, 0.5 * (lo + hi), rz]), np.eye(3),
                          np.array([b / 2 - trim / 2, 0.5 * (hi - lo), 0.0]), 2, 1.0)
        rows.append(row)
    mir = np.array(rows)
    radar = distance * np.array([np.cos(phi), 0.0, np.sin(phi)])
    mats = np.zeros(len(p), dtype=int)
    along = np.array([0.0, 1.0, 0.0])  # E along the fold (a metal dihedral's co-polarised return is cos 2 psi)
    _, tx, rx, amp = MODEL.images(p, n, t, du, dv, mats, np.zeros(len(p), dtype=int), radar, along, mir,
                                  np.zeros(2, dtype=int), np.zeros(2, dtype=int), np.zeros(2, dtype=bool), curv,
                                  mirror_panel=np.zeros(2, dtype=int))
    return _field(tx, rx, amp, radar, distance) * np.sqrt(REF_RCS_M2)


def test_a_flap_step_shifts_half_a_corner_by_its_phase():
    """A flap's step of height d under half of a corner moves that half's phase centre (the fold line) by d:
    its two-way path changes by 2 d sin(phi): the field is (1 + (1 - d / b) e^{j 2 k d sin phi}) / 2 of the
    unstepped one (the raised half's wall is d shorter), within 1 dB at phase steps of pi/2, 3 pi/2 and
    2 pi; at pi (d = lambda / (4 sin phi), 1.8 mm at 45 deg) the halves cancel, more than 15 dB down. The
    board's t = 3.6-4.8 mm at the diagonal view's ~50 deg is 2 k t cos(theta) = 6-8 rad of such a step."""
    phi = np.radians(45.0)
    flat = _stepped_dihedral_field(0.0, phi=phi)
    want = 8 * np.pi * 0.08 ** 2 * 0.06 ** 2 / LAM ** 2
    assert _db(abs(flat) ** 2) == pytest.approx(_db(want), abs=1.0)
    k = 2 * np.pi / LAM
    for d in (LAM / (8 * np.sin(phi)), 3 * LAM / (8 * np.sin(phi)), LAM / (2 * np.sin(phi))):  # pi/2, 3pi/2, 2pi
        got = abs(_stepped_dihedral_field(d, phi=phi)) ** 2
        closed = abs(0.5 * (1 + (1 - d / 0.06) * np.exp(2j * k * d * np.sin(phi)))) ** 2 * abs(flat) ** 2
        assert _db(got) == pytest.approx(_db(closed), abs=1.0), d
    assert _db(abs(_stepped_dihedral_field(LAM / (4 * np.sin(phi)), phi=phi)) ** 2) < _db(abs(flat) ** 2) - 15


def test_fold_radius_narrows_a_corner_by_its_width():
    """Faces flat only r short of the fold: the dihedral's double bounce comes from faces b - r deep, so at
    45 deg its RCS is 8 pi a^2 (b - r)^2 / lambda^2 (within 0.5 dB; r = 4.2 mm on b = 6 cm is -0.6 dB)."""
    r = 4.2e-3
    got = abs(_stepped_dihedral_field(0.0, trim=r)) ** 2
    assert _db(got) == pytest.approx(_db(8 * np.pi * 0.08 ** 2 * (0.06 - r) ** 2 / LAM ** 2), abs=0.5)
