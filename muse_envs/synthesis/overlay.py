"""The keyword's colour overlaid on the segmenter's mask, and the clone-shift negative (paper Sec. 3.4).

Composition as ``muse_envs.perception.grounded_image``: m = M * s + (1 - M) * o, with s a synthesized
colorized heatmap. Choice of s: no RGB texture. The real colorized heatmap over an object is smooth (the
thermal camera, the beamformer and the radar all blur far more than the 64 px object edges), so s is a
flat fill of the keyword's colormap index with a slight fall-off toward the mask's edge: over a 3 x 3 box
mean e of the mask, index = base - drop * (1 - e), drop drawn per episode in [0, 24] index steps (up to
~6 C of inferno, ~0.6 dB of plasma, ~2 dB of viridis), as a blurred real map dims at the object's rim; the
colour is read from the sensor's LUT, so it stays on the real ramp.

Clone-shift: the target's mask copied to a place shifted by one (dy, dx) constant through the episode,
painted with a wrong state's colour. The shift is drawn so the clone never overlaps the target (with a
2 px gap, in every frame) and at least 90 % of its pixels stay inside the frame (the rest, if the target
is carried out of the region the shift allows, is clipped). The synthesized image then shows two
candidates; the stored mask is the union (the segmenter given the plural description would find both),
and the description stays the target's kind.

All operations are vectorised over the whole episode (T, H, W).
"""

from __future__ import annotations

import numpy as np

from muse_envs.sensors.colormap import SENSOR_COLORMAP, colormap_lut

EDGE_DROP_MAX = 24.0  # index steps of the rim fall-off (see the module docstring)
CLONE_GAP_PX = 2
CLONE_MIN_INSIDE = 0.9
CLONE_TRIES = 48


def _rim(mask: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """The (t, y, x) coordinates of the mask's pixels and, at each, the 3 x 3 box mean e of the mask (zero
    padded; 1 inside, down to 1/9 at a lone pixel): computed at the masked pixels only (about 1 % of a
    frame), not over the whole (T, H, W)."""
    p = np.pad(mask, ((0, 0), (1, 1), (1, 1)))
    t, y, x = np.nonzero(mask)
    cnt = np.zeros(t.shape, np.int32)
    for i in range(3):
        for j in range(3):
            cnt += p[t, y + i, x + j]
    return (t, y, x), cnt.astype(np.float32) * np.float32(1.0 / 9.0)


def _dilate(m: np.ndarray, r: int) -> np.ndarray:
    out = m.copy()
    for _ in range(r):
        d = out.copy()
        d[:, 1:] |= out[:, :-1]
        d[:, :-1] |= out[:, 1:]
        d[:, :, 1:] |= out[:, :, :-1]
        d[:, :, :-1] |= out[:, :, 1:]
        out = d
    return out


def shift_mask(mask: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """(T, H, W) mask moved by (dy, dx) pixels, pixels leaving the frame dropped."""
    T, H, W = mask.shape
    out = np.zeros_like(mask)
    if abs(dy) >= H or abs(dx) >= W:
        return out
    ys, yd = slice(max(-dy, 0), H - max(dy, 0)), slice(max(dy, 0), H - max(-dy, 0))
    xs, xd = slice(max(-dx, 0), W - max(dx, 0)), slice(max(dx, 0), W - max(-dx, 0))
    out[:, yd, xd] = mask[:, ys, xs]
    return out


def find_shift(mask: np.ndarray, rng: np.random.Generator, tries: int = CLONE_TRIES) -> tuple[int, int] | None:
    """A clone shift (dy, dx) for the episode's target mask (T, H, W), or None if no place is found."""
    T, H, W = mask.shape
    total = int(mask.sum())
    if total == 0:
        return None
    rows, cols = np.flatnonzero(mask.any(axis=(0, 2))), np.flatnonzero(mask.any(axis=(0, 1)))
    r0, r1, c0, c1 = rows[0], rows[-1], cols[0], cols[-1]
    # Shifts keeping the episode's whole mask extent in the frame, when there are any; else any shift.
    ylo, yhi = (-r0, H - 1 - r1) if H - 1 - r1 > -r0 else (-(H - 1), H - 1)
    xlo, xhi = (-c0, W - 1 - c1) if W - 1 - c1 > -c0 else (-(W - 1), W - 1)
    keepout = _dilate(mask, CLONE_GAP_PX)
    for _ in range(tries):
        dy, dx = int(rng.integers(ylo, yhi + 1)), int(rng.integers(xlo, xhi + 1))
        if abs(dy) <= CLONE_GAP_PX and abs(dx) <= CLONE_GAP_PX:
            continue
        moved = shift_mask(mask, dy, dx)
        if moved.sum() < CLONE_MIN_INSIDE * total or (moved & keepout).any():
            continue
        return dy, dx
    return None


def fill_index(mask: np.ndarray, index: int, edge_drop: float) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """A smooth fill's colormap index at the mask's pixels: (coordinates (t, y, x), uint8 index), ``index``
    inside, falling by up to ``edge_drop`` at the mask's rim."""
    where, e = _rim(mask)
    idx = np.clip(np.rint(np.float32(index) - np.float32(edge_drop) * (1.0 - e)), 0, 255).astype(np.uint8)
    return where, idx


def overlay(rgb: np.ndarray, mask: np.ndarray, modality: str, index: int, edge_drop: float = 0.0,
            clone: tuple[int, int] | None = None, clone_index: int | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """(sensor_image (T, H, W, 3) uint8, mask (T, H, W) bool) of an episode: the keyword's colour (colormap
    ``index`` of ``modality``'s LUT) over ``mask``, plus the clone at shift ``clone`` in ``clone_index``'s
    colour. The returned mask is the target's, or its union with the clone's. Only the masked pixels are
    touched (a copy of rgb, then the fill written at the mask's coordinates)."""
    rgb = np.asarray(rgb)
    mask = np.asarray(mask, dtype=bool)
    if rgb.ndim != 4 or rgb.shape[-1] != 3 or mask.shape != rgb.shape[:3]:
        raise ValueError(f"overlay: rgb {rgb.shape} must be (T, H, W, 3) and mask {mask.shape} (T, H, W)")
    lut = colormap_lut(SENSOR_COLORMAP[modality])
    out = rgb.copy()
    where, idx = fill_index(mask, index, edge_drop)
    out[where] = lut[idx]
    M = mask
    if clone is not None:
        if clone_index is None:
            raise ValueError("overlay: a clone needs its clone_index")
        cm = shift_mask(mask, *clone) & ~mask
        where, idx = fill_index(cm, clone_index, edge_drop)
        out[where] = lut[idx]
        M = mask | cm
    return out, M
