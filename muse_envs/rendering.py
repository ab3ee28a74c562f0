"""Offscreen renderers sized to their frame.

MuJoCo makes a context's offscreen framebuffer ``model.vis.global_.offwidth x offheight`` (the scene's
640 x 480) whatever the viewport, and every ``mjr_render`` clears all of it. On the CPU (Mesa llvmpipe)
a 128 x 128 observation drawn into a buffer of its own size is the same image, pixel for pixel, and costs
about 0.1 ms less per frame: ``python -m benchmarks.perf`` times both buffers frame by frame and checks the
pixels (2026-12-14, one core: 0.90-1.24 ms against 1.03-1.37 ms across the six IDs).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import mujoco


@contextmanager
def offscreen_size(model: mujoco.MjModel, width: int, height: int) -> Iterator[None]:
    """Contexts made inside get a ``width x height`` offscreen buffer; the model's own size is restored."""
    vis = model.vis.global_
    saved = (vis.offwidth, vis.offheight)
    vis.offwidth, vis.offheight = int(width), int(height)
    try:
        yield
    finally:
        vis.offwidth, vis.offheight = saved


def sized_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` whose offscreen buffer is exactly ``height x width``."""
    with offscreen_size(model, width, height):
        return mujoco.Renderer(model, height, width)
