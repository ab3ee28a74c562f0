"""Surface sampling of MuJoCo primitive geoms and segment-through-box tests, for the radar's scatterers.

The radar sums point scatterers sampled on object surfaces (spec: "at table range every object is in the
near field: sum point scatterers sampled on surfaces"). Each sample carries the outward normal (for
back-face culling and obliquity) and the surface area it stands for (its echo power scales with it).
Sampling is deterministic (no rng) so an object's scatterer set is fixed; every cell is an exact piece of
the surface, so the areas sum to the analytic area (exactly for boxes, cylinders, spheres and capsules,
to the cell-flattening error for ellipsoids).

Sizes follow MuJoCo's ``geom_size``: box = half-sizes; sphere = (radius,); cylinder and capsule =
(radius, half-length of the straight part) along local z; ellipsoid = the three semi-axes.
"""

from __future__ import annotations

import mujoco
import numpy as np

Samples = tuple[np.ndarray, np.ndarray, np.ndarray]  # points (N, 3) m, normals (N, 3), areas (N,) m^2
# Facets: points (N, 3), normals (N, 3), tangents (N, 3) (a unit vector in the surface along the facet's first
# side), side lengths du (N,) along the tangent and dv (N,) along normal x tangent; du * dv is the area.
Facets = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _cells(length: float, spacing: float) -> tuple[np.ndarray, float]:
    """Centres of ceil(length / spacing) equal cells over [-length/2, length/2], and the cell size."""
    n = max(1, int(np.ceil(length / spacing - 1e-9)))
    step = length / n
    return -length / 2 + step * (np.arange(n) + 0.5), step


def _curved_step(spacing: float, radius: float, wavelength_m: float | None) -> float:
    """Cell size along a curved direction of radius ``radius``: ``spacing``, or less when a wavelength is given.

    A flat facet stands for a curved strip only while the strip's sagitta w^2 / (8 r) costs little two-way
    phase: 2 k w^2 / (8 r) <= pi / 4 gives w <= sqrt(r lambda / 2) (9 mm on a can, 4.5 mm on an 8 mm finger
    at 5 mm wavelength); the physical-optics facets (``sensors.scattering``) are sampled so.
    """
    if wavelength_m is None:
        return spacing
    return min(spacing, float(np.sqrt(radius * wavelength_m / 2)))


def _doubly_curved_step(spacing: float, radius: float, wavelength_m: float | None) -> float:
    """Cell size on a doubly curved surface (sphere, capsule cap, ellipsoid): at most sqrt(r lambda / 4).

    The physical-optics facets integrate each cell to second order in its size (``sensors.scattering``).
    A cylinder's cells are exact rectangles of its net and need no more than :func:`_curved_step`; a
    sphere's are trapezoids bent both ways, whose third-order remainder leaves the sphere's pi a^2 off by up
    to 1.7 dB per direction at sqrt(r lambda / 2) and 0.5 dB at sqrt(r lambda / 4) (a = 3 cm, measured
    over 65 directions; tests/sensors/test_scattering.py holds 50 of them to 1.5 dB), at twice the cells.
    """
    if wavelength_m is None:
        return spacing
    return min(spacing, float(np.sqrt(radius * wavelength_m / 4)))


def _box(half: np.ndarray, spacing: float) -> Facets:
    pts, nrm, tan, du, dv = [], [], [], [], []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        ca, sa = _cells(2 * half[a], spacing)
        cb, sb = _cells(2 * half[b], spacing)
        ga, gb = (g.reshape(-1) for g in np.meshgrid(ca, cb, indexing="ij"))
        for sign in (1.0, -1.0):
            p = np.zeros((len(ga), 3))
            p[:, a], p[:, b], p[:, axis] = ga, gb, sign * half[axis]
            n = np.zeros_like(p)
            n[:, axis] = sign
            t = np.zeros_like(p)
            t[:, a] = 1.0
            pts.append(p), nrm.append(n), tan.append(t)
            du.append(np.full(len(ga), sa)), dv.append(np.full(len(ga), sb))
    return tuple(np.concatenate(x) for x in (pts, nrm, tan, du, dv))  # type: ignore[return-value]


def _cylinder_side(radius: float, half_len: float, spacing: float, wavelength_m: float | None) -> Facets:
    n_phi = max(3, int(np.ceil(2 * np.pi * radius / _curved_step(spacing, radius, wavelength_m))))
    phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
    z, dz = _cells(2 * half_len, spacing)
    gp, gz = (g.reshape(-1) for g in np.meshgrid(phi, z, indexing="ij"))
    n = np.stack([np.cos(gp), np.sin(gp), np.zeros_like(gp)], axis=1)
    p = n * radius
    p[:, 2] = gz
    t = np.stack([-np.sin(gp), np.cos(gp), np.zeros_like(gp)], axis=1)
    return p, n, t, np.full(len(gp), 2 * np.pi * radius / n_phi), np.full(len(gp), dz)


def _disc(radius: float, z: float, sign: float, spacing: float) -> Facets:
    """A flat disc at height z with normal sign * z: concentric rings of near-square cells (tangent along
    the ring; the centre cell is a square of the same area)."""
    n_r = max(1, int(np.ceil(radius / spacing - 1e-9)))
    edges = np.linspace(0.0, radius, n_r + 1)
    pts, tan, du, dv = [], [], [], []
    for r0, r1 in zip(edges[:-1], edges[1:]):
        rm = (r0 + r1) / 2
        n_phi = max(1, int(round(2 * np.pi * rm / spacing)))
        phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
        rr = 0.0 if r0 == 0 and n_phi == 1 else rm
        pts.append(np.stack([rr * np.cos(phi), rr * np.sin(phi), np.full(n_phi, z)], axis=1))
        tan.append(np.stack([-np.sin(phi), np.cos(phi), np.zeros(n_phi)], axis=1))
        area = np.pi * (r1 ** 2 - r0 ** 2) / n_phi
        side = np.sqrt(area) if rr == 0.0 else r1 - r0
        du.append(np.full(n_phi, area / side)), dv.append(np.full(n_phi, side))
    p = np.concatenate(pts)
    n = np.zeros_like(p)
    n[:, 2] = sign
    return p, n, np.concatenate(tan), np.concatenate(du), np.concatenate(dv)


def _sphere_bands(radius: float, spacing: float, polar_lo: float, polar_hi: float,
                  wavelength_m: float | None = None) -> Facets:
    """Sphere surface between two polar angles, in latitude bands of exact (Archimedes) area."""
    step = _doubly_curved_step(spacing, radius, wavelength_m)
    n_b = max(1, int(np.ceil(radius * (polar_hi - polar_lo) / step - 1e-9)))
    edges = np.linspace(polar_lo, polar_hi, n_b + 1)
    pts, tan, du, dv = [], [], [], []
    for t0, t1 in zip(edges[:-1], edges[1:]):
        tm = (t0 + t1) / 2
        n_phi = max(1, int(round(2 * np.pi * radius * np.sin(tm) / step)))
        phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
        # A band touching a pole with one cell is the polar cap: centred on the pole.
        tc = (0.0 if t0 == 0 else np.pi) if n_phi == 1 and (t0 == 0 or t1 == np.pi) else tm
        st = np.sin(tc)
        pts.append(np.stack([st * np.cos(phi), st * np.sin(phi), np.full(n_phi, np.cos(tc))], axis=1))
        tan.append(np.stack([-np.sin(phi), np.cos(phi), np.zeros(n_phi)], axis=1))
        area = 2 * np.pi * radius ** 2 * (np.cos(t0) - np.cos(t1)) / n_phi
        side = radius * (t1 - t0)
        du.append(np.full(n_phi, area / side)), dv.append(np.full(n_phi, side))
    n = np.concatenate(pts)
    return n * radius, n, np.concatenate(tan), np.concatenate(du), np.concatenate(dv)


def _shifted(samples: Facets, dz: float) -> Facets:
    p, *rest = samples
    return (p + np.array([0.0, 0.0, dz]), *rest)  # type: ignore[return-value]


def _concat(*parts: Facets) -> Facets:
    return tuple(np.concatenate(x) for x in zip(*parts))  # type: ignore[return-value]


def _ellipsoid(radii: np.ndarray, spacing: float, wavelength_m: float | None) -> Facets:
    # Sample the unit sphere finely enough that the longest semi-axis keeps the spacing, then map it by
    # A = diag(radii): normals by A^-T, cell areas by det(A) |A^-T n| (the surface area scale factor).
    # Facets: square cells of that area, tangent along the mapped longitude direction.
    step = _doubly_curved_step(spacing, float(radii.min()), wavelength_m)
    p, n, t, du, dv = _sphere_bands(1.0, step / radii.max(), 0.0, np.pi)
    inv_t = n / radii
    scale = np.prod(radii) * np.linalg.norm(inv_t, axis=1)
    normal = inv_t / np.linalg.norm(inv_t, axis=1, keepdims=True)
    tan = t * radii
    tan -= np.einsum("ij,ij->i", tan, normal)[:, None] * normal
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
    side = np.sqrt(du * dv * scale)
    return p * radii, normal, tan, side, side


def sample_geom_facets(geom_type: int, size: np.ndarray, spacing_m: float,
                       wavelength_m: float | None = None) -> Facets:
    """Deterministic surface facets of a MuJoCo primitive in its local frame.

    Returns points (N, 3) m (facet centres), outward unit normals (N, 3), unit tangents (N, 3) and the
    side lengths du, dv (N,) m along the tangent and along normal x tangent (du * dv = the facet's area).
    With ``wavelength_m`` the curved directions of cylinders, capsules, spheres and ellipsoids are sampled
    at most sqrt(r lambda / 2) apart (:func:`_curved_step`), so each facet is flat to within lambda / 16 of
    two-way path. Supports BOX, CYLINDER, CAPSULE, SPHERE, ELLIPSOID (``mujoco.mjtGeom`` values).
    """
    if not spacing_m > 0:
        raise ValueError(f"spacing_m must be > 0, got {spacing_m!r}")
    size = np.asarray(size, dtype=np.float64).reshape(-1)
    g = mujoco.mjtGeom
    lam = wavelength_m
    if geom_type == g.mjGEOM_BOX:
        out = _box(size[:3], spacing_m)
    elif geom_type == g.mjGEOM_SPHERE:
        out = _sphere_bands(size[0], spacing_m, 0.0, np.pi, lam)
    elif geom_type == g.mjGEOM_CYLINDER:
        r, h = size[0], size[1]
        out = _concat(_cylinder_side(r, h, spacing_m, lam), _disc(r, h, 1.0, spacing_m), _disc(r, -h, -1.0, spacing_m))
    elif geom_type == g.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        out = _concat(_cylinder_side(r, h, spacing_m, lam),
                      _shifted(_sphere_bands(r, spacing_m, 0.0, np.pi / 2, lam), h),
                      _shifted(_sphere_bands(r, spacing_m, np.pi / 2, np.pi, lam), -h))
    elif geom_type == g.mjGEOM_ELLIPSOID:
        out = _ellipsoid(size[:3], spacing_m, lam)
    else:
        raise ValueError(f"sample_geom_surface: unsupported geom type {geom_type!r}; supported: BOX, "
                         f"CYLINDER, CAPSULE, SPHERE, ELLIPSOID")
    return out


def facet_curvatures(geom_type: int, size: np.ndarray, facets: Facets) -> np.ndarray:
    """(N, 3) curvatures (1/m) of the primitive's surface at each facet centre, in the facet's frame: the
    normal curvature along the tangent t and along w = n x t (positive where the surface curves away from
    its outward normal), and the geodesic curvature of the t-line towards w. ``sensors.scattering`` uses
    them to integrate each facet as the curved cell of its coordinate net that it is.

    Box faces are flat (0); a sphere (and a capsule's caps) 1 / r both ways; a cylinder's side 1 / r round
    it and 0 along it; a disc 0; an ellipsoid the normal curvature of x^T A^-2 x = 1 along each direction
    d, (d^T A^-2 d) / |A^-2 x|. Geodesic: the t-lines of spheres, caps and discs are circles round the
    local z axis (latitude circles, rings), whose curvature vector -(x, y, 0) / (x^2 + y^2) projects on w
    to cot(theta) / r on a sphere and 1 / r on a disc ring; 0 on a cylinder's side, boxes, the single
    cells on a pole or a disc's centre, and ellipsoids (their cells are squares of the mapped sphere's).
    """
    p, n, t, _, _ = facets
    w = np.cross(n, t)
    size = np.asarray(size, dtype=np.float64).reshape(-1)
    g = mujoco.mjtGeom
    out = np.zeros((len(p), 3))
    if geom_type == g.mjGEOM_SPHERE:
        out[:, :2] = 1.0 / size[0]
    elif geom_type in (g.mjGEOM_CYLINDER, g.mjGEOM_CAPSULE):
        r = size[0]
        side = np.abs(n[:, 2]) < 1e-9
        out[side, 0] = (t[side, 0] ** 2 + t[side, 1] ** 2) / r
        out[side, 1] = (w[side, 0] ** 2 + w[side, 1] ** 2) / r
        if geom_type == g.mjGEOM_CAPSULE:
            out[~side, :2] = 1.0 / r
    elif geom_type == g.mjGEOM_ELLIPSOID:
        inv2 = 1.0 / size[:3] ** 2
        grad = np.linalg.norm(p * inv2, axis=1)
        out[:, 0] = np.einsum("ij,j->i", t * t, inv2) / grad
        out[:, 1] = np.einsum("ij,j->i", w * w, inv2) / grad
    elif geom_type != g.mjGEOM_BOX:
        raise ValueError(f"facet_curvatures: unsupported geom type {geom_type!r}")
    if geom_type in (g.mjGEOM_SPHERE, g.mjGEOM_CYLINDER, g.mjGEOM_CAPSULE):
        rho2 = p[:, 0] ** 2 + p[:, 1] ** 2
        ring = (rho2 > 1e-12) & (np.abs(t[:, 2]) < 1e-9)  # t-lines that are circles round local z
        out[ring, 2] = -(p[ring, 0] * w[ring, 0] + p[ring, 1] * w[ring, 1]) / rho2[ring]
    return out


def sample_geom_surface(geom_type: int, size: np.ndarray, spacing_m: float) -> Samples:
    """Deterministic surface samples of a MuJoCo primitive in its local frame.

    Returns points (N, 3) m, outward unit normals (N, 3) and the area (N,) m^2 each point stands for:
    :func:`sample_geom_facets` without the facets' shape.
    """
    p, n, _, du, dv = sample_geom_facets(geom_type, size, spacing_m)
    return p, n, du * dv


def segments_cross_boxes(origin: np.ndarray, points: np.ndarray, box_centers: np.ndarray,
                         box_rotations: np.ndarray, box_half_sizes: np.ndarray,
                         inset_m: float = 1e-4) -> np.ndarray:
    """(N, M) bool: does the segment origin -> points[n] pass through oriented box m?

    Slab test in each box's frame (``box_rotations`` (M, 3, 3) columns = box axes in world, as MuJoCo's
    ``geom_xmat``) against the box shrunk by ``inset_m``. A point lying on or in box m (within ``inset_m``
    of its surface or inside it) does not count box m: a wall's own scatterers are not behind that wall.
    """
    o = np.asarray(origin, dtype=np.float64).reshape(3)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    c = np.asarray(box_centers, dtype=np.float64).reshape(-1, 3)
    rot = np.asarray(box_rotations, dtype=np.float64).reshape(-1, 3, 3)
    half = np.asarray(box_half_sizes, dtype=np.float64).reshape(-1, 3)
    if not len(c) == len(rot) == len(half):
        raise ValueError(f"box arrays disagree: {len(c)} centres, {len(rot)} rotations, {len(half)} half-sizes")
    rot_all = rot.transpose(1, 0, 2).reshape(3, -1)  # (3, 3M): every box frame in one matrix product
    shift = np.einsum("mi,mij->mj", c, rot)  # (M, 3) box centres in their own frames
    o_l = (o @ rot_all).reshape(-1, 3) - shift  # (M, 3) origin in each box frame
    d = (p @ rot_all).reshape(len(p), -1, 3) - shift - o_l  # (N, M, 3) segment direction, t in [0, 1]
    h = np.maximum(half - inset_m, 0.0)  # (M, 3)
    parallel = np.abs(d) < 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(parallel, 1.0, d)
        t1, t2 = (-h - o_l) * inv, (h - o_l) * inv
    outside_slab = np.broadcast_to(np.abs(o_l) > h, d.shape)  # a parallel axis outside its slab never hits
    lo = np.where(parallel, np.where(outside_slab, np.inf, -np.inf), np.minimum(t1, t2))
    hi = np.where(parallel, np.where(outside_slab, -np.inf, np.inf), np.maximum(t1, t2))
    t_in, t_out = lo.max(axis=2), hi.min(axis=2)  # (N, M)
    hits = (t_in <= t_out) & (t_out > 0.0) & (t_in < 1.0)
    on_or_in = np.all(np.abs(d + o_l) <= half + inset_m, axis=2)  # (N, M): the point lies on or in box m
    return hits & ~on_or_in
