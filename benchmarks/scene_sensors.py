"""Sensor physics measured in the real task scenes (the figures behind tests/sensors/test_scene_physics.py).

    python -m benchmarks.scene_sensors [--seeds 50]

Prints, per base task, on how many seeds the target ranks right in its modality (mean heatmap inside each
candidate's mask: hot/occupied strongest, cold/empty weakest, room in between), and the mmWave contrast of
the occupied box over the best empty one per hidden item (median, 10th percentile, right box count).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from muse_envs.sensors.evaluation import MODALITY, box_contrast, count_right  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=50)
    a = p.parse_args(argv)
    seeds = range(a.seeds)
    ranks = {env_id: count_right(env_id, seeds) for env_id in tqdm(MODALITY, desc="ranking")}
    contrasts = {item: box_contrast(item, seeds) for item in tqdm(("can", "shovel", "tape"), desc="radar")}
    for env_id, n in ranks.items():
        print(f"{env_id:32s} {MODALITY[env_id]:8s} target ranks right on {n}/{a.seeds} seeds")
    for item, c in contrasts.items():
        print(f"mmwave occupied-minus-best-empty box, {item:6s}: median {np.median(c):5.1f} dB, "
              f"p10 {np.percentile(c, 10):5.1f} dB, right box {(c > 0).sum()}/{len(c)}")


if __name__ == "__main__":
    main()
