"""Scripted-expert success rates per env ID from real rollouts.

    python -m benchmarks.experts --episodes 50 [--ids MuseEnvs/ThermalPickPlace-v0 ...] [--out runs/experts.jsonl]

Prints sensing / manipulation / task success per ID, then task successes per sub-task (which drink,
covering, box item or temperature the seed drew). With --out, one JSON line per episode is appended
and episodes already in the file are skipped, so an interrupted run resumes without repeating trials.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
from tqdm import tqdm

import muse_envs
from muse_envs.experts.scripted import ScriptedExpert, rollout


def _load(path: Path | None) -> list[dict]:
    """Episodes already in the results file. A final line cut short by a crash mid-write is the trial
    that did not finish: it is dropped (and the file truncated before it) so the trial runs again."""
    if path is None or not path.exists():
        return []
    lines = path.read_text().splitlines(keepends=True)
    recs: list[dict] = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            recs.append(json.loads(line))
        except json.JSONDecodeError:
            if i == len(lines) - 1 and not line.endswith("\n"):
                path.write_text("".join(lines[:i]))
                break
            raise ValueError(f"{path}:{i + 1}: not a JSON record; refusing to resume from a corrupt file")
    return recs


def run(ids: list[str], episodes: int, out: Path | None, noise: float = 0.0) -> dict[str, dict]:
    records: dict[str, list[dict]] = {i: [] for i in ids}
    for rec in _load(out):
        if rec["env_id"] in records and rec["seed"] < episodes:
            records[rec["env_id"]].append(rec)
    done = {(r["env_id"], r["seed"]) for recs in records.values() for r in recs}
    for env_id in ids:
        env = gym.make(env_id)
        expert = ScriptedExpert(env, noise=noise)
        for seed in tqdm(range(episodes), desc=env_id, leave=False):
            if (env_id, seed) in done:
                continue
            info = rollout(env, expert, seed)
            rec = {"env_id": env_id, "seed": seed, "subtask": info["subtask"],
                   "sensing_success": info["sensing_success"], "manipulation_success": info["manipulation_success"],
                   "task_success": info["task_success"], "steps": env.unwrapped.elapsed_steps,
                   "stage_results": info["stage_results"]}
            records[env_id].append(rec)
            if out is not None:
                out.parent.mkdir(parents=True, exist_ok=True)
                with out.open("a") as f:
                    f.write(json.dumps(rec) + "\n")
        env.close()
    summary = {}
    for env_id, recs in records.items():
        n = max(len(recs), 1)
        summary[env_id] = {k: sum(r[k] for r in recs) / n for k in
                           ("sensing_success", "manipulation_success", "task_success")} | {"n": len(recs)}
        by_sub: dict[str, list[int]] = {}
        for r in recs:
            by_sub.setdefault(r["subtask"], [0, 0])
            by_sub[r["subtask"]][0] += bool(r["task_success"])
            by_sub[r["subtask"]][1] += 1
        summary[env_id]["by_subtask"] = dict(sorted(by_sub.items()))
    return summary


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--ids", nargs="*", default=list(muse_envs.ENV_IDS))
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--noise", type=float, default=0.0)
    a = p.parse_args(argv)
    unknown = [i for i in a.ids if i not in muse_envs.ENV_IDS]
    if unknown:
        p.error(f"unknown env IDs {unknown}; known: {list(muse_envs.ENV_IDS)}")
    summary = run(a.ids, a.episodes, a.out, a.noise)
    print(f"{'env id':34s} {'n':>4s} {'sensing':>8s} {'manip':>8s} {'task':>8s}")
    for env_id, s in summary.items():
        print(f"{env_id:34s} {s['n']:4d} {s['sensing_success']:8.1%} {s['manipulation_success']:8.1%} "
              f"{s['task_success']:8.1%}")
    print("task successes per sub-task:")
    for env_id, s in summary.items():
        print(f"  {env_id:32s} " + ", ".join(f"{k} {w}/{n}" for k, (w, n) in s["by_subtask"].items()))


if __name__ == "__main__":
    main()
