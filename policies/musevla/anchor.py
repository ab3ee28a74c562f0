"""The target's table point: the anchor of ``wrist_targets="target"`` (issue 28, the hand's limit).

With that frame the chunk's wrist x and y are offsets from the point where the head camera's ray through
the stage target's pixel meets a horizontal plane, in the wrist slides' frame (z and the angles stay offsets
from the commanded pose, as ``"relative"``). Training takes the pixel from the demo's label (``target_px``,
the centroid of the target's visible pixels); acting takes the aux head's estimate of it. The chunk then
moves with the estimate by construction: a learnt expert that ignored the estimate it was handed
(RESULTS.md, "The action expert does not read the target it is handed") can no longer do so.

The map is a homography (a pinhole camera's image of a plane is one), fitted once from the compiled scene's
camera (:func:`muse_envs.sensors.calibration.scene_rig`) and the wrist body's origin at zero slides.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

ANCHOR_Z = 0.05
"""Height (m, world; the table top is z = 0) of the plane the target's pixel is carried to. A pixel is the
centroid of the target's visible pixels, somewhere up a 10-20 cm can or bottle; 5 cm is about a can's middle.
The plane sets only the scale of the map: training labels and acting use the same map of a pixel, so a
different height moves every anchor of a pixel alike and the labels absorb it (not tuned)."""
ANCHOR_SCALE = 0.1
"""Metres per unit of the expert's input, the commanded wrist's offset from the anchor (tens of cm)."""
_GRID = np.linspace(-0.35, 0.35, 8)  # fitting points on the plane (m), the table's reach


def pixel_to_unit(px, image_size: int):
    """Pixel (column, row; pixel centres at integers, as ``target_px``) -> the aux label's [-1, 1] units, the
    image's edges at -1 and 1. Works on numpy arrays and torch tensors alike (arithmetic only)."""
    return (px + 0.5) / image_size * 2 - 1


def unit_to_pixel(xy, image_size: int):
    """The inverse of :func:`pixel_to_unit`: [-1, 1] units -> pixel (column, row)."""
    return (xy + 1) * (0.5 * image_size) - 0.5


@lru_cache(maxsize=4)
def anchor_homography(image_size: int) -> np.ndarray:
    """(3, 3) float64 H taking a head-camera pixel (column, row; pixel centres at integers, as ``target_px``)
    of a ``image_size`` square image to the wrist slides' (x, y) of the point at ``ANCHOR_Z`` it sees."""
    import mujoco

    from muse_envs.scene.builder import SceneConfig, build_scene
    from muse_envs.sensors.calibration import dlt_homography, scene_rig

    model = build_scene({}, SceneConfig()).model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # every joint at 0: the wrist body at the slides' origin
    origin = data.xpos[model.body("xhand/wrist").id, :2].copy()
    gx, gy = np.meshgrid(_GRID, _GRID)
    world = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, ANCHOR_Z)], 1)
    px = scene_rig().project_rgb(world, (image_size, image_size))
    ok = np.isfinite(px).all(1)
    return dlt_homography(px[ok], world[ok, :2] - origin)


def pixel_anchor(px: np.ndarray, image_size: int) -> np.ndarray:
    """(..., 2) pixels -> (..., 2) float32 wrist-slide (x, y) of their table points (NaN stays NaN)."""
    h = anchor_homography(int(image_size))
    p = np.asarray(px, dtype=np.float64)
    q = p @ h[:, :2].T + h[:, 2]
    return (q[..., :2] / q[..., 2:]).astype(np.float32)


def filled_pixels(target_px: np.ndarray, episode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``target_px`` (N, 2) with each NaN row (the target hidden) given its episode's last visible pixel
    before it, else the first after it; and (N,) bool, False for rows of an episode that never shows its
    target (no anchor to label them in)."""
    px = np.array(target_px, dtype=np.float32)
    ep = np.asarray(episode)
    ok = np.isfinite(px).all(1)
    out = px.copy()
    have = np.ones(len(px), bool)
    for e in np.unique(ep):
        rows = np.flatnonzero(ep == e)
        vis = rows[ok[rows]]
        if len(vis) == 0:
            have[rows] = False
            continue
        # the index of the last visible row at or before each row (the first visible one before any)
        k = np.searchsorted(vis, rows, side="right") - 1
        out[rows] = px[vis[np.maximum(k, 0)]]
    return out, have


def snap_pixel(px: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(2,) float32: the centroid (column, row) of the candidate region that comes nearest the pixel ``px``
    (column, row); ``px`` itself when there is none. ``mask`` is either (K, H, W) bool, one mask per
    described object (an instance segmenter's answer: ``SensorTools.segment_instances``), or (H, W) bool, a
    union mask, whose 8-connected regions are then the candidates (two objects touching in the image count as
    one, and the centroid lands between them). The grounding mask holds the described candidates' visible
    pixels, so this is the visible centre of the candidate a pointer-like estimate names, measured in the
    image instead of regressed (config anchor_snap)."""
    m = np.asarray(mask, dtype=bool)
    if m.ndim == 2:
        from scipy import ndimage

        lab, n = ndimage.label(m, structure=np.ones((3, 3), bool))
        m = lab[None] == np.arange(1, n + 1)[:, None, None]
    elif m.ndim != 3:
        raise ValueError(f"snap_pixel: mask must be (H, W) or (K, H, W), got shape {m.shape}")
    p = np.asarray(px, dtype=np.float64).reshape(2)
    m = m[m.any((1, 2))] if len(m) else m
    if not len(m) or not np.isfinite(p).all():
        return p.astype(np.float32)
    near = [np.min((xs - p[0]) ** 2 + (ys - p[1]) ** 2) for ys, xs in (np.nonzero(r) for r in m)]
    ys, xs = np.nonzero(m[int(np.argmin(near))])
    return np.array([xs.mean(), ys.mean()], dtype=np.float32)


def stage_start_pixels(target_px: np.ndarray, episode: np.ndarray, stage: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) float32: for every row, the first visible target pixel of its episode's stage (the target where
    it stood before the hand came over it; ``wrist_targets="target_start"``); and (N,) bool, False for rows
    of a stage that never shows its target."""
    px = np.asarray(target_px, dtype=np.float32)
    group = np.stack([np.asarray(episode, np.int64), np.asarray(stage, np.int64)], 1)
    groups, gid = np.unique(group, axis=0, return_inverse=True)
    gid = gid.reshape(-1)
    vis = np.flatnonzero(np.isfinite(px).all(1))
    seen, first = np.unique(gid[vis], return_index=True)  # each group's first visible row, in file order
    row = np.full(len(groups), -1)
    row[seen] = vis[first]
    r = row[gid]
    have = r >= 0
    out = np.where(have[:, None], px[np.maximum(r, 0)], np.float32(np.nan)).astype(np.float32)
    return out, have
