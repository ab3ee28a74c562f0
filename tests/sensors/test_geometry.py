"""Surface sampling areas and normals, and the segment-through-box test, on hand-made cases."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from muse_envs.sensors.geometry import (
    facet_curvatures,
    sample_geom_facets,
    sample_geom_surface,
    segments_cross_boxes,
)

G = mujoco.mjtGeom


def _ellipsoid_area(a: float, b: float, c: float) -> float:
    """Numerical surface area of an ellipsoid (independent of the sampler: a fine (u, v) quadrature)."""
    u, v = np.meshgrid(np.linspace(0, np.pi, 801), np.linspace(0, 2 * np.pi, 1601), indexing="ij")
    du, dv = np.pi / 800, 2 * np.pi / 1600
    xu = np.stack([a * np.cos(u) * np.cos(v), b * np.cos(u) * np.sin(v), -c * np.sin(u)], -1)
    xv = np.stack([-a * np.sin(u) * np.sin(v), b * np.sin(u) * np.cos(v), 0 * u], -1)
    return float(np.linalg.norm(np.cross(xu, xv), axis=-1)[:-1, :-1].sum() * du * dv)


CASES = [
    (G.mjGEOM_BOX, (0.07, 0.09, 0.0025), 8 * (0.07 * 0.09 + 0.07 * 0.0025 + 0.09 * 0.0025)),
    (G.mjGEOM_SPHERE, (0.037, 0, 0), 4 * np.pi * 0.037 ** 2),
    (G.mjGEOM_CYLINDER, (0.033, 0.061, 0), 2 * np.pi * 0.033 * 0.122 + 2 * np.pi * 0.033 ** 2),
    (G.mjGEOM_CAPSULE, (0.015, 0.045, 0), 2 * np.pi * 0.015 * 0.09 + 4 * np.pi * 0.015 ** 2),
    (G.mjGEOM_ELLIPSOID, (0.05, 0.03, 0.02), _ellipsoid_area(0.05, 0.03, 0.02)),
]


@pytest.mark.parametrize("geom_type, size, area", CASES)
def test_sampled_area_matches_analytic(geom_type, size, area):
    pts, nrm, areas = sample_geom_surface(geom_type, np.array(size), 0.01)
    assert areas.sum() == pytest.approx(area, rel=0.02)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", pts, nrm) > 0)  # outward: normals point away from the centre


def test_points_lie_on_the_surface_and_are_deterministic():
    pts, _, _ = sample_geom_surface(G.mjGEOM_CYLINDER, np.array([0.04, 0.02, 0]), 0.005)
    side = np.abs(np.abs(pts[:, 2]) - 0.02) > 1e-12
    np.testing.assert_allclose(np.hypot(pts[side, 0], pts[side, 1]), 0.04)
    assert np.all(np.hypot(pts[~side, 0], pts[~side, 1]) <= 0.04)
    again, _, _ = sample_geom_surface(G.mjGEOM_CYLINDER, np.array([0.04, 0.02, 0]), 0.005)
    np.testing.assert_array_equal(pts, again)
    e, _, _ = sample_geom_surface(G.mjGEOM_ELLIPSOID, np.array([0.05, 0.03, 0.02]), 0.01)
    np.testing.assert_allclose(((e / [0.05, 0.03, 0.02]) ** 2).sum(axis=1), 1.0, atol=1e-9)


def test_spacing_controls_density():
    n1 = len(sample_geom_surface(G.mjGEOM_BOX, np.array([0.1, 0.1, 0.1]), 0.02)[0])
    n2 = len(sample_geom_surface(G.mjGEOM_BOX, np.array([0.1, 0.1, 0.1]), 0.01)[0])
    assert n1 == 6 * 10 * 10 and n2 == 6 * 20 * 20


def test_unsupported_geom_names_the_type():
    with pytest.raises(ValueError, match="unsupported geom type"):
        sample_geom_surface(G.mjGEOM_PLANE, np.array([1.0, 1.0, 0.1]), 0.01)
    with pytest.raises(ValueError, match="spacing_m"):
        sample_geom_surface(G.mjGEOM_BOX, np.ones(3), 0.0)


def _rot_z(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_segment_box_crossings_hand_made():
    origin = np.zeros(3)
    centers = np.array([[1.0, 0, 0], [1.0, 1.0, 0]])
    rots = np.stack([np.eye(3), _rot_z(45)])
    halves = np.array([[0.1, 0.1, 0.1], [0.1, 0.1, 0.1]])
    points = np.array([
        [2.0, 0.0, 0.0],  # straight through box 0
        [0.5, 0.0, 0.0],  # stops short of box 0
        [1.0, 0.0, 0.0],  # inside box 0: not behind it
        [0.9, 0.0, 0.0],  # on box 0's near face
        [1.1, 0.0, 0.0],  # on box 0's far face: the segment crossed box 0's inside
        [2.0, 2.0, 0.0],  # through the rotated box 1 along its diagonal
        [2.0, 0.3, 0.0],  # misses both
        [2.0, 0.0, 0.35],  # passes over box 0
    ])
    got = segments_cross_boxes(origin, points, centers, rots, halves)
    want = np.array([[1, 0], [0, 0], [0, 0], [0, 0], [0, 0], [0, 1], [0, 0], [0, 0]], dtype=bool)
    np.testing.assert_array_equal(got, want)


def test_rotated_box_corner_case():
    # Box 1 rotated 45 deg: its corner reaches 0.1 * sqrt(2) = 0.141 from the centre along y. A segment
    # passing 0.12 from the centre hits the rotated box but would miss the unrotated one.
    origin = np.array([0.0, 0.12, 0.0])
    p = np.array([[2.0, 0.12, 0.0]])
    c, h = np.array([[1.0, 0.0, 0.0]]), np.array([[0.1, 0.1, 0.1]])
    assert segments_cross_boxes(origin, p, c, _rot_z(45)[None], h)[0, 0]
    assert not segments_cross_boxes(origin, p, c, np.eye(3)[None], h)[0, 0]


def test_axis_parallel_segment_inside_slab():
    # Segment parallel to two axes: only the third slab interval decides.
    c, h = np.array([[0.0, 0.0, 1.0]]), np.array([[0.2, 0.2, 0.05]])
    for x0, want in ((0.0, True), (0.19, True), (0.21, False)):
        hit = segments_cross_boxes(np.array([x0, 0.0, 0.0]), np.array([[x0, 0.0, 2.0]]), c, np.eye(3)[None], h)
        assert hit[0, 0] == want, x0


def test_compiled_wall_losses_equal_the_reference_slab_test():
    """The radar scene's compiled wall-loss kernel (kernels.wall_losses, pruned by kernels.occluder_frames'
    angular rectangles) gives exactly radar.two_way_wall_loss_db (the (N, M) slab test) on random rotated
    boxes, some opaque, and points in, on, behind and beside them, seen from a tilted radar frame."""
    from muse_envs.sensors.kernels import occluder_frames, wall_losses
    from muse_envs.sensors.radar import two_way_wall_loss_db

    rng = np.random.default_rng(11)
    m, n = 12, 400
    centers = rng.uniform(-0.3, 0.3, (m, 3)) + [0.0, 0.0, 1.0]
    rots = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(m)])
    rots[:3] = np.eye(3)  # axis-aligned boxes: segments parallel to their slabs
    halves = rng.uniform(0.01, 0.15, (m, 3))
    one_way = rng.uniform(0.2, 2.0, m)
    one_way[[4, 9]] = np.inf  # opaque: hides what lies behind it
    origin = np.array([0.02, -0.01, 0.0])
    radar_rot = _rot_z(20) @ np.linalg.qr(np.eye(3) + 0.1 * rng.normal(size=(3, 3)))[0]
    radar_rot *= np.sign(np.diag(radar_rot))  # columns right, up, forward ~ world x, y, z
    pts = np.concatenate([rng.uniform(-0.5, 0.5, (n, 3)) + [0.0, 0.0, 1.2],
                          centers + (rots @ (halves * rng.choice([-1, 1], (m, 3)))[..., None])[..., 0],  # corners
                          centers,  # inside a box: that box not counted
                          np.column_stack([np.zeros(5), np.zeros(5), np.linspace(0.5, 2, 5)])])  # axis rays
    want = two_way_wall_loss_db(origin, pts, centers, rots, halves, one_way)
    rects, table = occluder_frames(origin, radar_rot, centers, rots, halves, 1e-4)
    got = wall_losses(pts, origin, radar_rot, rects, table, one_way)
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(want)
    np.testing.assert_allclose(got[fin], want[fin], rtol=1e-12, atol=0)
    assert (want[fin] > 0).sum() > 50 and (want == 0).sum() > 50 and np.isinf(want).sum() > 10



def test_facet_curvatures_of_the_primitives():
    """Normal curvature along each facet's tangent and along normal x tangent, and the tangent line's
    geodesic curvature: a sphere 1 / a both ways with its latitude circles at cot(theta) / a; a cylinder's
    side 1 / r round it, 0 along it; a disc's rings 1 / r_ring towards the centre; a box 0."""
    lam = 0.005
    a = 0.03
    f = sample_geom_facets(G.mjGEOM_SPHERE, np.array([a]), 0.02, lam)
    c = facet_curvatures(G.mjGEOM_SPHERE, np.array([a]), f)
    np.testing.assert_allclose(c[:, :2], 1 / a)
    theta = np.arccos(np.clip(f[1][:, 2], -1, 1))
    ring = np.sin(theta) > 1e-6
    np.testing.assert_allclose(c[ring, 2], 1 / np.tan(theta[ring]) / a, rtol=1e-9)
    r, h = 0.033, 0.061
    f = sample_geom_facets(G.mjGEOM_CYLINDER, np.array([r, h]), 0.02, lam)
    c = facet_curvatures(G.mjGEOM_CYLINDER, np.array([r, h]), f)
    side = np.abs(f[1][:, 2]) < 1e-9
    np.testing.assert_allclose(c[side], np.tile([1 / r, 0.0, 0.0], (side.sum(), 1)), atol=1e-12)
    rho = np.hypot(f[0][~side, 0], f[0][~side, 1])
    disc = c[~side]
    np.testing.assert_allclose(disc[:, :2], 0.0)
    # The rings bend towards the centre: along +w (n x t) on the top disc, -w on the bottom one.
    sign = np.sign(f[1][~side, 2])
    np.testing.assert_allclose(disc[rho > 1e-9, 2], (sign / np.maximum(rho, 1e-12))[rho > 1e-9], rtol=1e-9)
    f = sample_geom_facets(G.mjGEOM_BOX, np.array([0.05, 0.04, 0.03]), 0.02, lam)
    assert not facet_curvatures(G.mjGEOM_BOX, np.array([0.05, 0.04, 0.03]), f).any()
