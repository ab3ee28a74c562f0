"""How often does the scripted expert (every table's ceiling) complete each task? Its success per env ID from
real rollouts, through the benchmark harness.

    python -m benchmarks.studies.experts --episodes 50 [--ids MuseEnvs/ThermalPickPlace-v0 ...] [--out runs/experts.jsonl]

The ``expert`` row of ``benchmarks.harness`` (seeds 0..N-1 of every ID, the same episode lines, resumable
the same way) summarised per ID, then task successes per sub-task (which drink, covering, box item or
temperature the seed drew).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import muse_envs
from benchmarks.harness import check_ids, evaluate, load_records, parse_policy, plan_trials

_load = load_records  # the resumable reader, kept under its old name


def run(ids: list[str], episodes: int, out: Path | None, workers: int = 1) -> dict[str, dict]:
    recs = evaluate(plan_trials([parse_policy("expert")], ids, episodes), out, workers=workers)
    summary: dict[str, dict] = {}
    for env_id in ids:
        rs = [r for r in recs if r["env_id"] == env_id]
        n = max(len(rs), 1)
        summary[env_id] = {k: sum(r[k] for r in rs) / n for k in
                           ("sensing_success", "manipulation_success", "task_success")} | {"n": len(rs)}
        by_sub: dict[str, list[int]] = {}
        for r in rs:
            by_sub.setdefault(r["subtask"], [0, 0])
            by_sub[r["subtask"]][0] += bool(r["task_success"])
            by_sub[r["subtask"]][1] += 1
        summary[env_id]["by_subtask"] = dict(sorted(by_sub.items()))
    return summary


def main(argv: list[str] | None = None) -> None:
    from benchmarks.harness import check_out

    p = argparse.ArgumentParser(prog="muse-bench experts", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--ids", nargs="*", default=list(muse_envs.ENV_IDS))
    p.add_argument("--out", type=Path, default=None, help="episode lines (resumable JSONL); default: not kept")
    p.add_argument("--workers", type=int, default=1)
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    if a.episodes < 1 or a.workers < 1:
        p.error(f"--episodes and --workers must be >= 1, got {a.episodes} and {a.workers}")
    check_out(p, a.out)
    try:
        summary = run(a.ids, a.episodes, a.out, a.workers)
    except (ValueError, OSError) as e:  # a corrupt results file, or one it cannot write
        p.error(str(e))
    print(f"{'env id':34s} {'n':>4s} {'sensing':>8s} {'manip':>8s} {'task':>8s}")
    for env_id, s in summary.items():
        print(f"{env_id:34s} {s['n']:4d} {s['sensing_success']:8.1%} {s['manipulation_success']:8.1%} "
              f"{s['task_success']:8.1%}")
    print("task successes per sub-task:")
    for env_id, s in summary.items():
        print(f"  {env_id:32s} " + ", ".join(f"{k} {w}/{n}" for k, (w, n) in s["by_subtask"].items()))


if __name__ == "__main__":
    main()
