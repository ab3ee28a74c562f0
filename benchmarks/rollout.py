"""One episode of any policy in any MuseEnvs env, as one JSON-ready record.

    rec = run_episode(env, policy, seed)

The policy sees what the interface allows (``policies.base``): the observation dict and the env's sensor
tools, handed over at reset; the record takes the scorer's verdicts from the final ``info`` (the policy
never does). Sensor and segmenter invocations are read off ``tools.counts``.

``python -m benchmarks.rollout --checkpoint runs/musevla_rgb --ids MuseEnvs/PickPlace-v0 --seeds 0-19``
prints held-out success of a checkpoint (evaluation seeds start at 0; demos are collected from 100000).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm


def run_episode(env: gym.Env, policy, seed: int, max_steps: int | None = None, frames: list | None = None,
                frame_fn=None) -> dict:
    """Run ``policy`` for one episode of ``env`` from ``seed``; returns the episode record.

    ``frames``: a list that receives one picture per step, ``frame_fn(obs)`` when given, else the RGB frame."""
    from policies.base import check_action
    from policies.labels import stage_labels

    obs, info = env.reset(seed=seed)
    tools = env.unwrapped.tools
    before = dict(tools.counts)
    policy.reset(obs["instruction"], tools)
    limit = max_steps or (env.spec.max_episode_steps if env.spec and env.spec.max_episode_steps else 400)
    t0 = time.perf_counter()
    steps = 0
    truth: list[tuple[str, str]] = []  # the current stage's true (token, description) at each planned chunk
    planned = 0
    for steps in range(1, limit + 1):
        action = check_action(policy.act(obs), policy)
        chunks = policy.stats.get("chunks") if hasattr(policy, "last_plan") else None
        if chunks is not None and chunks > planned:  # the policy planned on this observation
            u = env.unwrapped
            truth.append(stage_labels(u.episode, min(u.scorer.stage, len(u.episode.stages) - 1)))
            planned = chunks
        obs, reward, term, trunc, info = env.step(action)
        if frames is not None:
            frames.append(frame_fn(obs) if frame_fn is not None else obs["rgb"])
        if term or trunc:
            break
    counts = {k: v - before.get(k, 0) for k, v in tools.counts.items()}
    stats = policy.stats
    return {"env_id": env.spec.id if env.spec else type(env.unwrapped.task).__name__, "seed": int(seed),
            "subtask": info["subtask"], "instruction": info["instruction"],
            "sensing_success": bool(info["sensing_success"]), "manipulation_success": bool(info["manipulation_success"]),
            "task_success": bool(info["task_success"]), "score": float(info["score"]),
            "stage_results": info["stage_results"], "steps": steps, "tool_counts": counts,
            "true_tokens": [t for t, _ in truth], "true_descriptions": [d for _, d in truth],
            "policy_stats": {k: v for k, v in stats.items() if k != "plan_ms"},
            "plan_ms_median": float(np.median(stats["plan_ms"])) if stats.get("plan_ms") else None,
            "wall_s": round(time.perf_counter() - t0, 3)}


def parse_seeds(text: str) -> list[int]:
    """'0-19' or '0,3,5' or '0-4,10' -> seeds."""
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


def main(argv: list[str] | None = None) -> None:
    import muse_envs
    import policies

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, type=Path)
    p.add_argument("--ids", nargs="*", default=["MuseEnvs/PickPlace-v0"])
    p.add_argument("--seeds", default="0-19", type=parse_seeds)
    p.add_argument("--out", type=Path, default=None, help="append one JSON line per episode")
    p.add_argument("--video", type=Path, default=None, help="write the first episode's RGB frames as mp4")
    a = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    policy = policies.load(a.checkpoint)
    size = policy.cfg.image_size
    for env_id in a.ids:
        if env_id not in muse_envs.ENV_IDS:
            p.error(f"unknown env ID {env_id}")
        env = gym.make(env_id, image_size=size)
        recs = []
        bar = tqdm(a.seeds, desc=env_id, dynamic_ncols=True)
        for i, seed in enumerate(bar):
            frames = [] if (a.video is not None and i == 0) else None
            rec = run_episode(env, policy, seed, frames=frames)
            rec["policy"] = getattr(policy, "variant", policy.name)
            recs.append(rec)
            bar.set_postfix(success=f"{np.mean([r['task_success'] for r in recs]):.0%}")
            if a.out is not None:
                a.out.parent.mkdir(parents=True, exist_ok=True)
                with a.out.open("a") as f:
                    f.write(json.dumps(rec) + "\n")
            if frames:
                import imageio

                a.video.parent.mkdir(parents=True, exist_ok=True)
                big = [np.kron(f, np.ones((4, 4, 1), dtype=np.uint8)) for f in frames]
                imageio.mimsave(a.video, big, fps=20)
        env.close()
        n = len(recs)
        print(f"{env_id}: task {sum(r['task_success'] for r in recs)}/{n}, sensing "
              f"{sum(r['sensing_success'] for r in recs)}/{n}, manipulation {sum(r['manipulation_success'] for r in recs)}/{n}; "
              f"median plan {np.median([r['plan_ms_median'] or 0 for r in recs]):.1f} ms")


if __name__ == "__main__":
    main()
