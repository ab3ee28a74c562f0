"""Sensor frames, the pinhole heatmap grid and the delay-and-sum (Bartlett) beamformer.

Shared by the microphone array and the mmWave radar. The beamformer is the paper's appendix equation
(``shared/seeds/000_*.txt``, "Sensor Heatmap Construction")::

    P(theta, phi) = | sum_k z_k e^{-j Delta_k(theta, phi)} |^2,
    Delta_k       = 2 pi / lambda (d_k^x cos(phi) sin(theta) + d_k^y sin(phi)),

for a planar array in the sensor's (right, up) plane, boresight forward. ``cos(phi) sin(theta)`` and
``sin(phi)`` are the right and up components of the unit look direction, so ``Delta_k`` is ``2 pi / lambda``
times the projection of the element position on the look direction.

Sign convention (spec pitfall: a wrong sign mirrors the map). Every sensor in this package reports the
measured phase of a wave that travelled a path of length ``r`` as ``exp(-j 2 pi r / lambda)`` (time factor
``exp(+j omega t)``). An element displaced by ``d`` towards a far source at unit direction ``u`` has a path
shorter by ``d . u``, so its phase is ``+2 pi / lambda d . u = +Delta_k(u)`` up to a common constant, and the
``exp(-j Delta_k)`` steering of the paper's equation cancels it exactly at the source direction. A source to
the right (+theta) therefore peaks in the right half of the image and one above boresight in the upper
rows; ``tests/sensors/test_beamforming.py`` checks both.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from muse_envs.sensors.kernels import weighted_beam_power

# Floor for power_to_db: 1e-12 of the unit power (-120 dB). Heatmap powers in this package are ratios to a
# physical reference (20 uPa squared for sound; the reference can at 0.5 m for the radar), and every real
# read sits far above -120 dB (the microphone self-noise alone is about -20 dB SPL after beamforming), so
# the floor only guards log10(0) for a silent, noise-free synthetic read.
DB_FLOOR_POWER = 1e-12


@dataclass(frozen=True, eq=False)
class SensorPose:
    """Where a sensor sits in the world and where it looks.

    ``origin`` (3,) world metres: the array's phase centre. ``rotation`` (3, 3): its COLUMNS are the sensor's
    right, up and boresight (forward) unit vectors in world coordinates. A MuJoCo camera frame gives
    right = cam x, up = cam y, forward = -cam z.
    """

    origin: np.ndarray  # (3,) float64, m
    rotation: np.ndarray  # (3, 3) float64, columns = right, up, forward

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin, dtype=np.float64).reshape(-1)
        rotation = np.asarray(self.rotation, dtype=np.float64)
        if origin.shape != (3,):
            raise ValueError(f"SensorPose.origin must have shape (3,), got {np.shape(self.origin)}")
        if rotation.shape != (3, 3):
            raise ValueError(f"SensorPose.rotation must have shape (3, 3), got {np.shape(self.rotation)}")
        err = np.abs(rotation.T @ rotation - np.eye(3)).max()
        # (right, up, forward) is a LEFT-handed triple (a camera's x, y, -z), so det = -1. A det of +1
        # means one axis is flipped, which would mirror the heatmap: refuse it.
        if err > 1e-6 or np.linalg.det(rotation) > 0:
            raise ValueError(f"SensorPose.rotation must be orthonormal with columns (right, up, forward), "
                             f"det -1 (e.g. MuJoCo camera x, y, -z); got |R^T R - I| = {err:.2e}, "
                             f"det = {np.linalg.det(rotation):+.3f}")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "rotation", rotation)

    @classmethod
    def look_at(cls, origin: np.ndarray, target: np.ndarray,
                world_up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> SensorPose:
        """Pose at ``origin`` looking at ``target`` with up towards ``world_up`` (no roll about the boresight)."""
        origin = np.asarray(origin, dtype=np.float64)
        forward = np.asarray(target, dtype=np.float64) - origin
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, world_up)
        if np.linalg.norm(right) < 1e-9:
            raise ValueError(f"look_at: boresight {forward} is parallel to world_up {world_up}; pass another up")
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        return cls(origin, np.stack([right, up, forward], axis=1))

    def to_sensor(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) sensor coordinates (right, up, forward), metres."""
        return (np.asarray(points_world, dtype=np.float64) - self.origin) @ self.rotation

    def to_world(self, points_sensor: np.ndarray) -> np.ndarray:
        """(N, 3) sensor coordinates (right, up, forward) -> (N, 3) world points, metres."""
        return self.origin + np.asarray(points_sensor, dtype=np.float64) @ self.rotation.T


@dataclass(frozen=True)
class SensorGrid:
    """A pinhole (uniform-in-tangent) heatmap grid, so mapping it to the RGB image is a homography.

    Pixel convention (OpenCV's): the CENTRE of pixel (column u, row v) sits at continuous coordinates
    (u, v); pixel (u, v) covers [u - 0.5, u + 0.5) x [v - 0.5, v + 0.5). Row 0 is UP, column 0 is LEFT. The
    ray of pixel centre (u, v) is normalize(x, y, 1) in (right, up, forward) with
    ``x = tan(fov_x / 2) * ((u + 0.5) / width * 2 - 1)`` and ``y = tan(fov_y / 2) * (1 - (v + 0.5) / height * 2)``.
    ``project`` is the exact inverse of ``directions``.
    """

    width: int
    height: int
    fov_x_deg: float
    fov_y_deg: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"SensorGrid.{name} must be a positive integer, got {value!r}")
        for name in ("fov_x_deg", "fov_y_deg"):
            value = getattr(self, name)
            if not 0.0 < value < 179.0:
                raise ValueError(f"SensorGrid.{name} must be in (0, 179) deg for a pinhole grid, got {value!r}")

    @property
    def tan_half(self) -> tuple[float, float]:
        return float(np.tan(np.radians(self.fov_x_deg) / 2)), float(np.tan(np.radians(self.fov_y_deg) / 2))

    def _image_plane(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) x and y of every pixel centre on the forward = 1 image plane."""
        tx, ty = self.tan_half
        u = np.arange(self.width, dtype=np.float64)
        v = np.arange(self.height, dtype=np.float64)
        x = tx * ((u + 0.5) / self.width * 2 - 1)
        y = ty * (1 - (v + 0.5) / self.height * 2)
        return np.meshgrid(x, y)

    def directions(self) -> np.ndarray:
        """(H, W, 3) float64 unit look directions (right, up, forward) of the pixel centres."""
        x, y = self._image_plane()
        d = np.stack([x, y, np.ones_like(x)], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Azimuth theta and elevation phi (H, W) rad, direction = (cos phi sin theta, sin phi, cos phi cos theta)."""
        d = self.directions()
        return np.arctan2(d[..., 0], d[..., 2]), np.arcsin(np.clip(d[..., 1], -1.0, 1.0))

    def project(self, points_sensor: np.ndarray) -> np.ndarray:
        """(N, 3) sensor points (right, up, forward) -> (N, 2) continuous (u, v) pixel coordinates.

        Points at or behind the sensor plane (forward <= 0) have no image and give NaN.
        """
        p = np.asarray(points_sensor, dtype=np.float64).reshape(-1, 3)
        tx, ty = self.tan_half
        with np.errstate(divide="ignore", invalid="ignore"):
            fwd = np.where(p[:, 2] > 0, p[:, 2], np.nan)
            x, y = p[:, 0] / fwd, p[:, 1] / fwd
        u = (x / tx + 1) / 2 * self.width - 0.5
        v = (1 - y / ty) / 2 * self.height - 0.5
        return np.stack([u, v], axis=-1)


def steering_delta(element_xy: np.ndarray, wavelength: float | np.ndarray, theta: np.ndarray,
                   phi: np.ndarray) -> np.ndarray:
    """The paper's Delta_k(theta, phi) = 2 pi / lambda (d_k^x cos(phi) sin(theta) + d_k^y sin(phi)), rad.

    ``element_xy`` (K, 2) metres in the array plane (right, up); ``theta``, ``phi`` any shape S (rad);
    ``wavelength`` a scalar (result shape (*S, K)) or (F,) metres (result shape (F, *S, K)).
    """
    xy = np.asarray(element_xy, dtype=np.float64)
    theta, phi = np.asarray(theta, dtype=np.float64), np.asarray(phi, dtype=np.float64)
    proj = (xy[:, 0] * (np.cos(phi) * np.sin(theta))[..., None]
            + xy[:, 1] * np.sin(phi)[..., None])  # (*S, K) m: element position along the look direction
    lam = np.asarray(wavelength, dtype=np.float64)
    if lam.ndim == 0:
        return 2 * np.pi / lam * proj
    return 2 * np.pi / lam.reshape((-1,) + (1,) * proj.ndim) * proj


@lru_cache(maxsize=32)
def _steering_cached(grid: SensorGrid, xy_bytes: bytes, n_elements: int,
                     lam_bytes: bytes) -> np.ndarray:
    xy = np.frombuffer(xy_bytes, dtype=np.float64).reshape(n_elements, 2)
    lam = np.frombuffer(lam_bytes, dtype=np.float64)
    theta, phi = grid.angles()
    delta = steering_delta(xy, lam, theta.reshape(-1), phi.reshape(-1))  # (F, HW, K) rad
    a = (np.exp(-1j * delta) / n_elements).astype(np.complex64)
    a.setflags(write=False)
    return a


def steering_matrix(element_xy: np.ndarray, wavelengths: np.ndarray, grid: SensorGrid) -> np.ndarray:
    """(F', H*W, K) complex64 weights e^{-j Delta} / K, cached per (grid, geometry, wavelengths).

    F' = 1 when every wavelength is the same (the radar: one carrier for all range bins), else F.
    """
    xy = np.ascontiguousarray(element_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"element_xy must have shape (K, 2), got {xy.shape}")
    lam = np.atleast_1d(np.asarray(wavelengths, dtype=np.float64))
    if np.any(lam <= 0):
        raise ValueError(f"wavelengths must be positive, got {lam}")
    if np.all(lam == lam[0]):
        lam = lam[:1]
    return _steering_cached(grid, xy.tobytes(), xy.shape[0], np.ascontiguousarray(lam).tobytes())


def beam_powers(z: np.ndarray, element_xy: np.ndarray, wavelengths: np.ndarray,
                grid: SensorGrid) -> np.ndarray:
    """Per-bin Bartlett power |(1/K) sum_k z_fk e^{-j Delta_fk}|^2: (F, K) complex -> (F, H*W) float32.

    The 1/K makes the output at the source direction equal the (mean) element power, so a heatmap stays
    in the physical unit of its input.
    """
    z = np.asarray(z, dtype=np.complex64)
    if z.ndim != 2 or z.shape[1] != np.shape(element_xy)[0]:
        raise ValueError(f"z must have shape (F, K={np.shape(element_xy)[0]}), got {z.shape}")
    a = steering_matrix(element_xy, wavelengths, grid)  # (F' , HW, K)
    if a.shape[0] == 1:
        y = z @ a[0].T  # (F, HW): one steering matrix shared by every bin
    else:
        if a.shape[0] != z.shape[0]:
            raise ValueError(f"z has {z.shape[0]} bins but {a.shape[0]} wavelengths were given")
        y = np.matmul(a, z[:, :, None])[..., 0]  # (F, HW)
    return np.square(y.real) + np.square(y.imag)  # complex64 parts -> float32


class PixelBeamformer:
    """:func:`beam_powers` at a chosen subset of a grid's pixels, with the steering rows gathered once.

    A heatmap that is only ever looked at through the RGB homography needs its value at the pixels the
    warp reads (``calibration.warp_source_pixels``), not at every pixel of the sensor's wider grid; the
    values there are the same numbers :func:`beam_powers` gives (same steering, same products).
    ``pixels``: flat indices into the grid (default: all of them).
    """

    def __init__(self, element_xy: np.ndarray, wavelengths: np.ndarray, grid: SensorGrid,
                 pixels: np.ndarray | None = None) -> None:
        a = steering_matrix(element_xy, wavelengths, grid)  # (F', HW, K)
        n_pix = grid.width * grid.height
        self.grid = grid
        self.pixels = np.arange(n_pix) if pixels is None else np.asarray(pixels, dtype=np.int64).reshape(-1)
        if len(self.pixels) and (self.pixels.min() < 0 or self.pixels.max() >= n_pix):
            raise ValueError(f"pixels must index the {grid.height} x {grid.width} grid")
        self.n_elements = a.shape[2]
        self._a_t = np.ascontiguousarray(a[:, self.pixels, :].transpose(0, 2, 1))  # (F', K, P) complex64

    def powers(self, z: np.ndarray) -> np.ndarray:
        """(F, K) complex -> (F, P) float32 Bartlett powers at the chosen pixels."""
        z = np.asarray(z, dtype=np.complex64)
        if z.ndim != 2 or z.shape[1] != self.n_elements:
            raise ValueError(f"z must have shape (F, K={self.n_elements}), got {z.shape}")
        if self._a_t.shape[0] == 1:
            y = z @ self._a_t[0]  # (F, P): one steering matrix shared by every bin
        else:
            if self._a_t.shape[0] != z.shape[0]:
                raise ValueError(f"z has {z.shape[0]} bins but {self._a_t.shape[0]} wavelengths were given")
            y = np.matmul(z[:, None, :], self._a_t)[:, 0, :]  # (F, P)
        return np.square(y.real) + np.square(y.imag)

    def weighted_powers(self, z: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """(P,) float32 ``weights @ powers(z)``, the band-weighted power sum over the F bins, in one
        compiled pass (``kernels.weighted_beam_power``); needs one steering matrix per bin."""
        z = np.asarray(z, dtype=np.complex64)
        if z.ndim != 2 or z.shape[1] != self.n_elements or self._a_t.shape[0] != z.shape[0]:
            raise ValueError(f"z must have shape (F={self._a_t.shape[0]}, K={self.n_elements}), got {z.shape}")
        w = np.asarray(weights, dtype=np.float32)
        if w.shape != (z.shape[0],):
            raise ValueError(f"weights must have shape ({z.shape[0]},), got {w.shape}")
        return weighted_beam_power(np.ascontiguousarray(z), self._a_t, w)

    def to_grid(self, values: np.ndarray, fill: float) -> np.ndarray:
        """(P,) values -> (H, W) float32 map, ``fill`` at the pixels not computed."""
        out = np.full(self.grid.width * self.grid.height, fill, dtype=np.float32)
        out[self.pixels] = values
        return out.reshape(self.grid.height, self.grid.width)


def delay_and_sum_power(z: np.ndarray, element_xy: np.ndarray, wavelengths: np.ndarray, grid: SensorGrid,
                        band_weights: np.ndarray | None = None) -> np.ndarray:
    """Linear power map sum_f w_f |(1/K) sum_k z_fk e^{-j Delta_fk(theta, phi)}|^2, (H, W) float64.

    ``z`` (F, K) complex per-element measurement per bin; ``wavelengths`` (F,) metres; ``band_weights``
    (F,) or None (all ones): bins are combined by a weighted POWER sum (incoherent across frequency, as the
    spec asks for sound: "sum power over 1-4 kHz bins").
    """
    powers = beam_powers(z, element_xy, wavelengths, grid)  # (F, HW)
    w = np.ones(powers.shape[0]) if band_weights is None else np.asarray(band_weights, dtype=np.float64)
    if w.shape != (powers.shape[0],):
        raise ValueError(f"band_weights must have shape ({powers.shape[0]},), got {w.shape}")
    return (w @ powers.astype(np.float64)).reshape(grid.height, grid.width)


def power_to_db(p: np.ndarray, floor: float = DB_FLOOR_POWER) -> np.ndarray:
    """10 log10(max(p, floor)) as float32; the floor (default 1e-12, -120 dB) only guards log of zero."""
    return (10.0 * np.log10(np.maximum(np.asarray(p, dtype=np.float64), floor))).astype(np.float32)
