"""Where does a policy fail: reaching, grasping, choosing or carrying? Every rollout of a checkpoint sorted
into one outcome from the physical state along it (issue 28 item 6).

    python -m benchmarks.studies.failures --policy assets/checkpoints/musevla --ids MuseEnvs/ThermalPickPlace-v0 \\
        --seeds 24 --seed-start 50000 [--videos videos/failures] [--out runs/failures.jsonl]
    python -m benchmarks.studies.failures --table runs/failures.jsonl     # the table from the lines

The policy acts as in the harness (it sees the observation and the tools only); this study alone reads the
env to watch it. Per episode, for the first stage whose targets are picked up (a pick-and-place stage):

- ``success``: the task is done;
- ``wrong choice``: the first object it committed to (lifted 3 cm: the scorer's rule) is not a target;
- ``not placed``: the target was committed to but did not end in the basket;
- ``toppled``: before any commitment, a standing drink was knocked over (its axis 45 deg off upright);
- ``grasp``: the hand's grasp point came within ``REACH_M`` of a candidate (the target or another) and
  nothing was lifted;
- ``reach``: the grasp point never came within ``REACH_M`` of any candidate.

Beside it: the candidate the hand first came within ``REACH_M`` of (``first_reached``: whether the hand
went to the right one, lift or not), the nearest the grasp point came to the target and to the nearest
other candidate, and whether the fingers were closing there (mean flexion of the four fingers' joints
over ``CLOSING_RAD``). Distances are from the pinch point (the mean of the thumb, index and middle
fingertips) to the object's grasp point (its body origin raised by its grasp hint's height). The table counts outcomes per ID; with ``--videos`` the first
``--video-count`` episodes of each outcome are written (the frame, the sensor image the policy saw).

With ``--out`` every episode's line is appended as soon as it ends, so a run stopped early keeps what it
classified, and a rerun with the same ``--out`` and ``--policy`` rolls out only the seeds not yet there (a
file written for another checkpoint is refused by name).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

REACH_M = 0.04  # the grasp point this near an object's grasp point: the hand is at it
CLOSING_RAD = 0.9  # mean flexion of index..pinky joints: OPEN is about 0.22, CLOSED about 1.65
OUTCOMES = ("success", "wrong choice", "not placed", "toppled", "grasp", "reach")


def _grasp_point(u, inst: str) -> np.ndarray:
    spec = u.scene.slots[inst]
    p = u.data.xpos[u.scene.instance_body[inst]].copy()
    p[2] += spec.grasp.height if spec.grasp is not None else 0.5 * spec.size[2]
    return p


def classify(u, info: dict, trace: dict) -> str:
    """The outcome (module docstring) of a finished episode from its final ``info`` and the ``trace``."""
    if info["task_success"]:
        return "success"
    k = trace["stage"]
    res = info["stage_results"][k] if k < len(info["stage_results"]) else {}
    committed = res.get("committed")
    if committed is not None:
        return "not placed" if committed in u.episode.stages[k].targets else "wrong choice"
    if trace["toppled"]:
        return "toppled"
    return "grasp" if trace["first_reached"] is not None else "reach"


def run(env, policy, seed: int, frames: list | None = None, frame_fn=None) -> dict:
    """One rollout (as ``benchmarks.rollout.run_episode`` runs it) with the trace ``classify`` reads."""
    from benchmarks.collect import TOPPLE_DEG, _upright
    from policies.base import check_action

    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    policy.reset(obs["instruction"], u.tools)
    stage = next((i for i, st in enumerate(u.episode.stages) if st.name == "pick_place"), 0)
    targets = list(u.episode.stages[stage].targets)
    cands = list(u.episode.stages[stage].candidates) or targets
    upright = _upright(u)
    cos_topple = np.cos(np.radians(TOPPLE_DEG))
    near = {c: np.inf for c in cands}
    trace = {"stage": stage, "first_reached": None, "toppled": False, "closing_near_target": False}
    limit = env.spec.max_episode_steps if env.spec and env.spec.max_episode_steps else 400
    finger_rows = slice(4, 12)  # index .. pinky joints in FINGER_JOINTS order
    for _ in range(limit):
        obs, _, term, trunc, info = env.step(check_action(policy.act(obs), policy))
        if frames is not None:
            frames.append(frame_fn(obs) if frame_fn is not None else obs["rgb"])
        if info["stage"] == stage and info["stage_results"][stage].get("committed") is None:
            g = u.data.site_xpos[u.hand.tip_sites[:3]].mean(0)  # thumb, index and middle tips: the pinch
            closing = float(u.hand.finger_qpos(u.data)[finger_rows].mean()) > CLOSING_RAD
            for c in cands:
                d = float(np.linalg.norm(g - _grasp_point(u, c)))
                near[c] = min(near[c], d)
                if d < REACH_M:
                    if trace["first_reached"] is None:
                        trace["first_reached"] = c
                    if closing and c in targets:
                        trace["closing_near_target"] = True
            for inst, z0 in upright.items():
                z = u.data.xmat[u.scene.instance_body[inst]].reshape(3, 3)[:, 2]
                if float(z @ z0) < cos_topple:
                    trace["toppled"] = True
        if term or trunc:
            break
    others = [near[c] for c in cands if c not in targets]
    out = {"env_id": env.spec.id, "seed": int(seed), "subtask": info["subtask"], "instruction": info["instruction"],
           "outcome": classify(u, info, trace), "task_success": bool(info["task_success"]),
           "first_reached": trace["first_reached"],
           "first_reached_target": None if trace["first_reached"] is None else trace["first_reached"] in targets,
           "nearest_target_cm": round(100 * min(near[t] for t in targets if t in near), 2),
           "nearest_other_cm": round(100 * min(others), 2) if others else None,
           "closing_near_target": trace["closing_near_target"], "toppled": trace["toppled"],
           "stage_results": info["stage_results"]}
    return out


def table(rows: list[dict]) -> str:
    ids = list(dict.fromkeys(r["env_id"] for r in rows))
    lines = ["| ID | n | " + " | ".join(OUTCOMES) + " | went first to the target |",
             "|---|---:|" + "---:|" * len(OUTCOMES) + "---:|"]
    for i in ids:
        rs = [r for r in rows if r["env_id"] == i]
        went = [r["first_reached_target"] for r in rs if r["first_reached_target"] is not None]
        lines.append(f"| {i.split('/')[-1]} | {len(rs)} | " +
                     " | ".join(str(sum(r["outcome"] == o for r in rs)) for o in OUTCOMES) +
                     f" | {sum(went)}/{len(went)} |")
    return "\n".join(lines)


def read_lines(path: Path, resume: bool = False) -> list[dict]:
    """The episode lines of an ``--out`` file (or its ``.gz`` copy), read as the harness reads its results
    (``benchmarks.records.load_records``: a last line cut short by a crash is the episode that did not
    finish, any other bad line refuses the file by its number); a line without the outcome is refused."""
    from benchmarks.records import load_records

    rows = load_records(path, resume=resume)
    for n, r in enumerate(rows, 1):
        if not {"env_id", "seed", "outcome"} <= r.keys():
            raise ValueError(f"{path}: record {n} is not a failures line (needs env_id, seed, outcome)")
    return rows


def _resume(path: Path | None, policy: str, sha256: str | None) -> list[dict]:
    """The lines already in ``path`` (none if there is no file); lines of another policy, or of this folder
    before it held the checkpoint it holds now (the harness's rule: its config's sha256), are refused."""
    rows = read_lines(path, resume=True) if path is not None else []
    other = sorted({f"{r.get('policy')} (sha256 {str(r.get('checkpoint_sha256'))[:12]})" for r in rows
                    if (r.get("policy"), r.get("checkpoint_sha256")) != (policy, sha256)})
    if other:
        raise ValueError(f"{path} holds episodes of {', '.join(other)}, not {policy} (sha256 {str(sha256)[:12]}): "
                         "name another --out")
    return rows


def main(argv: list[str] | None = None) -> None:
    import gymnasium as gym

    import muse_envs  # noqa: F401
    from benchmarks.harness import _worker_setup, build_policy, parse_policy, video_frame

    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.failures", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", help="a checkpoint folder (or expert / expert-random / random)")
    p.add_argument("--table", type=Path, default=None, help="only print the table of this --out file")
    p.add_argument("--ids", nargs="+", default=["MuseEnvs/ThermalPickPlace-v0"])
    p.add_argument("--seeds", type=int, default=24)
    p.add_argument("--seed-start", type=int, default=50000, help="first seed (default: selection seeds)")
    p.add_argument("--videos", type=Path, default=None, help="write the first episodes of each outcome here")
    p.add_argument("--video-count", type=int, default=2)
    p.add_argument("--out", type=Path, default=None, help="one JSON line per episode")
    a = p.parse_args(argv)
    if a.table is not None:
        if not a.table.is_file():
            p.error(f"--table {a.table}: no such file")
        try:
            print(table(read_lines(a.table)))
        except ValueError as e:
            p.error(str(e))
        return
    if not a.policy:
        p.error("--policy is required (or --table FILE)")
    if a.seeds < 1 or a.seed_start < 0 or a.seed_start + a.seeds > 100_000:
        p.error("--seeds >= 1 and seeds below 100000 (the demos' seeds)")
    try:
        spec = parse_policy(a.policy)
    except ValueError as e:
        p.error(str(e))
    _worker_setup()  # as a harness worker: one torch thread (more only fight a training beside it)
    try:
        done = _resume(a.out, a.policy, spec.sha256)
    except ValueError as e:
        p.error(str(e))
    have = {(r["env_id"], int(r["seed"])) for r in done}
    rows = [r for r in done if r["env_id"] in a.ids and a.seed_start <= int(r["seed"]) < a.seed_start + a.seeds]
    shown = {}
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
    for env_id in a.ids:
        todo = [s for s in range(a.seed_start, a.seed_start + a.seeds) if (env_id, s) not in have]
        if not todo:
            continue
        # the harness's env: no sensor rendered into the observation (the policy reads its tools on demand);
        # sensors="all" rendered every sensor at every step for images nobody read
        env = gym.make(env_id, image_size=spec.image_size)
        policy = build_policy(spec, env, env_id)
        for seed in todo:
            policy.reseed(seed)
            frames = [] if a.videos is not None else None
            r = run(env, policy, seed, frames, (lambda o: video_frame(o, policy)) if frames is not None else None)
            r["policy"], r["checkpoint_sha256"] = a.policy, spec.sha256
            rows.append(r)
            if a.out is not None:
                with open(a.out, "a") as f:
                    f.write(json.dumps(r) + "\n")
            print(json.dumps({k: r[k] for k in ("env_id", "seed", "outcome", "first_reached_target",
                                                 "nearest_target_cm", "nearest_other_cm")}), flush=True)
            key = (env_id, r["outcome"])
            if frames and shown.get(key, 0) < a.video_count:
                import imageio

                a.videos.mkdir(parents=True, exist_ok=True)
                name = f"{env_id.split('/')[-1]}__{r['outcome'].replace(' ', '_')}__seed{seed}.mp4"
                imageio.mimsave(a.videos / name, frames, fps=20)
                shown[key] = shown.get(key, 0) + 1
        env.close()
    print(table(rows))


if __name__ == "__main__":
    main()
