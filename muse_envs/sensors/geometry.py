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


def _cells(length: float, spacing: float) -> tuple[np.ndarray, float]:
    """Centres of ceil(length / spacing) equal cells over [-length/2, length/2], and the cell size."""
    n = max(1, int(np.ceil(length / spacing - 1e-9)))
    step = length / n
    return -length / 2 + step * (np.arange(n) + 0.5), step


def _box(half: np.ndarray, spacing: float) -> Samples:
    pts, nrm, area = [], [], []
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
            pts.append(p), nrm.append(n), area.append(np.full(len(ga), sa * sb))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(area)


def _cylinder_side(radius: float, half_len: float, spacing: float) -> Samples:
    n_phi = max(3, int(np.ceil(2 * np.pi * radius / spacing)))
    phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
    z, dz = _cells(2 * half_len, spacing)
    gp, gz = (g.reshape(-1) for g in np.meshgrid(phi, z, indexing="ij"))
    n = np.stack([np.cos(gp), np.sin(gp), np.zeros_like(gp)], axis=1)
    p = n * radius
    p[:, 2] = gz
    return p, n, np.full(len(gp), 2 * np.pi * radius / n_phi * dz)


def _disc(radius: float, z: float, sign: float, spacing: float) -> Samples:
    """A flat disc at height z with normal sign * z: concentric rings of near-square cells."""
    n_r = max(1, int(np.ceil(radius / spacing - 1e-9)))
    edges = np.linspace(0.0, radius, n_r + 1)
    pts, area = [], []
    for r0, r1 in zip(edges[:-1], edges[1:]):
        rm = (r0 + r1) / 2
        n_phi = max(1, int(round(2 * np.pi * rm / spacing)))
        phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
        rr = 0.0 if r0 == 0 and n_phi == 1 else rm
        pts.append(np.stack([rr * np.cos(phi), rr * np.sin(phi), np.full(n_phi, z)], axis=1))
        area.append(np.full(n_phi, np.pi * (r1 ** 2 - r0 ** 2) / n_phi))
    p = np.concatenate(pts)
    n = np.zeros_like(p)
    n[:, 2] = sign
    return p, n, np.concatenate(area)


def _sphere_bands(radius: float, spacing: float, polar_lo: float, polar_hi: float) -> Samples:
    """Sphere surface between two polar angles, in latitude bands of exact (Archimedes) area."""
    n_b = max(1, int(np.ceil(radius * (polar_hi - polar_lo) / spacing - 1e-9)))
    edges = np.linspace(polar_lo, polar_hi, n_b + 1)
    pts, area = [], []
    for t0, t1 in zip(edges[:-1], edges[1:]):
        tm = (t0 + t1) / 2
        n_phi = max(1, int(round(2 * np.pi * radius * np.sin(tm) / spacing)))
        phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
        st = np.sin(tm)
        pts.append(np.stack([st * np.cos(phi), st * np.sin(phi), np.full(n_phi, np.cos(tm))], axis=1))
        area.append(np.full(n_phi, 2 * np.pi * radius ** 2 * (np.cos(t0) - np.cos(t1)) / n_phi))
    n = np.concatenate(pts)
    return n * radius, n, np.concatenate(area)


def _shifted(samples: Samples, dz: float) -> Samples:
    p, n, a = samples
    return p + np.array([0.0, 0.0, dz]), n, a


def _concat(*parts: Samples) -> Samples:
    return tuple(np.concatenate(x) for x in zip(*parts))  # type: ignore[return-value]


def _ellipsoid(radii: np.ndarray, spacing: float) -> Samples:
    # Sample the unit sphere finely enough that the longest semi-axis keeps the spacing, then map it by
    # A = diag(radii): normals by A^-T, cell areas by det(A) |A^-T n| (the surface area scale factor).
    p, n, a = _sphere_bands(1.0, spacing / radii.max(), 0.0, np.pi)
    inv_t = n / radii
    scale = np.prod(radii) * np.linalg.norm(inv_t, axis=1)
    return p * radii, inv_t / np.linalg.norm(inv_t, axis=1, keepdims=True), a * scale


def sample_geom_surface(geom_type: int, size: np.ndarray, spacing_m: float) -> Samples:
    """Deterministic surface samples of a MuJoCo primitive in its local frame.

    Returns points (N, 3) m, outward unit normals (N, 3) and the area (N,) m^2 each point stands for.
    Supports BOX, CYLINDER, CAPSULE, SPHERE, ELLIPSOID (``mujoco.mjtGeom`` values).
    """
    if not spacing_m > 0:
        raise ValueError(f"spacing_m must be > 0, got {spacing_m!r}")
    size = np.asarray(size, dtype=np.float64).reshape(-1)
    g = mujoco.mjtGeom
    if geom_type == g.mjGEOM_BOX:
        out = _box(size[:3], spacing_m)
    elif geom_type == g.mjGEOM_SPHERE:
        out = _sphere_bands(size[0], spacing_m, 0.0, np.pi)
    elif geom_type == g.mjGEOM_CYLINDER:
        r, h = size[0], size[1]
        out = _concat(_cylinder_side(r, h, spacing_m), _disc(r, h, 1.0, spacing_m), _disc(r, -h, -1.0, spacing_m))
    elif geom_type == g.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        out = _concat(_cylinder_side(r, h, spacing_m),
                      _shifted(_sphere_bands(r, spacing_m, 0.0, np.pi / 2), h),
                      _shifted(_sphere_bands(r, spacing_m, np.pi / 2, np.pi), -h))
    elif geom_type == g.mjGEOM_ELLIPSOID:
        out = _ellipsoid(size[:3], spacing_m)
    else:
        raise ValueError(f"sample_geom_surface: unsupported geom type {geom_type!r}; supported: BOX, "
                         f"CYLINDER, CAPSULE, SPHERE, ELLIPSOID")
    return out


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
