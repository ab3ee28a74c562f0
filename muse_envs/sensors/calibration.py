"""Sensor-to-RGB alignment: one homography per sensor, estimated once from control points, reused at runtime.

Spec ("Alignment"; the paper's appendix "Sensor Heatmap Spatial Alignment"): the sensors are rigidly
co-mounted, so each heatmap maps to the RGB image by a homography H_i (3 x 3) estimated by the direct
linear transform from markers visible in both, and its reprojection error is reported.

Pixel convention everywhere (OpenCV's, as ``beamforming.SensorGrid``): the centre of pixel (column u,
row v) is at continuous (u, v); row 0 is the top. A :class:`Calibration` maps sensor-grid pixels to RGB
pixels at a REFERENCE RGB size (``REFERENCE_RGB_SIZE``, the default 128 x 128 observation) and is rescaled
for other image sizes (:meth:`Calibration.homography_for`).

``python -m muse_envs.sensors.calibration`` runs the calibration: for each sensor, control markers on a
4 x 4 grid over the table (x -0.25..0.25 m, y 0..0.3 m, z = 0), one at a time,

- thermal: a warm disc (45 C, e 0.95, radius 15 mm) rendered by ``ThermalCamera`` with its default noise
  (8 frames averaged), located by the centroid of its above-half-contrast region;
- acoustic: a ringing point source read by ``MicrophoneArray.read`` with the array's ``SensorPose``;
- mmwave: a corner reflector (one omnidirectional point scatterer, +20 dB over the reference can) read by
  ``MmWaveRadar.read`` with the radar's ``SensorPose``;

the acoustic and radar peaks are located to sub-pixel by a quadratic fit of the dB map in direction-cosine
coordinates (a planar array's beam pattern is a function of the direction cosines, so the lobe top is
closer to a quadratic there than in tangent-plane pixels: 0.27 vs 0.42 RGB px RMS for the radar). The
same marker's RGB pixel is the projection of its 3-D position through the ``head_rgb`` camera's pose and
fovy read from the compiled scene (a pinhole, as MuJoCo renders it; tests check the projection against a
MuJoCo render). The files go to ``assets/calibration/{thermal,acoustic,mmwave}.json``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import mujoco
import numpy as np

from muse_envs.assets import asset_path
from muse_envs.sensors.beamforming import SensorGrid, SensorPose

SENSORS = ("thermal", "acoustic", "mmwave")
REFERENCE_RGB_SIZE = (128, 128)  # (H, W) of the RGB grid the stored homographies map to: the default obs
FORMAT = "muse_envs.calibration/1"
CALIBRATION_DIR = "calibration"  # under assets/

# Control markers (world metres, on the table top z = 0): 4 x 4 over the workspace the tasks use.
MARKER_X = (-0.25, -0.25 / 3, 0.25 / 3, 0.25)
MARKER_Y = (0.0, 0.1, 0.2, 0.3)
THERMAL_MARKER_TEMP_C = 45.0  # a warm disc: 20-25 C above the room, inside the 0-60 C colour range
THERMAL_MARKER_EMISSIVITY = 0.95  # matte black paint / tape, the camera's own emissivity setting
THERMAL_MARKER_RADIUS_M = 0.015  # ~5-6 thermal px radius at 0.8 m: a clean centroid, tiny perspective bias
THERMAL_MARKER_HALF_THICK_M = 0.0005
THERMAL_FRAMES = 8  # frames averaged per marker (temporal noise 0.3 C -> 0.1 C)
ROOM_C = 22.0
CORNER_REFLECTOR_AMPLITUDE = 10.0  # +20 dB over the reference can (a trihedral of a few cm)
# Radar calibration range gate: the default 0.3-0.9 m gate drops most of the table seen from the rig
# (radar to table markers is 0.80-1.06 m). The gate only selects range bins; the angular grid, and so the
# homography, is the renderer's default grid.
RADAR_CALIBRATION_GATE_M = (0.3, 1.3)
# The radar's markers stand on a stand RADAR_MARKER_Z_M above the table: the radar is on its own bracket
# (scene/builder.py), ~0.67 m from the RGB camera, so its homography is exact only for one plane, and the
# plane that matters is the middle of the boxes' height band (table top to lid, 0-14 cm), where what the
# radar task asks about lies: a point at the band's bottom or top is then at most 7 cm off the plane
# instead of 14 cm for markers on the table.
RADAR_MARKER_Z_M = 0.07
ARRAY_READS = 4  # acoustic / radar reads averaged (linear power) per marker
LOBE_FIT_RADIUS = {"acoustic": 2, "mmwave": 1}  # half-width (px) of the quadratic fit window


class CalibrationError(ValueError):
    """A calibration file or input that cannot be used; the message names the problem and the fix."""


# --------------------------------------------------------------------------------------------------
# Homographies
# --------------------------------------------------------------------------------------------------

def _as_points(p: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(p, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} contains NaN or inf")
    return p


def _hartley(p: np.ndarray) -> np.ndarray:
    """(3, 3) similarity moving the centroid to 0 and the mean distance to sqrt(2) (Hartley normalisation)."""
    c = p.mean(axis=0)
    d = np.sqrt(((p - c) ** 2).sum(axis=1)).mean()
    if not d > 1e-12:
        raise ValueError("degenerate points: all points coincide; spread them over the image")
    s = math.sqrt(2) / d
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def dlt_homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(3, 3) homography H with dst ~ H src, by the normalised DLT (Hartley & Zisserman, Alg. 4.2).

    ``src``, ``dst`` (N, 2) pixel coordinates, N >= 4 correspondences in general position. Returned with
    H[2, 2] = 1. Raises ValueError on degenerate input (fewer than 4 points, coincident or collinear
    points, a rank-deficient system).
    """
    src, dst = _as_points(src, "src"), _as_points(dst, "dst")
    if len(src) != len(dst):
        raise ValueError(f"src and dst must have the same number of points, got {len(src)} and {len(dst)}")
    if len(src) < 4:
        raise ValueError(f"a homography needs >= 4 point pairs, got {len(src)}")
    ts, td = _hartley(src), _hartley(dst)
    a = np.c_[src, np.ones(len(src))] @ ts.T  # (N, 3) normalised homogeneous src
    b = np.c_[dst, np.ones(len(dst))] @ td.T
    zeros = np.zeros((len(a), 3))
    rows_u = np.hstack([-a, zeros, b[:, :1] * a])  # u' (h3 . x) - (h1 . x) = 0
    rows_v = np.hstack([zeros, -a, b[:, 1:2] * a])  # v' (h3 . x) - (h2 . x) = 0
    system = np.vstack([rows_u, rows_v])  # (2N, 9)
    _, s, vt = np.linalg.svd(system)
    if len(s) < 9 or s[7] < 1e-9 * s[0]:
        raise ValueError("degenerate points: the DLT system has rank < 8 (points collinear or repeated); "
                         "use >= 4 points with no 3 on one line")
    hn = vt[-1].reshape(3, 3)
    h = np.linalg.inv(td) @ hn @ ts
    if abs(h[2, 2]) < 1e-12 or abs(np.linalg.det(h)) < 1e-12 * np.abs(h).max() ** 3:
        raise ValueError("degenerate points: the estimated homography is singular")
    return h / h[2, 2]


def apply_homography(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2) points mapped by the (3, 3) homography ``h``."""
    p = _as_points(points, "points")
    q = np.c_[p, np.ones(len(p))] @ np.asarray(h, dtype=np.float64).T
    return q[:, :2] / q[:, 2:3]


def reprojection_error(h: np.ndarray, src: np.ndarray, dst: np.ndarray) -> float:
    """RMS distance (px, in dst's pixels) between H src and dst."""
    d = apply_homography(h, src) - _as_points(dst, "dst")
    return float(np.sqrt((d ** 2).sum(axis=1).mean()))


def rgb_rescale(reference_size: tuple[int, int], rgb_size: tuple[int, int]) -> np.ndarray:
    """(3, 3) map from reference-size RGB pixels to ``rgb_size`` (H, W) pixels of the same camera.

    A MuJoCo camera keeps its vertical FOV (fovy) at any image size and has square pixels with the
    principal point at the image centre, so pixel distances from the centre scale by H / H_ref on both
    axes: u' + 1/2 - W/2 = s (u + 1/2 - W_ref/2), s = H / H_ref (same for v).
    """
    h0, w0 = reference_size
    h1, w1 = rgb_size
    s = h1 / h0
    return np.array([[s, 0.0, s * (0.5 - w0 / 2) + w1 / 2 - 0.5],
                     [0.0, s, s * (0.5 - h0 / 2) + h1 / 2 - 0.5],
                     [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------------------------------
# Calibration files
# --------------------------------------------------------------------------------------------------

def calibration_dir() -> Path:
    """assets/calibration/ (resolved)."""
    return asset_path(CALIBRATION_DIR)


def _checked_path(path: str | Path) -> Path:
    root = calibration_dir().resolve()
    p = Path(path).resolve()
    if root not in p.parents:
        raise CalibrationError(f"calibration files must live inside {root}; got {p}. Save under that folder "
                               f"(or point $MUSE_ENVS_ASSETS at another assets folder)")
    if p.suffix != ".json":
        raise CalibrationError(f"calibration files are JSON (*.json); got {p.name}")
    return p


def _size(value, what: str) -> tuple[int, int]:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)):
        raise CalibrationError(f"{what} must be [height, width] positive integers, got {value!r}")
    return int(value[0]), int(value[1])


def _matrix(value, shape: tuple[int, ...], what: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f"{what} must be a numeric array of shape {shape}, got {value!r:.80}") from None
    if a.shape != shape and not (len(shape) == 2 and shape[0] == -1 and a.ndim == 2 and a.shape[1] == shape[1]):
        raise CalibrationError(f"{what} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise CalibrationError(f"{what} contains NaN or inf")
    return a


@dataclass
class Calibration:
    """One sensor's homography to the RGB image.

    ``H`` (3, 3) maps a sensor-grid pixel (u, v) to an RGB pixel (u, v) at ``rgb_size`` (H, W), the
    reference size; ``sensor_size`` (h, w) is the heatmap grid it was estimated on. The control points
    (sensor px, RGB px, world m) are kept for audit.
    """

    sensor: str
    H: np.ndarray  # (3, 3) float64, H[2, 2] = 1
    rgb_size: tuple[int, int]  # (H, W) reference RGB size
    sensor_size: tuple[int, int]  # (h, w) heatmap grid
    n_points: int
    reprojection_error_px: float  # RMS, reference RGB px
    sensor_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (N, 2) px
    rgb_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (N, 2) px
    world_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) m
    method: str = ""
    # A ranging sensor's (the radar's) pose estimated from the same markers: (3, 4) [rotation | origin],
    # world frame, columns right, up, forward (``sensor_pose``); its RMS marker residual in metres. The
    # radar's map is projected onto the RGB grid through it, depth-aware (scene_sensors.BackProjectionImager).
    pose: np.ndarray | None = None
    pose_error_m: float | None = None

    def __post_init__(self) -> None:
        if self.sensor not in SENSORS:
            raise CalibrationError(f"unknown sensor {self.sensor!r}; known: {SENSORS}")
        self.H = _matrix(self.H, (3, 3), "H")
        if abs(self.H[2, 2]) < 1e-12 or abs(np.linalg.det(self.H)) < 1e-12:
            raise CalibrationError(f"H is singular (det {np.linalg.det(self.H):.3g}); re-run "
                                   f"python -m muse_envs.sensors.calibration")
        self.H = self.H / self.H[2, 2]
        self.rgb_size = _size(self.rgb_size, "rgb_size")
        self.sensor_size = _size(self.sensor_size, "sensor_size")
        if not (isinstance(self.n_points, int) and self.n_points >= 4):
            raise CalibrationError(f"n_points must be an integer >= 4, got {self.n_points!r}")
        err = self.reprojection_error_px
        if isinstance(err, bool) or not isinstance(err, (int, float)) or not (math.isfinite(err) and err >= 0):
            raise CalibrationError(f"reprojection_error_px must be a finite number >= 0, got {err!r}")
        self.reprojection_error_px = float(err)
        self.sensor_points = _matrix(self.sensor_points, (-1, 2), "sensor_points")
        self.rgb_points = _matrix(self.rgb_points, (-1, 2), "rgb_points")
        self.world_points = _matrix(self.world_points, (-1, 3), "world_points")
        for name in ("sensor_points", "rgb_points", "world_points"):
            n = len(getattr(self, name))
            if n not in (0, self.n_points):
                raise CalibrationError(f"{name} has {n} rows but n_points is {self.n_points}")
        if self.pose is not None:
            self.pose = _matrix(self.pose, (3, 4), "pose")
            r = self.pose[:, :3]
            if not np.allclose(r.T @ r, np.eye(3), atol=1e-6):
                raise CalibrationError("pose[:, :3] is not a rotation matrix; re-run python -m muse_envs.sensors.calibration")
            e = self.pose_error_m
            if isinstance(e, bool) or not isinstance(e, (int, float)) or not (math.isfinite(e) and e >= 0):
                raise CalibrationError(f"pose_error_m must be a finite number >= 0 with a pose, got {e!r}")
            self.pose_error_m = float(e)

    def sensor_pose(self) -> SensorPose:
        """The calibrated sensor pose (a ranging sensor's; CalibrationError when the file has none)."""
        if self.pose is None:
            raise CalibrationError(f"the {self.sensor} calibration holds no sensor pose; re-run "
                                   f"python -m muse_envs.sensors.calibration")
        return SensorPose(self.pose[:, 3].copy(), self.pose[:, :3].copy())

    def homography_for(self, rgb_size: tuple[int, int]) -> np.ndarray:
        """(3, 3) sensor px -> RGB px for an RGB image of ``rgb_size`` (H, W) from the same camera."""
        if tuple(rgb_size) == self.rgb_size:
            return self.H.copy()
        return rgb_rescale(self.rgb_size, tuple(rgb_size)) @ self.H

    def to_json_dict(self) -> dict:
        return {
            "format": FORMAT,
            "sensor": self.sensor,
            "H": self.H.tolist(),
            "rgb_size": list(self.rgb_size),
            "sensor_size": list(self.sensor_size),
            "n_points": self.n_points,
            "reprojection_error_px": self.reprojection_error_px,
            "sensor_points": self.sensor_points.tolist(),
            "rgb_points": self.rgb_points.tolist(),
            "world_points": self.world_points.tolist(),
            "method": self.method,
            **({} if self.pose is None else {"pose": self.pose.tolist(), "pose_error_m": self.pose_error_m}),
        }

    @classmethod
    def from_json_dict(cls, d: dict, source: str = "<dict>") -> Calibration:
        if not isinstance(d, dict):
            raise CalibrationError(f"{source}: top level must be a JSON object, got {type(d).__name__}")
        required = {"format", "sensor", "H", "rgb_size", "sensor_size", "n_points", "reprojection_error_px"}
        optional = {"sensor_points", "rgb_points", "world_points", "method", "pose", "pose_error_m"}
        missing = sorted(required - set(d))
        unknown = sorted(set(d) - required - optional)
        if missing:
            raise CalibrationError(f"{source}: missing keys {missing}; re-run python -m muse_envs.sensors.calibration")
        if unknown:
            raise CalibrationError(f"{source}: unknown keys {unknown} (format {FORMAT})")
        if d["format"] != FORMAT:
            raise CalibrationError(f"{source}: format {d['format']!r} is not {FORMAT!r}")
        try:
            return cls(sensor=d["sensor"], H=d["H"], rgb_size=d["rgb_size"], sensor_size=d["sensor_size"],
                       n_points=d["n_points"], reprojection_error_px=d["reprojection_error_px"],
                       sensor_points=d.get("sensor_points", []) or np.zeros((0, 2)),
                       rgb_points=d.get("rgb_points", []) or np.zeros((0, 2)),
                       world_points=d.get("world_points", []) or np.zeros((0, 3)),
                       method=str(d.get("method", "")), pose=d.get("pose"), pose_error_m=d.get("pose_error_m"))
        except CalibrationError as e:
            raise CalibrationError(f"{source}: {e}") from None

    def save(self, path: str | Path) -> Path:
        """Write JSON to ``path`` (inside assets/calibration/); written to a temp file, then renamed."""
        p = _checked_path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(".json.tmp")
        tmp.write_text(_format_json(self.to_json_dict()))
        tmp.replace(p)
        return p

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        """Read and validate a calibration file; any problem raises CalibrationError (nothing half-loaded)."""
        p = _checked_path(path)
        if not p.is_file():
            raise FileNotFoundError(f"no calibration file {p}; run python -m muse_envs.sensors.calibration")
        try:
            d = json.loads(p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise CalibrationError(f"{p}: not valid JSON ({e}); re-run python -m muse_envs.sensors.calibration") \
                from None
        return cls.from_json_dict(d, str(p))


def _format_json(d: dict) -> str:
    """One key per line, one matrix row / point per line (readable diffs of a re-run calibration)."""
    items = []
    for k, v in d.items():
        if isinstance(v, list) and v and isinstance(v[0], list):
            rows = ",\n".join(f"  {json.dumps(row)}" for row in v)
            items.append(f" {json.dumps(k)}: [\n{rows}\n ]")
        else:
            items.append(f" {json.dumps(k)}: {json.dumps(v)}")
    return "{\n" + ",\n".join(items) + "\n}\n"


def load_calibration(sensor: str) -> Calibration:
    """The stored calibration of ``sensor`` ("thermal", "acoustic", "mmwave") from assets/calibration/."""
    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}; known: {SENSORS}")
    calib = Calibration.load(calibration_dir() / f"{sensor}.json")
    if calib.sensor != sensor:
        raise CalibrationError(f"{sensor}.json holds the calibration of {calib.sensor!r}")
    return calib


def warp_to_rgb(heatmap: np.ndarray, calib: Calibration, rgb_size: tuple[int, int],
                inverse: np.ndarray | None = None) -> np.ndarray:
    """(h, w) sensor heatmap -> (H, W) float32 on the RGB pixel grid of ``rgb_size`` (H, W).

    Each RGB pixel looks its value up in the heatmap through H^-1 (bilinear); pixels mapping outside the
    heatmap take the nearest edge value. ``inverse``: H^-1 for this size, if the caller keeps it.
    """
    hm = np.asarray(heatmap, dtype=np.float32)
    if hm.shape != calib.sensor_size:
        raise ValueError(f"{calib.sensor} heatmap has shape {hm.shape} but its calibration is for "
                         f"{calib.sensor_size}; re-run python -m muse_envs.sensors.calibration for this grid")
    h, w = (int(s) for s in rgb_size)
    if h < 1 or w < 1:
        raise ValueError(f"rgb_size must be positive (H, W), got {rgb_size}")
    inv = np.linalg.inv(calib.homography_for((h, w))) if inverse is None else inverse  # RGB px -> sensor px
    return cv2.warpPerspective(hm, inv, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REPLICATE)


def warp_source_pixels(calib: Calibration, rgb_size: tuple[int, int]) -> np.ndarray:
    """(N,) sorted flat indices of the sensor-grid pixels :func:`warp_to_rgb` reads for ``rgb_size``.

    Each RGB pixel samples the heatmap bilinearly at its source point H^-1 (u, v): the 2 x 2 pixels round
    it, clamped to the edge (BORDER_REPLICATE). One more pixel on every side covers OpenCV's fixed-point
    rounding of the source point (1/32 px). A sensor whose grid is wider than the RGB view (the radar's
    120 x 90 deg against 42.5 deg) then computes only the part the policy can see.
    """
    hs, ws = calib.sensor_size
    h, w = (int(s) for s in rgb_size)
    inv = np.linalg.inv(calib.homography_for((h, w)))
    vv, uu = np.mgrid[0:h, 0:w]
    src = inv @ np.stack([uu.ravel(), vv.ravel(), np.ones(h * w)]).astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        sx, sy = src[0] / src[2], src[1] / src[2]
    sx = np.nan_to_num(sx, nan=0.0, posinf=ws, neginf=-1.0).clip(-2, ws + 1)
    sy = np.nan_to_num(sy, nan=0.0, posinf=hs, neginf=-1.0).clip(-2, hs + 1)
    x0, y0 = np.floor(sx).astype(np.int64), np.floor(sy).astype(np.int64)
    need = np.zeros((hs, ws), dtype=bool)
    for dy in (-1, 0, 1, 2):
        for dx in (-1, 0, 1, 2):
            need[np.clip(y0 + dy, 0, hs - 1), np.clip(x0 + dx, 0, ws - 1)] = True
    return np.flatnonzero(need)


# --------------------------------------------------------------------------------------------------
# Locating markers
# --------------------------------------------------------------------------------------------------

def warm_blob_centroid(frame: np.ndarray) -> np.ndarray:
    """(u, v) px centroid of the warm marker in a thermal frame (H, W) deg C.

    Background = the frame's median; pixels above half the marker's contrast, in the connected region of
    the hottest pixel, weighted by their excess over that threshold.
    """
    f = np.asarray(frame, dtype=np.float32)
    smooth = cv2.GaussianBlur(f, (0, 0), 1.0)  # only to pick the peak robustly against single-pixel noise
    v0, u0 = np.unravel_index(int(np.argmax(smooth)), f.shape)
    bg = float(np.median(f))
    thr = bg + 0.5 * (float(smooth[v0, u0]) - bg)
    mask = (f > thr).astype(np.uint8)
    _, labels = cv2.connectedComponents(mask, connectivity=4)
    region = labels == labels[v0, u0]
    if not mask[v0, u0] or region.sum() < 4:
        raise CalibrationError("thermal marker not found (no warm region above half contrast)")
    w = np.where(region, f - thr, 0.0)
    vv, uu = np.indices(f.shape)
    return np.array([(w * uu).sum() / w.sum(), (w * vv).sum() / w.sum()])


def lobe_peak(heatmap_db: np.ndarray, grid: SensorGrid, radius: int = 1) -> np.ndarray:
    """(u, v) px of a beamformed map's main-lobe peak, to sub-pixel.

    A quadratic in the direction cosines (x, y of the unit look direction) is fitted by least squares to
    the dB values in a (2 radius + 1)^2 window around the maximum; its vertex is mapped back to the grid
    with ``SensorGrid.project``.
    """
    h = np.asarray(heatmap_db, dtype=np.float64)
    if h.shape != (grid.height, grid.width):
        raise ValueError(f"heatmap shape {h.shape} does not match the grid ({grid.height}, {grid.width})")
    v0, u0 = np.unravel_index(int(np.nanargmax(h)), h.shape)
    if not (radius <= v0 < h.shape[0] - radius and radius <= u0 < h.shape[1] - radius):
        raise CalibrationError(f"peak at pixel ({u0}, {v0}) touches the heatmap border; move the marker inside "
                               f"the sensor's field of view")
    d = grid.directions()
    win = (slice(v0 - radius, v0 + radius + 1), slice(u0 - radius, u0 + radius + 1))
    x = d[win][..., 0].ravel() - d[v0, u0, 0]
    y = d[win][..., 1].ravel() - d[v0, u0, 1]
    a = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=1)
    c = np.linalg.lstsq(a, h[win].ravel(), rcond=None)[0]
    hess = np.array([[2 * c[3], c[4]], [c[4], 2 * c[5]]])
    if not np.all(np.linalg.eigvalsh(hess) < 0):
        raise CalibrationError(f"no clean lobe maximum near pixel ({u0}, {v0}) (fitted surface is not concave)")
    dx, dy = np.linalg.solve(hess, -c[1:3])
    px, py = d[v0, u0, 0] + dx, d[v0, u0, 1] + dy
    return grid.project(np.array([[px, py, math.sqrt(max(0.0, 1 - px * px - py * py))]]))[0]


# --------------------------------------------------------------------------------------------------
# The rig, read from the compiled scene (one truth)
# --------------------------------------------------------------------------------------------------

@dataclass
class Rig:
    """World poses of the rig's sensors and the two cameras' fovy, read from a compiled scene model."""

    rgb_pose: SensorPose
    rgb_fovy_deg: float
    thermal_pose: SensorPose
    thermal_fovy_deg: float
    mic_pose: SensorPose
    radar_pose: SensorPose

    def rgb_grid(self, rgb_size: tuple[int, int] = REFERENCE_RGB_SIZE) -> SensorGrid:
        """The head_rgb camera as a pinhole SensorGrid at ``rgb_size`` (H, W) (MuJoCo: fixed fovy)."""
        h, w = rgb_size
        tan_y = math.tan(math.radians(self.rgb_fovy_deg) / 2)
        fovx = math.degrees(2 * math.atan(tan_y * w / h))
        return SensorGrid(int(w), int(h), fovx, self.rgb_fovy_deg)

    def project_rgb(self, points_world: np.ndarray, rgb_size: tuple[int, int] = REFERENCE_RGB_SIZE) -> np.ndarray:
        """(N, 3) world points -> (N, 2) head_rgb pixel coordinates at ``rgb_size``."""
        return self.rgb_grid(rgb_size).project(self.rgb_pose.to_sensor(points_world))


def _camera_pose(data: mujoco.MjData, cam_id: int) -> SensorPose:
    xmat = data.cam_xmat[cam_id].reshape(3, 3)
    return SensorPose(data.cam_xpos[cam_id].copy(), np.stack([xmat[:, 0], xmat[:, 1], -xmat[:, 2]], axis=1))


def scene_rig() -> Rig:
    """The rig of the MuseEnvs scene (build_scene with no objects; the rig does not depend on them)."""
    from muse_envs.scene.builder import SceneConfig, build_scene

    model = build_scene({}, SceneConfig()).model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    rgb, th = model.camera("head_rgb").id, model.camera("thermal_cam").id
    rgb_pose, th_pose = _camera_pose(data, rgb), _camera_pose(data, th)
    rot = rgb_pose.rotation  # the microphone array is co-mounted: it shares the RGB camera's orientation
    rs = model.site("radar_site").id  # the radar's own bracket: site x = right, y = up, boresight -z
    xmat = data.site_xmat[rs].reshape(3, 3)
    radar_rot = np.stack([xmat[:, 0], xmat[:, 1], -xmat[:, 2]], axis=1)
    return Rig(rgb_pose, float(model.cam_fovy[rgb]), th_pose, float(model.cam_fovy[th]),
               SensorPose(data.site_xpos[model.site("mic_array_site").id].copy(), rot),
               SensorPose(data.site_xpos[rs].copy(), radar_rot))


def marker_positions() -> np.ndarray:
    """(16, 3) world positions of the control markers on the table top."""
    return np.array([[x, y, 0.0] for y in MARKER_Y for x in MARKER_X])


# --------------------------------------------------------------------------------------------------
# Calibration runs
# --------------------------------------------------------------------------------------------------

def _xyaxes(pose: SensorPose) -> str:
    right, up = pose.rotation[:, 0], pose.rotation[:, 1]
    return " ".join(f"{v:.12g}" for v in (*right, *up))


def thermal_calibration_model(rig: Rig) -> mujoco.MjModel:
    """A bare table with the rig's two cameras and one mocap marker disc (``marker``), for calibration."""
    r, h = THERMAL_MARKER_RADIUS_M, THERMAL_MARKER_HALF_THICK_M
    cams = "".join(
        f'<camera name="{name}" pos="{" ".join(f"{v:.12g}" for v in pose.origin)}" xyaxes="{_xyaxes(pose)}" '
        f'fovy="{fovy:.12g}"/>'
        for name, pose, fovy in (("head_rgb", rig.rgb_pose, rig.rgb_fovy_deg),
                                 ("thermal_cam", rig.thermal_pose, rig.thermal_fovy_deg)))
    xml = f"""
<mujoco model="thermal_calibration">
  <visual><global offwidth="640" offheight="480"/><map znear="0.02"/></visual>
  <worldbody>
    <geom name="table" type="plane" size="0.55 0.45 0.05" pos="0 0.05 0" rgba="0.72 0.6 0.45 1"/>
    {cams}
    <body name="marker" mocap="true" pos="0 0 0">
      <geom name="marker_disc" type="cylinder" size="{r} {h}" pos="0 0 {h}" rgba="0.05 0.05 0.05 1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _fit(sensor: str, src: np.ndarray, dst: np.ndarray, world: np.ndarray, size: tuple[int, int],
         method: str) -> Calibration:
    h = dlt_homography(src, dst)
    return Calibration(sensor, h, REFERENCE_RGB_SIZE, size, len(src), reprojection_error(h, src, dst),
                       src, dst, world, method)


def calibrate_thermal(rig: Rig, rng: np.random.Generator) -> Calibration:
    from muse_envs.sensors.thermal import ThermalCamera, ThermalConfig

    model = thermal_calibration_model(rig)
    data = mujoco.MjData(model)
    cam = ThermalCamera(model, ThermalConfig())
    cam.reset(rng)
    disc = model.geom("marker_disc").id
    temps = np.full(model.ngeom, ROOM_C)
    temps[disc] = THERMAL_MARKER_TEMP_C
    emis = np.full(model.ngeom, 0.90)  # the table's laminate; it reads room either way
    emis[disc] = THERMAL_MARKER_EMISSIVITY
    src, world = [], []
    try:
        for p in marker_positions():
            data.mocap_pos[0] = p
            mujoco.mj_forward(model, data)
            frame = np.mean([cam.render(data, temps, emis, ROOM_C, rng) for _ in range(THERMAL_FRAMES)], axis=0)
            src.append(warm_blob_centroid(frame))
            world.append(p + np.array([0.0, 0.0, 2 * THERMAL_MARKER_HALF_THICK_M]))  # the disc's top face
    finally:
        cam.close()
    world = np.array(world)
    method = (f"warm discs {THERMAL_MARKER_TEMP_C:g} C e {THERMAL_MARKER_EMISSIVITY:g} r "
              f"{THERMAL_MARKER_RADIUS_M * 1e3:g} mm, ThermalCamera default noise, {THERMAL_FRAMES} frames, "
              f"half-contrast centroid; RGB px = head_rgb projection")
    return _fit("thermal", np.array(src), rig.project_rgb(world), world,
                (cam.config.height, cam.config.width), method)


def _mean_db(maps: list[np.ndarray]) -> np.ndarray:
    return (10 * np.log10(np.mean([10 ** (m.astype(np.float64) / 10) for m in maps], axis=0))).astype(np.float32)


def calibrate_acoustic(rig: Rig, rng: np.random.Generator) -> Calibration:
    from muse_envs.sensors.acoustic import AcousticSource, MicrophoneArray

    mic = MicrophoneArray()
    grid = mic.config.grid
    world = marker_positions()
    src = []
    for p in world:
        # t = 1 s: the default ringtone has rung through the whole 1 s integration window.
        maps = [mic.read([AcousticSource(p)], rig.mic_pose, 1.0, rng) for _ in range(ARRAY_READS)]
        src.append(lobe_peak(_mean_db(maps), grid, LOBE_FIT_RADIUS["acoustic"]))
    method = (f"ringing point sources, MicrophoneArray.read x {ARRAY_READS}, quadratic fit in direction cosines "
              f"({2 * LOBE_FIT_RADIUS['acoustic'] + 1}^2 px); RGB px = head_rgb projection")
    return _fit("acoustic", np.array(src), rig.project_rgb(world), world, (grid.height, grid.width), method)


def marker_range_m(radar, profiles: np.ndarray, direction: np.ndarray) -> float:
    """One-way range (m) of a point echo seen in ``direction`` (sensor frame unit vector): the Bartlett
    beam towards it in every gated range bin (``profiles`` (B, 16)), its peak bin refined by a parabola
    through the dB values of the peak and its two neighbours (the Hann range response's top)."""
    k = 2 * np.pi / radar.config.wavelength_m
    a = np.exp(-1j * k * (radar.virtual_xy @ np.asarray(direction, dtype=np.float64)[:2])) / len(radar.virtual_xy)
    p = 10 * np.log10(np.abs(np.asarray(profiles) @ a) ** 2 + 1e-30)
    i = int(np.argmax(p))
    if not 0 < i < len(p) - 1:
        raise CalibrationError("radar marker's range peak sits on the range gate's edge; widen the gate")
    den = p[i - 1] - 2 * p[i] + p[i + 1]
    frac = 0.5 * (p[i - 1] - p[i + 1]) / den if den < 0 else 0.0
    return float(radar.bin_ranges_m[i] + frac * radar.config.range_resolution_m)


def fit_rigid_pose(sensor_points: np.ndarray, world_points: np.ndarray, det: float = -1.0) -> tuple[np.ndarray, float]:
    """((3, 4) [R | t], RMS residual m) with world ~ R sensor + t, least squares (Kabsch / Umeyama, no scale),
    R orthonormal with determinant ``det``: -1 for the sensors' (right, up, forward) frames, which are
    left-handed (right x up = -forward, as ``builder._look_rotation`` builds them)."""
    q, p = np.asarray(sensor_points, dtype=np.float64), np.asarray(world_points, dtype=np.float64)
    qc, pc = q.mean(axis=0), p.mean(axis=0)
    u, _, vt = np.linalg.svd((p - pc).T @ (q - qc))
    d = np.sign(np.linalg.det(u @ vt)) * np.sign(det)
    r = u @ np.diag([1.0, 1.0, d]) @ vt
    t = pc - r @ qc
    res = p - (q @ r.T + t)
    return np.column_stack([r, t]), float(np.sqrt((res ** 2).sum(axis=1).mean()))


def calibrate_mmwave(rig: Rig, rng: np.random.Generator) -> Calibration:
    """Homography from corner-reflector markers (see the module docstring) and, since the radar ranges,
    its pose: each marker's sensor-frame position is its lobe-peak direction times its range
    (:func:`marker_range_m`), and the rigid transform to the markers' world positions is fitted by
    :func:`fit_rigid_pose`."""
    from muse_envs.sensors.radar import MmWaveRadar, RadarConfig, Scatterers

    radar = MmWaveRadar(RadarConfig(range_gate_m=RADAR_CALIBRATION_GATE_M))
    grid = radar.config.grid
    if grid != RadarConfig().grid:
        raise RuntimeError("calibration radar grid differs from the default grid")
    world = marker_positions() + np.array([0.0, 0.0, RADAR_MARKER_Z_M])
    # The pose fit also uses the same grid of markers on the table top: markers in one plane leave a mirror
    # ambiguity (a rigid pose and its reflection through the plane fit equally), two planes do not.
    pose_world = np.concatenate([world, marker_positions()])
    src, local = [], []
    tx, ty = grid.tan_half
    for k, p in enumerate(pose_world):
        reflector = Scatterers(p[None], np.zeros((1, 3)), np.array([CORNER_REFLECTOR_AMPLITUDE]), 0.0)
        profiles = [radar.range_profiles(reflector, rig.radar_pose, rng) for _ in range(ARRAY_READS)]
        uv = lobe_peak(_mean_db([radar.heatmap_db(pr) for pr in profiles]), grid, LOBE_FIT_RADIUS["mmwave"])
        if k < len(world):
            src.append(uv)
        ray = np.array([tx * ((uv[0] + 0.5) / grid.width * 2 - 1), ty * (1 - (uv[1] + 0.5) / grid.height * 2), 1.0])
        ray /= np.linalg.norm(ray)
        rng_m = np.mean([marker_range_m(radar, pr, ray) for pr in profiles])
        local.append(rng_m * ray)
    pose, pose_err = fit_rigid_pose(np.array(local), pose_world)
    method = (f"corner reflector (point scatterer, amplitude {CORNER_REFLECTOR_AMPLITUDE:g}), MmWaveRadar.read x "
              f"{ARRAY_READS} with range gate {RADAR_CALIBRATION_GATE_M} m, markers {RADAR_MARKER_Z_M:g} m above the "
              f"table, quadratic fit in direction cosines "
              f"({2 * LOBE_FIT_RADIUS['mmwave'] + 1}^2 px); RGB px = head_rgb projection; pose: lobe direction x "
              f"parabolic range peak per marker, these and the same grid on the table top, rigid fit (RMS "
              f"{1e3 * pose_err:.2f} mm)")
    cal = _fit("mmwave", np.array(src), rig.project_rgb(world), world, (grid.height, grid.width), method)
    cal.pose, cal.pose_error_m = pose, pose_err
    cal.__post_init__()
    return cal


CALIBRATORS = {"thermal": calibrate_thermal, "acoustic": calibrate_acoustic, "mmwave": calibrate_mmwave}


def run_calibration(sensors: tuple[str, ...] = SENSORS, seed: int = 0, write: bool = True) -> dict[str, Calibration]:
    """Calibrate ``sensors``; with ``write`` save assets/calibration/<sensor>.json. Returns the results."""
    rig = scene_rig()
    out = {}
    for k, sensor in enumerate(sensors):
        if sensor not in CALIBRATORS:
            raise ValueError(f"unknown sensor {sensor!r}; known: {SENSORS}")
        calib = CALIBRATORS[sensor](rig, np.random.default_rng([seed, k]))
        if write:
            calib.save(calibration_dir() / f"{sensor}.json")
        out[sensor] = calib
    return out


def main(argv: list[str] | None = None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description="Estimate the sensor -> RGB homographies and write "
                                             "assets/calibration/<sensor>.json")
    ap.add_argument("--sensors", nargs="+", default=list(SENSORS), choices=SENSORS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dry-run", action="store_true", help="report only, write nothing")
    args = ap.parse_args(argv)
    results = run_calibration(tuple(args.sensors), args.seed, write=not args.dry_run)
    for sensor, c in results.items():
        res = np.sqrt(((apply_homography(c.H, c.sensor_points) - c.rgb_points) ** 2).sum(axis=1))
        print(f"{sensor:9s} grid {c.sensor_size[1]}x{c.sensor_size[0]} -> RGB {c.rgb_size[1]}x{c.rgb_size[0]}: "
              f"{c.n_points} markers, reprojection RMS {c.reprojection_error_px:.3f} px (max {res.max():.3f} px)")


if __name__ == "__main__":
    main()
