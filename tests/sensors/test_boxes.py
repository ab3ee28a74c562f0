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
