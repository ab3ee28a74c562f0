"""What would the expert do on a trained policy's own states? DAgger data: the policy's rollouts on training
seeds, labelled by the scripted expert.

    muse-bench dagger --policy runs/musevla --ids MuseEnvs/ThermalPickPlace-v0 ... --episodes 50 \\
        --out data/dagger_r1.h5 [--seed-offset 300000] [--replan-every 0] [--label-slack 0.2] \\
        [--plan-chunk 16] [--workers 2]

Each episode runs the policy (loaded from its checkpoint folder, its own image size) in an env with every
sensor, from seeds K .. K+N-1 (K = --seed-offset, default 300000: disjoint from the demos' 100000.., the
unseen files' 900000.. and every evaluation seed). One scripted expert per episode labels each visited
state with its clean action, its waypoints advancing as the policy's hand reaches them within
--label-slack (the demos' DART tolerance); ``--replan-every N`` re-plans a fresh expert every N steps
instead, which round 1 showed never gets past the first waypoint (``benchmarks.collect.record_episode``
with ``policy``); recording stops once the label is no longer valid
(a drink knocked over, a wrong object committed). Every episode with at least one step is written, in the
demo format (``muse_envs/episodes/demos.py``) with ``dagger``, ``policy``, ``replan_every`` and ``cut`` attributes, so
the file trains like a demo file and can be appended to a copy of the demos for the next round (the
writer refuses a file of another image size or sensor set). Resumable: (ID, seed) pairs already tried
are skipped.

Every labelled state also records the expert's clean plan from it (``--plan-chunk``, default 16 as for
``muse-bench collect``): trained with ``chunk_labels=plan``, every chunk step is what the expert would do from
that state, not the policy's own path (issue 28 item 1); ``--plan-chunk 0`` writes none (a file to append
to a demo file collected without plans).

Printed per ID: episodes, labelled steps, how the episodes ended (cut), and the policy's own task success.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import gymnasium as gym
from tqdm import tqdm

import muse_envs  # noqa: F401  (registers the IDs gym.make builds)
from benchmarks.collect import PLAN_CHUNK, record_episode
from benchmarks.harness import check_ids
from muse_envs.episodes.demos import SENSORS, DemoWriter

DAGGER_SEED_OFFSET = 300_000


_WORKER: dict = {}


def _init_worker(policy_dir: str, threads: int) -> None:
    """A rollout process: one torch thread (one episode per core) and its own copy of the policy."""
    import torch

    import policies

    torch.set_num_threads(threads)
    _WORKER.clear()
    _WORKER["policy"] = policies.load(policy_dir)
    _WORKER["envs"] = {}


def _dagger_job(job: tuple) -> tuple[str, int, dict, dict, float]:
    """One labelled rollout in a worker (its envs cached per ID): (ID, seed, steps, attrs, seconds)."""
    env_id, seed, size, max_steps, replan_every, label_slack, plan_chunk = job
    envs = _WORKER["envs"]
    if env_id not in envs:
        envs[env_id] = gym.make(env_id, sensors="all", image_size=size)
    t0 = time.perf_counter()
    steps, attrs = record_episode(envs[env_id], seed, max_steps=max_steps, policy=_WORKER["policy"],
                                  replan_every=replan_every, label_slack=label_slack, plan_chunk=plan_chunk)
    return env_id, seed, steps, attrs, time.perf_counter() - t0


def collect_dagger(policy_dir: str | Path, ids: list[str], episodes: int, out: str | Path,
                   seed_offset: int = DAGGER_SEED_OFFSET, replan_every: int = 0, max_steps: int | None = None,
                   progress: bool = True, label_slack: float = 0.2, plan_chunk: int = PLAN_CHUNK,
                   workers: int = 1) -> dict[str, dict]:
    """Roll out the policy in ``policy_dir`` on seeds ``seed_offset ..`` of each ID and write the
    expert-labelled steps to ``out``; returns per ID: episodes, steps, cuts (Counter), policy successes.

    ``plan_chunk`` C > 0 (default: the small preset's chunk, as ``muse-bench collect``): every labelled state
    also carries the expert's clean plan of C steps from it (``expert_plan``), so the file trains with
    ``chunk_labels="plan"`` (labels that follow the expert, not the policy's own path) and can be appended to
    demos collected with the same ``--plan-chunk`` (the writer refuses another). ``workers`` > 1 rolls out in
    that many spawned processes, each with its own copy of the policy and one torch thread, while this
    process alone writes the file; a kill loses only the episodes in flight."""
    import policies

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    policy = policies.load(policy_dir)  # also checks the folder before any worker starts
    size = int(getattr(getattr(policy, "cfg", None), "image_size", 64))
    summary: dict[str, dict] = {}
    pool = None
    try:
        with DemoWriter(out, size, SENSORS, plan_chunk=plan_chunk) as w:
            for env_id in ids:
                todo = [s for s in range(seed_offset, seed_offset + episodes) if (env_id, s) not in w.attempted]
                run = {"episodes": 0, "steps": 0, "cuts": Counter(), "policy_success": 0, "wall_s": 0.0}
                t0 = time.perf_counter()
                jobs = [(env_id, s, size, max_steps, replan_every, label_slack, plan_chunk) for s in todo]
                if workers > 1 and len(jobs) > 1:
                    if pool is None:
                        import multiprocessing as mp

                        pool = mp.get_context("spawn").Pool(workers, _init_worker, (str(policy_dir), 1))
                    results = pool.imap_unordered(_dagger_job, jobs)
                else:
                    _WORKER.update(policy=policy, envs=_WORKER.get("envs", {}))
                    results = map(_dagger_job, jobs)
                for _, seed, steps, attrs, _ in tqdm(results, total=len(jobs), desc=f"dagger {env_id}",
                                                     disable=not progress, dynamic_ncols=True):
                    if attrs["steps"] > 0:
                        w.write_episode(steps, attrs)
                    w.record_attempt(env_id, seed, attrs["steps"] > 0, attrs["steps"])
                    run["episodes"] += 1
                    run["steps"] += attrs["steps"]
                    run["cuts"][attrs["cut"]] += 1
                    run["policy_success"] += int(attrs["task_success"])
                run["wall_s"] = time.perf_counter() - t0
                summary[env_id] = run
    finally:
        if pool is not None:
            pool.terminate()
        for env in _WORKER.pop("envs", {}).values():
            env.close()
        _WORKER.clear()
    return summary


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench dagger", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True, type=Path, help="checkpoint folder of the policy to roll out")
    p.add_argument("--ids", nargs="+", required=True, help="env IDs")
    p.add_argument("--episodes", type=int, default=50, help="seeds per ID (default 50)")
    p.add_argument("--out", required=True, type=Path, help="demo file to write (appended if it exists)")
    p.add_argument("--seed-offset", type=int, default=DAGGER_SEED_OFFSET)
    p.add_argument("--replan-every", type=int, default=0,
                   help="steps between fresh experts (default 0: one labelling expert per episode)")
    p.add_argument("--label-slack", type=float, default=0.2,
                   help="the labelling expert's waypoint tolerance in action-noise units (default 0.2, the "
                        "demos' DART noise)")
    p.add_argument("--max-steps", type=int, default=None, help="step limit (default: the env's)")
    p.add_argument("--plan-chunk", type=int, default=PLAN_CHUNK,
                   help="steps of the expert's clean plan recorded from every labelled state (expert_plan: the "
                        f"chunk labels of chunk_labels=plan; default {PLAN_CHUNK}, as muse-bench collect; 0: none)")
    p.add_argument("--workers", type=int, default=1, help="rollout processes (default 1)")
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    if not a.policy.is_dir():
        p.error(f"--policy {a.policy}: no such checkpoint folder")
    for name, v in (("episodes", a.episodes), ("max-steps", a.max_steps)):
        if v is not None and v < 1:
            p.error(f"--{name} must be >= 1, got {v}")
    if a.replan_every < 0 or a.label_slack < 0 or a.plan_chunk < 0:
        p.error(f"--replan-every, --label-slack and --plan-chunk must be >= 0, got {a.replan_every}, "
                f"{a.label_slack} and {a.plan_chunk}")
    if a.workers < 1:
        p.error(f"--workers must be >= 1, got {a.workers}")
    if a.seed_offset < 100_000:
        p.error(f"--seed-offset {a.seed_offset}: DAgger seeds are training seeds; keep them >= 100000 (evaluation "
                "seeds start at 0)")
    if a.out.is_dir():
        p.error(f"--out {a.out}: is a directory, expected a demo file")
    try:
        summary = collect_dagger(a.policy, a.ids, a.episodes, a.out, a.seed_offset, a.replan_every, a.max_steps,
                                 label_slack=a.label_slack, plan_chunk=a.plan_chunk, workers=a.workers)
    except (ValueError, OSError) as e:  # a corrupt checkpoint or demo file, a file of another layout
        p.error(str(e))
    print(f"{'env id':34s} {'episodes':>8s} {'steps':>7s} {'policy ok':>9s}  cuts")
    for env_id, r in summary.items():
        cuts = ", ".join(f"{k} {v}" for k, v in sorted(r["cuts"].items()))
        print(f"{env_id:34s} {r['episodes']:8d} {r['steps']:7d} {r['policy_success']:9d}  {cuts}")


if __name__ == "__main__":
    main()
