"""Colorizing heatmaps: fixed ranges, RGB (not BGR) LUTs, errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from muse_envs.sensors.colormap import (
    ACOUSTIC_SPAN_DB,
    MMWAVE_SPAN_DB,
    colorize,
    colormap_lut,
    to_index,
    value_range,
)


def test_luts_are_opencv_maps_in_rgb_order():
    for name, code in (("inferno", cv2.COLORMAP_INFERNO), ("plasma", cv2.COLORMAP_PLASMA),
                       ("viridis", cv2.COLORMAP_VIRIDIS)):
        lut = colormap_lut(name)
        assert lut.shape == (256, 3) and lut.dtype == np.uint8
        bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], code)[:, 0]
        assert np.array_equal(lut, bgr[:, ::-1])
    # Inferno ends pale yellow (R, G high, B lowest); viridis starts dark purple (B > G).
    assert colormap_lut("inferno")[255, 2] < colormap_lut("inferno")[255, 0]
    assert colormap_lut("viridis")[0, 2] > colormap_lut("viridis")[0, 1]


def test_thermal_fixed_range_0_to_60_c():
    lut = colormap_lut("inferno")
    hm = np.array([[0.0, 60.0, -10.0, 100.0, 30.0, np.nan]], dtype=np.float32)
    rgb = colorize("thermal", hm)
    assert rgb.shape == (1, 6, 3) and rgb.dtype == np.uint8
    assert np.array_equal(rgb[0, 0], lut[0]) and np.array_equal(rgb[0, 1], lut[255])
    assert np.array_equal(rgb[0, 2], lut[0]) and np.array_equal(rgb[0, 3], lut[255])  # clipped
    assert np.array_equal(rgb[0, 4], lut[128])
    assert np.array_equal(rgb[0, 5], lut[0])  # NaN -> first colour
    assert value_range("thermal", hm) == (0.0, 60.0)


def test_acoustic_and_mmwave_ranges_follow_the_frame_peak():
    for sensor, span, name in (("acoustic", ACOUSTIC_SPAN_DB, "plasma"), ("mmwave", MMWAVE_SPAN_DB, "viridis")):
        lut = colormap_lut(name)
        peak = 71.3
        hm = np.array([[peak, peak - span, peak - 2 * span, peak - span / 2]], dtype=np.float32)
        rgb = colorize(sensor, hm)
        assert np.array_equal(rgb[0, 0], lut[255])
        assert np.array_equal(rgb[0, 1], lut[0]) and np.array_equal(rgb[0, 2], lut[0])
        assert to_index(sensor, hm)[0, 3] in (127, 128)  # half way (float32 rounding either side)
        # The same map shifted by a constant colours the same (range relative to the peak)...
        shifted = to_index(sensor, hm + 12.0).astype(int)
        assert np.abs(shifted - to_index(sensor, hm)).max() <= 1
        # ...unless the caller fixes the top of the range (e.g. the peak inside a mask).
        assert to_index(sensor, hm, peak_db=peak + span / 2)[0, 0] in (127, 128)
        assert value_range(sensor, hm) == pytest.approx((peak - span, peak))
    assert 3.0 <= ACOUSTIC_SPAN_DB <= 10.0  # spec: "a few dB"


def test_all_nan_frame_is_dark_and_bad_inputs_raise():
    out = colorize("acoustic", np.full((4, 5), np.nan))
    assert out.shape == (4, 5, 3) and np.all(out == colormap_lut("plasma")[0])
    with pytest.raises(ValueError, match="thermal"):
        colorize("lidar", np.zeros((2, 2)))
    with pytest.raises(ValueError, match="2-D"):
        colorize("thermal", np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match="known"):
        colormap_lut("jet")
