"""Can the stage's sensor map alone tell the target from the other candidates? A readout with no learning: the
ceiling a policy that reads the map can reach on the choice (issue 28 item 6: is a base task's failure to
choose the learner's or the sensor's?).

    python -m benchmarks.studies.sensor_choice --seeds 24 --seed-start 50000

For each seed of each base ID: reset, take the first stage's sensor map (``obs[modality]``, on the RGB grid:
degrees C for the thermal camera, dB for the microphone array's and the radar's maps), the mean of the map
inside each candidate's own visible pixels (the simulator's instance masks: the best segmentation a
policy could have), and pick by the instruction's rule:

- thermal ``hot`` / ``cold``: the warmest / coldest candidate; ``room``: the candidate nearest the scene's
  own background (the median of the map outside every candidate, which is at room temperature);
- acoustic: the loudest covering (the phone rings under it);
- mmWave ``occupied`` / ``empty``: the loudest / quietest box (an item inside adds its echo).

Printed per ID and per subtask: right of n (a candidate that shows no pixel counts as never picked), and
the chance rate of the same scenes (the mean of 1 / candidates). Selection seeds by default (below the demo
seeds, never a Table 1 seed); nothing here is tuned on them. Costs one reset with every sensor per seed.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
from tqdm import tqdm

BASE_IDS = ("MuseEnvs/ThermalPickPlace-v0", "MuseEnvs/AcousticSearch-v0", "MuseEnvs/RadarBoxOpen-v0")


def pick(modality: str, subtask: str, means: np.ndarray, background: float) -> int:
    """Index of the candidate the rule picks from the per-candidate map means (NaN: not visible, never
    picked); ``background`` is the map's median outside every candidate (the thermal ``room`` reference)."""
    means = np.asarray(means, dtype=np.float64)
    if means.ndim != 1 or not np.isfinite(means).any():
        raise ValueError(f"pick: needs at least one visible candidate, got means {means}")
    kind = subtask.split("_")[0]
    if modality == "thermal":
        if kind == "hot":
            score = means
        elif kind == "cold":
            score = -means
        elif kind == "room":
            score = -np.abs(means - background)
        else:
            raise ValueError(f"pick: unknown thermal subtask {subtask!r}")
    elif modality == "acoustic":
        score = means
    elif modality == "mmwave":
        if kind == "occupied":
            score = means
        elif kind == "empty":
            score = -means
        else:
            raise ValueError(f"pick: unknown radar subtask {subtask!r}")
    else:
        raise ValueError(f"pick: no map rule for modality {modality!r}")
    return int(np.nanargmax(np.where(np.isfinite(means), score, np.nan)))


def candidate_masks(u) -> list[np.ndarray]:
    """(H, W) bool visible pixels of each of the first stage's candidates, in its order (noise-free instance
    masks of the unwrapped env's current state)."""
    from muse_envs.perception import instance_segmenter

    seg = instance_segmenter(u)
    return [seg.mask_of([c]) for c in u.episode.stages[0].candidates]


def readout(env, seed: int) -> dict:
    """One scene: the first stage's candidates, the map means, the rule's pick and whether it is a target."""
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    stage = u.episode.stages[0]
    m = np.asarray(obs[stage.modality], dtype=np.float64)
    masks = candidate_masks(u)
    means = np.array([m[k].mean() if k.any() else np.nan for k in masks])
    background = float(np.median(m[~np.any(masks, axis=0)]))
    k = pick(stage.modality, u.episode.subtask, means, background)
    return {"seed": seed, "subtask": u.episode.subtask, "modality": stage.modality,
            "candidates": len(stage.candidates), "means": means.round(2).tolist(),
            "right": stage.candidates[k] in stage.targets}


def main(argv: list[str] | None = None) -> None:
    import gymnasium as gym

    import muse_envs  # noqa: F401  (registers the IDs gym.make builds)
    from benchmarks.harness import check_ids

    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.sensor_choice", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ids", nargs="+", default=list(BASE_IDS))
    p.add_argument("--seeds", type=int, default=24, help="scenes per ID")
    p.add_argument("--seed-start", type=int, default=50_000, help="first seed (default: the selection seeds)")
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    if a.seeds < 1:
        p.error(f"--seeds must be >= 1, got {a.seeds}")
    print("| ID | subtask | map readout right | chance |\n|---|---|---|---|")
    for env_id in a.ids:
        env = gym.make(env_id, sensors="all", image_size=64)
        rows = [readout(env, s) for s in tqdm(range(a.seed_start, a.seed_start + a.seeds), desc=env_id,
                                              dynamic_ncols=True)]
        env.close()
        by: dict[str, list[dict]] = defaultdict(list)
        for r in rows:
            by[r["subtask"]].append(r)
        for name, rs in [*sorted(by.items()), ("all", rows)]:
            chance = np.mean([1.0 / r["candidates"] for r in rs])
            print(f"| {env_id.split('/')[-1]} | {name} | {sum(r['right'] for r in rs)}/{len(rs)} | "
                  f"{100 * chance:.0f}% |")


if __name__ == "__main__":
    main()
