"""Does the snap find the target's centre when it is handed the target's own pixel? (issue 28, anchor_snap)

    python -m benchmarks.studies.snap_regions --ids MuseEnvs/ThermalPickPlace-v0 MuseEnvs/AcousticSearch-v0 \\
        MuseEnvs/RadarBoxOpen-v0 --seeds 60 --seed-start 100000

``anchor_snap`` moves the policy's target estimate to the centre of a described candidate. This measures the
tool alone, with a perfect estimate: for every scene, the first stage's target's visible-pixel centroid (the
training anchor) is snapped among the candidates of the stage's description, once among the 8-connected
regions of the union mask (what a plain segmenter gives) and once among one mask per object (an instance
segmenter's answer, ``SensorTools.segment_instances``). A snap that moves a perfect estimate is an error the
policy inherits: objects that touch in the image form one region, whose centroid lies between them. Printed
per ID: the median and the 90th percentile of the move (px) and the scenes moved over 3 px. No policy, no
training: the seeds default to the demo seeds (100000+), never a selection or report seed.
"""

from __future__ import annotations

import argparse

import numpy as np
from tqdm import tqdm

MOVED_PX = 3.0  # a move this large is a wrong anchor: about 4 cm on the table at 64 px


def measure(env_id: str, seeds: range, image_size: int = 64) -> dict:
    """{"id", "n", "union": moves (px), "instances": moves (px)} over ``seeds`` of ``env_id``."""
    import gymnasium as gym

    import muse_envs  # noqa: F401  (registers the IDs)
    from muse_envs.episodes.labels import stage_labels
    from muse_envs.perception import SimSegmenter
    from policies.musevla.anchor import snap_pixel

    env = gym.make(env_id, image_size=image_size).unwrapped
    union, inst = [], []
    try:
        for seed in tqdm(seeds, desc=env_id.split("/")[-1], leave=False):
            env.reset(seed=seed)
            seg = SimSegmenter(env)
            _, desc = stage_labels(env.episode, 0)
            own = seg.mask_of([env.episode.stages[0].targets[0]])
            if not own.any():  # a target hidden from the start has no anchor to snap to
                continue
            ys, xs = np.nonzero(own)
            px = np.array([xs.mean(), ys.mean()])
            union.append(float(np.linalg.norm(snap_pixel(px, seg(None, desc)) - px)))
            inst.append(float(np.linalg.norm(snap_pixel(px, seg.instances(None, desc)) - px)))
    finally:
        env.close()
    return {"id": env_id, "n": len(union), "union": np.array(union), "instances": np.array(inst)}


def _cell(d: np.ndarray) -> str:
    if not len(d):
        return "-"
    return f"{np.median(d):.2f} / {np.percentile(d, 90):.2f} / {int((d > MOVED_PX).sum())}"


def main(argv: list[str] | None = None) -> None:
    from benchmarks.harness import check_ids
    from benchmarks.studies.sensor_choice import BASE_IDS

    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.snap_regions", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ids", nargs="+", default=list(BASE_IDS))
    p.add_argument("--seeds", type=int, default=60)
    p.add_argument("--seed-start", type=int, default=100_000)
    p.add_argument("--image-size", type=int, default=64)
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    if a.seeds < 1:
        p.error(f"--seeds must be >= 1, got {a.seeds}")
    print(f"| ID | scenes | union regions: median / p90 px / moved > {MOVED_PX:g} px "
          f"| instances: median / p90 px / moved > {MOVED_PX:g} px |\n|---|---|---|---|")
    for env_id in a.ids:
        r = measure(env_id, range(a.seed_start, a.seed_start + a.seeds), a.image_size)
        print(f"| {env_id} | {r['n']} | {_cell(r['union'])} | {_cell(r['instances'])} |", flush=True)


if __name__ == "__main__":
    main()
