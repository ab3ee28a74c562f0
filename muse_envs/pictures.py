"""What the sensors see: one PNG with the RGB frame, every colorized heatmap and every grounded image.

    python -m muse_envs.pictures --env MuseEnvs/AcousticSearch-v0 --seed 0 --out pictures/acoustic_0.png

Top row: the head camera's RGB frame, then the thermal, acoustic and mmWave heatmaps colorized with their
fixed ranges (muse_envs.sensors.colormap). Bottom row: the target's mask, then each grounded image
(m = M s + (1 - M) o) grounded on the task's candidates ("the towels", "the boxes", ...). Every panel is
upscaled (nearest neighbour, so pixels stay visible) and labelled; the target instance is named in the
mask panel's label.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import muse_envs  # noqa: E402,F401
from muse_envs.sensors.tools import SENSORS  # noqa: E402

PANEL_PX = 256  # each panel's side after upscaling
LABEL_PX = 22  # label strip height


def plural_description(names: list[str], env) -> str:
    """'the towels' / 'the clothes' / 'the boxes' for the catalog kinds of ``names``."""
    kinds = sorted({env.scene.slots[n].name for n in names})
    words = []
    for k in kinds:
        if k.endswith("s"):
            words.append(k)
        elif k.endswith(("x", "sh", "ch")):
            words.append(k + "es")
        else:
            words.append(k + "s")
    return "the " + " and the ".join(words)


def _panel(img: np.ndarray, label: str) -> np.ndarray:
    """(PANEL_PX + LABEL_PX, PANEL_PX, 3) uint8: the image upscaled with a label strip above it."""
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    big = cv2.resize(img, (PANEL_PX, PANEL_PX), interpolation=cv2.INTER_NEAREST)
    strip = np.full((LABEL_PX, PANEL_PX, 3), 255, dtype=np.uint8)
    cv2.putText(strip, label[:40], (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([strip, big], axis=0)


def sheet(env_id: str, seed: int, image_size: int = 128) -> tuple[np.ndarray, str]:
    """(image (H, W, 3) uint8, caption): the contact sheet of one reset of ``env_id``."""
    env = gym.make(env_id, sensors="all", image_size=image_size)
    try:
        obs, info = env.reset(seed=seed)
        u = env.unwrapped
        tools = u.tools
        stage = u.episode.stages[0]
        text = plural_description(stage.candidates, u)
        top = [_panel(obs["rgb"], "rgb")]
        bottom = [_panel((tools.segment(text) * 255).astype(np.uint8), f"mask: {text}")]
        for s in SENSORS:
            heat = obs[s]
            unit = "C" if s == "thermal" else "dB"
            top.append(_panel(tools.colorize(s, heat), f"{s} {heat.min():.1f}..{heat.max():.1f} {unit}"))
            bottom.append(_panel(tools.grounded_image(s, text), f"grounded {s}"))
        img = np.concatenate([np.concatenate(top, axis=1), np.concatenate(bottom, axis=1)], axis=0)
        caption = f"{env_id} seed {seed}: {u.episode.instruction} target {stage.targets}"
        return img, caption
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="MuseEnvs/AcousticSearch-v0")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size", type=int, default=128, help="observation size (px)")
    p.add_argument("--out", default="pictures/sensors.png")
    a = p.parse_args(argv)
    img, caption = sheet(a.env, a.seed, a.size)
    strip = np.full((26, img.shape[1], 3), 255, dtype=np.uint8)
    cv2.putText(strip, caption[:160], (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    img = np.concatenate([strip, img], axis=0)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img[..., ::-1]):
        raise OSError(f"could not write {out}")
    print(f"wrote {out} ({img.shape[1]} x {img.shape[0]}): {caption}")


if __name__ == "__main__":
    main()
