"""How far is a checkpoint's planned chunk from the expert's, offline? The action error of a MuseVLA
checkpoint on demonstration files against the expert's clean targets and the "hold still" baseline (issue 18).

    python -m benchmarks.studies.offline_error --policy assets/checkpoints/musevla-rgb --data data/pp_train.h5 data/pp_unseen.h5

For every ``--every``-th step of ``--episodes`` episodes of each file (evenly spread over the file), the
policy plans one chunk exactly as it does at inference (:meth:`MuseVLAPolicy._plan`: the same state input,
proprio + the commanded wrist pose, which here is the file's ``wrist_target`` at that step; the same sensor
image path, ``tools.read`` / ``tools.grounded_image``, served from the file's heatmaps and the stored mask
of the step's description, the composition ``muse_envs.perception.grounded_image`` makes live; the same
sampler, reseeded per sample). Rows that generate a token or description are fed the file's TRUE labels
(``--grounding true``, the default: what issue 18 measured, so the figure is the action expert's error,
not pass 1's); ``--grounding generated`` lets the model generate them, and a description other than the
file's then falls back to the RGB frame (the file has no segmenter for other text).

Per file, one line: the mean over samples of

- wrist position error (cm, Euclidean) at chunk step 0 and at step ``exec_steps - 1`` (the last executed
  before the next plan), against the absolute clean target of that row (``wrist_target`` + the clean
  action, clipped to the joint ranges: the training label, ``train.absolute_targets``; rows past the
  episode's end repeat its last one, as the labels do);
- the same for "hold still": repeating the commanded pose at planning time;
- wrist yaw error (degrees) at the same two steps, policy and hold;
- finger error (mean absolute, action units in [-1, 1]) at the same two steps; its "hold" is the current
  finger joint pose mapped to action units (``hand.finger_actions``), the nearest policy-visible analogue;
- what kind of wrist error it is, at the same two steps (issue 18: is the closed loop's failure a lag, a
  bias, or scatter?):
  - ``wrist_gain``: the share of the expert's motion the plan makes, dot(plan - cmd, target - cmd) /
    |target - cmd|^2, averaged over the samples where the expert moves at least ``MIN_MOTION_CM`` (1 is the
    right pace, below 1 the plan lags, 0 is holding still);
  - ``wrist_cross_cm``: the error's part across the expert's motion on those samples (cm, mean length);
  - ``wrist_bias_cm``: the length of the mean signed error vector over all samples, world frame (against
    the mean error length ``wrist_cm``: near it, one systematic offset; near 0, scatter);
- ``finger_moving``: the finger error on the samples whose target fingers change over the chunk by at
  least ``FINGER_MOVING`` (mean absolute, action units): closing on an object or releasing it, where a
  wrong finger value drops or knocks the object; ``moving_samples`` counts them.

Compare a training-seed file with an unseen-seed one (``muse-bench collect --seed-offset 900000``) to tell
under-fitting (both bad) from over-fitting (unseen worse).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

STEP_NAMES = ("step0", "step_last")
MIN_MOTION_CM = 0.5  # below it the expert's motion has no direction worth projecting on (noise-level moves)
FINGER_MOVING = 0.1  # action units: a grasp closes the fingers by about 1 over a chunk, a held pose by 0


class FileTools:
    """The sensor tools of one recorded step: heatmaps from the file, the description's stored mask."""

    def __init__(self, rgb: np.ndarray, heat: dict[str, np.ndarray], mask: np.ndarray | None,
                 description: str):
        self.rgb, self.heat, self.mask, self.description = rgb, heat, mask, description
        self.calls = 0

    def read(self, sensor: str) -> np.ndarray:
        self.calls += 1
        return self.heat[sensor].astype(np.float32)

    def grounded_image(self, sensor: str, description: str) -> np.ndarray:
        from muse_envs.perception import grounded_image
        from muse_envs.sensors.colormap import colorize

        if description != self.description or self.mask is None:
            raise ValueError(f"the file holds the mask of {self.description!r} only, not of {description!r}")
        self.calls += 1
        return grounded_image(self.rgb, self.mask, colorize(sensor, self.read(sensor)))


def _hand_ranges() -> np.ndarray:
    import gymnasium as gym

    import muse_envs  # noqa: F401

    env = gym.make("MuseEnvs/PickPlace-v0", image_size=16)
    r = env.unwrapped.hand.ranges.copy()
    env.close()
    return r


def pick_episodes(n_file: int, n: int) -> list[int]:
    """``n`` episode indices spread evenly over a file of ``n_file`` (all of them when n >= n_file)."""
    if n >= n_file:
        return list(range(n_file))
    return sorted(set(np.linspace(0, n_file - 1, n).round().astype(int).tolist()))


ABLATIONS = ("velocity", "command", "images")


def offline_error(policy, data_path: str | Path, episodes: int = 8, every: int = 4, grounding: str = "true",
                  seed: int = 0, ablate: tuple[str, ...] = ()) -> dict[str, Any]:
    """The figures of one file (see the module docstring) as a dict, plus ``per_sample`` arrays.

    ``ablate`` takes inputs away from the planner (the targets and the conversion of its relative wrist
    offsets stay the true ones), to see what its fit reads (issue 28 item 3):
    - "velocity": the 18 joint velocities of the state set to their training mean (the model's
      ``state_mean``): the motion the hand is making now, from which the last action can be read;
    - "command": the commanded wrist pose in the state replaced by the measured one: the servo lag
      (commanded minus measured), which also tells the last action;
    - "images": the RGB frame, heatmaps and mask of another sample of the same file (drawn with ``seed``):
      a planner that ignores the scene loses nothing by it."""
    import functools

    from muse_envs.episodes.demos import EXPERT_PLAN, DemoDataset
    from muse_envs.episodes.labels import SENSOR_TOKENS
    from policies.musevla.config import SENSORS
    from policies.musevla.policy import given_grounding
    from policies.musevla.train import absolute_targets

    if grounding not in ("true", "generated"):
        raise ValueError(f"grounding must be 'true' or 'generated', got {grounding!r}")
    if every < 1 or episodes < 1:
        raise ValueError(f"episodes and every must be >= 1, got {episodes} and {every}")
    bad = [x for x in ablate if x not in ABLATIONS]
    if bad:
        raise ValueError(f"unknown ablations {bad}; choose from {ABLATIONS}")
    cfg = policy.cfg
    ranges = _hand_ranges()
    lo, hi = ranges[:6, 0], ranges[:6, 1]
    f_lo, f_hi = ranges[6:, 0], ranges[6:, 1]
    last = cfg.exec_steps - 1
    rec: dict[str, list] = {k: [] for k in ("wrist_cm", "hold_wrist_cm", "yaw_deg", "hold_yaw_deg", "finger",
                                            "hold_finger", "err_vec", "motion_vec", "moving")}
    with DemoDataset(data_path, chunk=cfg.chunk) as ds:
        if ds.image_size != (cfg.image_size, cfg.image_size):
            raise ValueError(f"{data_path}: demos are {ds.image_size} px, the policy takes {cfg.image_size}")
        # The targets: the expert's clean plan from each state where the file has it, else the commanded
        # path as executed (older files: only step 0 then compares the policy with the expert).
        labels = "plan" if ds.plan_chunk > last else "path"
        keys = ["rgb", "proprio", "token", "description", "mask", "wrist_target", "expert_action"]
        if labels == "plan":
            keys.append(EXPERT_PLAN)
        if cfg.sensor_input != "none":
            keys += list(SENSORS)
        eps = pick_episodes(len(ds.episodes), episodes)
        scene_keys = ["rgb", "mask", *(s for s in SENSORS if s in keys)]
        donors = _scene_donors(ds, eps, scene_keys, seed) if "images" in ablate else None
        vel_mean = policy.model.state_mean[18:36].cpu().numpy().astype(np.float32)
        k = 0
        for e in eps:
            meta = ds.episodes[e]
            a = ds.read_episode(e, keys)
            T = meta.steps
            target = absolute_targets(a["wrist_target"], a["expert_action"], lo, hi).astype(np.float64)
            for t in range(0, T, every):
                token, desc = SENSOR_TOKENS[int(a["token"][t])], str(a["description"][t])
                scene = {n: a[n][t] for n in scene_keys} if donors is None else donors[k % len(donors)]
                heat = {s: scene[s] for s in SENSORS if s in scene}
                tools = FileTools(scene["rgb"], heat, scene["mask"], desc)
                policy.reset(meta.instruction, tools)
                cmd = a["wrist_target"][t].astype(np.float64).copy()
                proprio = a["proprio"][t].copy()
                if "velocity" in ablate:
                    proprio[18:36] = vel_mean
                shown = cmd.copy()
                if "command" in ablate:
                    shown = proprio[:6].astype(np.float64)  # the measured wrist pose
                policy.wrist_cmd = shown.copy()
                if grounding == "true":
                    policy._grounding = functools.partial(given_grounding, policy, token=token, desc=desc)
                try:
                    policy.reseed(seed + k)
                    policy._plan({"rgb": scene["rgb"], "proprio": proprio, "instruction": meta.instruction})
                finally:
                    policy.__dict__.pop("_grounding", None)
                plan = np.stack(policy.queue)  # (exec_steps, 18) absolute targets, as act() would execute
                if cfg.wrist_targets == "relative":  # offsets taken from the true commanded pose
                    plan[:, :6] += cmd - shown
                elif cfg.anchored:  # x, y from the target's point; the rest from the pose
                    plan[:, 2:6] += (cmd - shown)[2:6]
                if labels == "plan":
                    tgt = a[EXPERT_PLAN][t][[0, last]].astype(np.float64)
                else:
                    tgt = target[np.minimum(t + np.array([0, last]), T - 1)]
                pred = plan[[0, last]]
                fingers_now = np.clip(2 * (a["proprio"][t, 6:18] - f_lo) / (f_hi - f_lo) - 1, -1, 1)
                rec["wrist_cm"].append(100 * np.linalg.norm(pred[:, :3] - tgt[:, :3], axis=1))
                rec["hold_wrist_cm"].append(100 * np.linalg.norm(cmd[None, :3] - tgt[:, :3], axis=1))
                rec["yaw_deg"].append(np.degrees(np.abs(pred[:, 3] - tgt[:, 3])))
                rec["hold_yaw_deg"].append(np.degrees(np.abs(cmd[3] - tgt[:, 3])))
                rec["finger"].append(np.abs(np.clip(pred[:, 6:], -1, 1) - tgt[:, 6:]).mean(1))
                rec["hold_finger"].append(np.abs(fingers_now[None] - tgt[:, 6:]).mean(1))
                rec["err_vec"].append(100 * (pred[:, :3] - tgt[:, :3]))  # (2, 3) cm, signed
                rec["motion_vec"].append(100 * (tgt[:, :3] - cmd[None, :3]))
                rec["moving"].append(np.abs(tgt[1, 6:] - tgt[0, 6:]).mean() >= FINGER_MOVING)
                k += 1
    per = {key: np.stack(v) for key, v in rec.items()}  # (n, 2[, 3]): step 0, step exec_steps - 1
    err, motion, moving = per.pop("err_vec"), per.pop("motion_vec"), per.pop("moving")
    out: dict[str, Any] = {"data": str(data_path), "variant": policy.variant, "labels": labels,
                           "ablate": list(ablate), "wrist_targets": cfg.wrist_targets, "grounding": grounding,
                           "episodes": len(eps), "samples": k, "every": every, "exec_steps": cfg.exec_steps,
                           "moving_samples": int(moving.sum())}
    for key, v in per.items():
        for j, name in enumerate(STEP_NAMES):
            out[f"{key}_{name}"] = float(v[:, j].mean())
    out.update(error_kinds(err, motion, per["finger"], moving))
    out["per_sample"] = per | {"err_vec": err, "motion_vec": motion, "moving": moving}
    return out


def state_baselines(data_path: str | Path, exec_steps: int = 8) -> dict[str, Any]:
    """How much of the wrist labels the state alone predicts, without any scene (issue 28 item 3): over every
    step of the file, the error (cm) at chunk steps 0 and ``exec_steps - 1`` against the file's targets
    (the expert's plan where it has one, else the executed path) of three predictors that read only the
    robot's own state:

    - ``hold``: the commanded pose stays where it is;
    - ``repeat``: the last commanded step (cmd_t - cmd_{t-1}) repeated k + 1 times (the expert holds a
      saturated delta for 10-16 steps);
    - ``lag``: the servo lag (commanded minus measured wrist position, which grows with the speed) scaled by
      one least-squares factor per chunk step, fitted on this file, added to the commanded pose.

    Where the file has plans, ``path_cm_*`` is how far the executed-path labels (``chunk_labels="path"``:
    ``wrist_target[t + k]`` plus the clean delta) are from them: what the old labels taught beside the plan.
    """
    from muse_envs.episodes.demos import EXPERT_PLAN, DemoDataset
    from policies.musevla.train import absolute_targets

    ranges = _hand_ranges()
    lo, hi = ranges[:6, 0], ranges[:6, 1]
    last = exec_steps - 1
    cmds, meas, tgts, prevs, paths = [], [], [], [], []
    with DemoDataset(data_path) as ds:
        labels = "plan" if ds.plan_chunk > last else "path"
        keys = ["proprio", "wrist_target", "expert_action"] + ([EXPERT_PLAN] if labels == "plan" else [])
        for e in range(len(ds.episodes)):
            a = ds.read_episode(e, keys)
            cmd = a["wrist_target"][:, :3].astype(np.float64)
            T = len(cmd)
            path = absolute_targets(a["wrist_target"], a["expert_action"], lo, hi)[:, :3].astype(np.float64)
            path = np.stack([path, path[np.minimum(np.arange(T) + last, T - 1)]], 1)
            tgt = a[EXPERT_PLAN][:, [0, last], :3].astype(np.float64) if labels == "plan" else path
            cmds.append(cmd[1:])
            prevs.append(cmd[:-1])
            meas.append(a["proprio"][1:, :3].astype(np.float64))
            tgts.append(tgt[1:])
            paths.append(path[1:])
    cmd, prev, mea, tgt, path = (np.concatenate(x) for x in (cmds, prevs, meas, tgts, paths))
    step, lag = cmd - prev, cmd - mea
    out: dict[str, Any] = {"data": str(data_path), "labels": labels, "samples": len(cmd)}
    for j, (k, name) in enumerate(((0, "step0"), (last, "step_last"))):
        want = tgt[:, j] - cmd
        c = float((lag * want).sum() / max((lag * lag).sum(), 1e-12))
        for pred_name, pred in (("hold", np.zeros_like(want)), ("repeat", step * (k + 1)), ("lag", c * lag)):
            out[f"{pred_name}_cm_{name}"] = float(100 * np.linalg.norm(pred - want, axis=1).mean())
        out[f"lag_factor_{name}"] = c
        if labels == "plan":
            out[f"path_cm_{name}"] = float(100 * np.linalg.norm(path[:, j] - tgt[:, j], axis=1).mean())
    return out


def _scene_donors(ds, eps: list[int], keys: list[str], seed: int, n: int = 256) -> list[dict[str, np.ndarray]]:
    """``n`` scenes (the frame, mask and heatmaps of one step each) drawn from the chosen episodes in a
    shuffled order: the "images" ablation gives sample k the scene of donor k (almost never its own)."""
    rng = np.random.default_rng([int(seed), 7])
    out = []
    for e in rng.permutation(eps):
        a = ds.read_episode(int(e), keys)
        for t in rng.choice(len(a["rgb"]), size=min(len(a["rgb"]), max(1, n // len(eps))), replace=False):
            out.append({key: a[key][t] for key in keys})
    return [out[i] for i in rng.permutation(len(out))]


def error_kinds(err: np.ndarray, motion: np.ndarray, finger: np.ndarray, moving: np.ndarray) -> dict[str, float]:
    """``wrist_gain``, ``wrist_cross_cm``, ``wrist_bias_cm`` and ``finger_moving`` per step (module docstring)
    from the signed errors ``err`` (n, 2, 3) cm, the expert's motion from the commanded pose ``motion``
    (n, 2, 3) cm, the finger errors (n, 2) and the finger-moving mask (n,). NaN where no sample qualifies."""
    out: dict[str, float] = {}
    for j, name in enumerate(STEP_NAMES):
        e, m = err[:, j], motion[:, j]
        n2 = (m * m).sum(1)
        ok = n2 >= MIN_MOTION_CM ** 2
        plan = e + m  # plan - cmd
        along = (plan * m).sum(1)
        out[f"wrist_gain_{name}"] = float((along[ok] / n2[ok]).mean()) if ok.any() else float("nan")
        cross = e[ok] - ((e[ok] * m[ok]).sum(1) / n2[ok])[:, None] * m[ok]
        out[f"wrist_cross_cm_{name}"] = float(np.linalg.norm(cross, axis=1).mean()) if ok.any() else float("nan")
        out[f"wrist_bias_cm_{name}"] = float(np.linalg.norm(e.mean(0))) if len(e) else float("nan")
        out[f"finger_moving_{name}"] = float(finger[moving, j].mean()) if moving.any() else float("nan")
    return out


def format_line(r: dict[str, Any]) -> str:
    e = r["exec_steps"] - 1
    ablated = f", ablated: {'+'.join(r['ablate'])}" if r.get("ablate") else ""
    return (f"{r['data']}: {r['variant']} ({r['wrist_targets']}, {r['grounding']} grounding, {r['labels']} labels"
            f"{ablated}) "
            f"{r['samples']} samples of {r['episodes']} episodes | wrist cm step0 {r['wrist_cm_step0']:.2f} "
            f"(hold {r['hold_wrist_cm_step0']:.2f}) step{e} {r['wrist_cm_step_last']:.2f} "
            f"(hold {r['hold_wrist_cm_step_last']:.2f}) | yaw deg step0 {r['yaw_deg_step0']:.2f} "
            f"(hold {r['hold_yaw_deg_step0']:.2f}) step{e} {r['yaw_deg_step_last']:.2f} "
            f"(hold {r['hold_yaw_deg_step_last']:.2f}) | finger step0 {r['finger_step0']:.3f} "
            f"(hold {r['hold_finger_step0']:.3f}) step{e} {r['finger_step_last']:.3f} "
            f"(hold {r['hold_finger_step_last']:.3f}) | kind step0 / step{e}: gain {r['wrist_gain_step0']:.2f} / "
            f"{r['wrist_gain_step_last']:.2f}, across {r['wrist_cross_cm_step0']:.2f} / "
            f"{r['wrist_cross_cm_step_last']:.2f} cm, bias {r['wrist_bias_cm_step0']:.2f} / "
            f"{r['wrist_bias_cm_step_last']:.2f} cm, fingers while moving ({r['moving_samples']}) "
            f"{r['finger_moving_step0']:.3f} / {r['finger_moving_step_last']:.3f}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench offline-error", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True, type=Path, help="a checkpoint folder (a run's --out is one)")
    p.add_argument("--data", required=True, nargs="+", type=Path, help="demo files; one line each")
    p.add_argument("--episodes", type=int, default=8, help="episodes per file, spread evenly (default 8)")
    p.add_argument("--every", type=int, default=4, help="plan at every N-th step of an episode (default 4)")
    p.add_argument("--grounding", choices=("true", "generated"), default="true",
                   help="grounded rows: the file's true token/description (default) or the model's own")
    p.add_argument("--seed", type=int, default=0, help="sampler seed of the first sample (then +1 each)")
    p.add_argument("--baselines", action="store_true",
                   help="also print, per file, the error of predictors that read only the robot's state (hold, "
                        "repeat the last step, the servo lag): how much of the labels needs no scene")
    p.add_argument("--ablate", nargs="*", default=[], choices=ABLATIONS,
                   help="inputs taken away from the planner: velocity (joint velocities at their mean), command "
                        "(the commanded wrist pose replaced by the measured one), images (another sample's scene)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures (no per-sample arrays)")
    a = p.parse_args(argv)
    for path in a.data:
        if not path.is_file():
            p.error(f"--data {path}: no such demonstration file")
    if a.episodes < 1 or a.every < 1 or a.threads < 1:
        p.error("--episodes, --every and --threads must be >= 1")
    import torch

    import policies
    from policies.musevla.policy import MuseVLAPolicy

    torch.set_num_threads(a.threads)
    try:
        policy = policies.load(a.policy)
    except (ValueError, OSError) as e:
        p.error(str(e))
    if not isinstance(policy, MuseVLAPolicy):
        p.error(f"--policy {a.policy}: a {type(policy).__name__}, not a MuseVLA checkpoint")
    results = []
    for path in a.data:
        try:
            r = offline_error(policy, path, a.episodes, a.every, a.grounding, a.seed, tuple(a.ablate))
        except ValueError as e:
            p.error(str(e))
        print(format_line(r), flush=True)
        if a.baselines:
            b = state_baselines(path, policy.cfg.exec_steps)
            e = policy.cfg.exec_steps - 1
            print(f"{path}: state-only predictors of the {b['labels']} labels over {b['samples']} steps, wrist cm "
                  f"step0 / step{e}: hold {b['hold_cm_step0']:.2f} / {b['hold_cm_step_last']:.2f}, repeat the last "
                  f"step {b['repeat_cm_step0']:.2f} / {b['repeat_cm_step_last']:.2f}, servo lag x "
                  f"{b['lag_factor_step0']:.2f} / x {b['lag_factor_step_last']:.2f}: {b['lag_cm_step0']:.2f} / "
                  f"{b['lag_cm_step_last']:.2f}" + (f"; the executed-path labels off the plan by "
                                                    f"{b['path_cm_step0']:.2f} / {b['path_cm_step_last']:.2f}"
                                                    if "path_cm_step0" in b else ""), flush=True)
            r["state_baselines"] = b
        results.append({k: v for k, v in r.items() if k != "per_sample"})
    if a.json is not None:
        a.json.write_text(json.dumps({"policy": str(a.policy), "results": results}, indent=1) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
