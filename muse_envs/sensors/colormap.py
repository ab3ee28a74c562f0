"""Colorizing sensor heatmaps with fixed ranges (DESIGN.md: heatmaps stay in physical units; colour is a
separate step).

| sensor    | colormap | range                                   | why                                           |
|-----------|----------|-----------------------------------------|-----------------------------------------------|
| thermal   | inferno  | 0 .. 60 deg C, absolute                 | spec: "Colormap inferno, fixed 0-60 C"        |
| acoustic  | plasma   | [peak - 6 dB, peak] of the frame        | see ACOUSTIC_SPAN_DB                          |
| mmwave    | viridis  | [peak - 20 dB, peak] of the frame       | see MMWAVE_SPAN_DB                            |

Values below a range map to the first colour, above it to the last; NaN / inf map to the first colour.
The 256-entry LUTs are OpenCV's COLORMAP_INFERNO / PLASMA / VIRIDIS converted from BGR to RGB.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

THERMAL_RANGE_C = (0.0, 60.0)  # spec: inferno, fixed 0-60 C (cold drinks 4-8 C dark, hot 50-60 C bright)
# Acoustic: spec "Choose the acoustic colormap's fixed range in dB relative to the frame's peak (a few dB)".
# The covered phone beats the next covering by only ~1-2 dB (spec, 18-25 cm spacing), so a 6 dB span puts
# that difference across 1/6 to 1/3 of the colour ramp, while the lobe's fall-off away from the source
# (the 4 kHz main lobe is -3 dB at +-23 deg) still shows where the sound comes from.
ACOUSTIC_SPAN_DB = 6.0
# mmWave: relative as well, 20 dB. The radar map is in dB re a metal can at 0.5 m, but its absolute level
# moves with range and with the item (can 0 dB, bottle -5, tape -12) by more than the contrast that
# matters (occupied minus empty box: 2.5-9 dB, spec), so an absolute range would leave weak items dark.
# 20 dB below the peak keeps an empty cardboard box (-16 dB) visible but dim against a 0 to -5 dB item.
MMWAVE_SPAN_DB = 20.0

_CV2_MAPS = {"inferno": cv2.COLORMAP_INFERNO, "plasma": cv2.COLORMAP_PLASMA, "viridis": cv2.COLORMAP_VIRIDIS}
SENSOR_COLORMAP = {"thermal": "inferno", "acoustic": "plasma", "mmwave": "viridis"}
SENSORS = tuple(SENSOR_COLORMAP)


@lru_cache(maxsize=None)
def colormap_lut(name: str) -> np.ndarray:
    """(256, 3) uint8 RGB colours of an OpenCV colormap ("inferno", "plasma", "viridis"); read-only."""
    if name not in _CV2_MAPS:
        raise ValueError(f"unknown colormap {name!r}; known: {sorted(_CV2_MAPS)}")
    ramp = np.arange(256, dtype=np.uint8).reshape(256, 1)
    bgr = cv2.applyColorMap(ramp, _CV2_MAPS[name]).reshape(256, 3)
    lut = np.ascontiguousarray(bgr[:, ::-1])  # OpenCV gives BGR
    lut.setflags(write=False)
    return lut


def _check_sensor(sensor: str) -> None:
    if sensor not in SENSOR_COLORMAP:
        raise ValueError(f"unknown sensor {sensor!r}; known: {SENSORS}")


def value_range(sensor: str, heatmap: np.ndarray, peak_db: float | None = None) -> tuple[float, float]:
    """(lo, hi) of the colour ramp for this frame, in the heatmap's unit.

    ``peak_db`` overrides the frame's peak for the relative (acoustic / mmwave) ranges, e.g. the peak
    inside a mask; ignored for thermal. A frame with no finite value gives (0, span) (everything dark).
    """
    _check_sensor(sensor)
    if sensor == "thermal":
        return THERMAL_RANGE_C
    span = ACOUSTIC_SPAN_DB if sensor == "acoustic" else MMWAVE_SPAN_DB
    if peak_db is None:
        h = np.asarray(heatmap)
        finite = h[np.isfinite(h)]
        peak_db = float(finite.max()) if finite.size else span
    if not np.isfinite(peak_db):
        raise ValueError(f"peak_db must be finite, got {peak_db!r}")
    return float(peak_db) - span, float(peak_db)


def to_index(sensor: str, heatmap: np.ndarray, peak_db: float | None = None) -> np.ndarray:
    """(H, W) uint8 colour index 0..255: linear over ``value_range``, clipped; non-finite -> 0."""
    h = np.asarray(heatmap, dtype=np.float32)
    if h.ndim != 2:
        raise ValueError(f"heatmap must be 2-D (H, W), got shape {h.shape}")
    lo, hi = value_range(sensor, h, peak_db)
    scaled = (h - np.float32(lo)) * np.float32(255.0 / (hi - lo))
    scaled = np.nan_to_num(scaled, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(np.rint(scaled), 0, 255).astype(np.uint8)


def colorize(sensor: str, heatmap: np.ndarray, peak_db: float | None = None) -> np.ndarray:
    """(H, W) heatmap in physical units -> (H, W, 3) uint8 RGB with the sensor's fixed colormap and range.

    ``sensor``: "thermal" (deg C), "acoustic" or "mmwave" (dB). See the module table for the ranges.
    """
    _check_sensor(sensor)
    return colormap_lut(SENSOR_COLORMAP[sensor])[to_index(sensor, heatmap, peak_db)]
