"""Collect scripted-expert demonstrations into an HDF5 file (format: ``muse_envs/episodes/demos.py``).

    muse-bench collect --ids MuseEnvs/ThermalPickPlace-v0 ... --episodes 300 --noise 0.3 \\
        --seed-offset 100000 --image-size 64 --out data/demos.h5

For every ID, seeds K .. K+N-1 (K = --seed-offset, N = --episodes) are run once each with the privileged
scripted expert in an env with every sensor; successful episodes are written (per step the RGB frame,
proprio, the executed and the clean expert action, stage, sensor token, target description and its mask,
the three raw heatmaps, training-only labels), failed ones are counted and recorded in ``/attempts``.

Seeds: the benchmark evaluates on seeds from 0 (``muse-bench experts`` runs seeds 0..N-1), so training
seeds start at 100000 by default to stay disjoint from every evaluation seed.

Resume: re-running with the same --out skips every (env ID, seed) already tried, successful or not, and
deletes and redoes an episode a crash left half written. Episodes are flushed to disk one at a time.

Variant sets (issue 19): ``--variant-sets A:B`` (or ``all``) runs IDs whose task takes ``variant_set``
(MuseEnvs/PickPlaceVariety-v0) once per set k in A..B-1, an env each, with --episodes seeds per set:
K + k * SET_SEED_STRIDE + i (i < --episodes), so the seed tells the set and (env ID, seed) stays unique;
each episode records ``env_kwargs`` (JSON: {"variant_set": k}) to remake its env.

    muse-bench collect --ids MuseEnvs/PickPlaceVariety-v0 --variant-sets all --episodes 3 --out data/variety.h5

Scene prefixes (issue 28): ``--prefix-steps P`` records only the first P steps of every seed and keeps
them all (``prefix_steps`` = P in the episode's attrs; ``task_success`` says only that the episode was cut,
False). With ``--plan-chunk`` every recorded step still carries the expert's clean plan from that state, so
a prefix is as well labelled as a full demo's first P steps, at a fraction of its cost: many more scenes
(the instruction, the sensor images and the target's pixel) for the choice the first chunk makes, where a
few hundred full demos are learnt by heart (RESULTS.md, "scenes learnt by heart"). Prefix episodes go to a
file of their own or are appended to a demo file of the same layout, on seeds no demo or evaluation uses.

    muse-bench collect --ids MuseEnvs/ThermalPickPlace-v0 --episodes 1000 --prefix-steps 8 --noise 0.2 \
        --plan-chunk 16 --seed-offset 600000 --out data/demos_prefix.h5
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import muse_envs
from muse_envs.experts.scripted import ScriptedExpert
from muse_envs.perception import instance_segmenter, mask_centroid
from muse_envs.robot.hand import MAX_DPOS
from muse_envs.episodes.demos import (EXPERT_PLAN, HEATMAP_QUANTUM, PLACE_PX, SENSORS, DemoDataError,
                                      DemoWriter, file_size_report)
from muse_envs.episodes.labels import stage_labels, token_index

DEFAULT_SEED_OFFSET = 100_000  # evaluation seeds start at 0: training seeds never meet them
PLAN_CHUNK = 16  # --plan-chunk default: the small preset's action chunk (policies.musevla.config)
SET_SEED_STRIDE = 1000  # --variant-sets: set k's seeds start at seed_offset + k * SET_SEED_STRIDE


def record_episode(env: gym.Env, seed: int, noise: float = 0.0, max_steps: int | None = None,
                   noise_on: str = "wrist", start_jitter: float = 0.0, policy=None,
                   replan_every: int = 0, label_slack: float = 0.0, plan_chunk: int = 0
                   ) -> tuple[dict[str, np.ndarray], dict]:
    """Run the scripted expert for one episode of ``env`` (made with ``sensors="all"``) and return the
    per-step arrays of ``muse_envs.episodes.demos.step_schema`` and the episode's attributes (``complete`` left to the
    writer).

    ``noise``: std of the Gaussian noise on the executed action (DART); ``noise_on="wrist"`` (default) adds it
    to the 6 wrist dims of the expert's clean action only (noise on the finger targets loosens grasps: with
    it on all 18 dims at 0.1 the expert kept 3 of 6 RadarThenPick / PickPlace seeds), ``"all"`` uses the
    expert's own noise on all 18. The expert is told ``noise`` either way (its waypoint tolerance widens
    with it). ``start_jitter`` (m, default 0): the first steps carry the wrist to a random offset from the
    home pose (x, y uniform in +-start_jitter, z up to +start_jitter, at most 2 cm per step, rotation held)
    instead of following the expert; they are recorded like every step, labelled with the expert's clean
    action (which steers back), so demos do not all share one start. All of it is seeded by ``seed``.

    ``policy`` (DAgger, ``benchmarks.studies.dagger``): the policy acts and the expert only labels. By default
    (``replan_every`` 0) one expert labels the whole episode, its waypoints advancing as the policy's hand
    reaches them (or time out); with ``replan_every`` N a fresh expert plans from the reached state every N
    steps instead, which never gets past its first waypoint when N is short (its labels never close the
    hand), and its clean action at each visited state is the label
    (``expert_action``; ``action`` is what the policy did). ``label_slack``: the labelling expert's waypoint
    tolerance, in the units of its action noise (it widens by 3 x slack steps, as for noisy demos; its
    noise itself never reaches the label). Recording stops where the label stops
    being valid (:func:`label_invalid`: a drink knocked over, or a wrong object committed); attrs then
    carry ``dagger``, ``policy``, ``replan_every`` and ``cut`` (why it stopped: "topple", "wrong commit",
    "done" or "time").

    ``plan_chunk`` C > 0: every step also records ``expert_plan`` (C, 18), the expert's clean plan from that
    state (``ScriptedExpert.plan_chunk``: looked ahead in the env and undone), the chunk labels training uses:
    in demos they leave out the injected noise the executed path carries, in DAgger episodes the policy's own
    motion. Looking ahead costs C physics steps per recorded step, no sensor reads.
    """
    if noise_on not in ("wrist", "all"):
        raise ValueError(f"noise_on must be 'wrist' or 'all', got {noise_on!r}")
    if policy is not None and (noise > 0 or start_jitter > 0):
        raise ValueError("record_episode: a policy-driven (DAgger) episode takes no noise or start jitter")
    if replan_every < 0 or label_slack < 0 or plan_chunk < 0:
        raise ValueError(f"replan_every, label_slack and plan_chunk must be >= 0, got {replan_every}, "
                         f"{label_slack} and {plan_chunk}")
    u = env.unwrapped
    missing = [s for s in SENSORS if s not in u.sensors]
    if missing:
        raise ValueError(f"record_episode: the env lacks sensors {missing}; make it with sensors='all'")
    # The expert acts (demos) or only labels (DAgger: its noise is then the waypoint slack, never the label).
    expert = ScriptedExpert(env, noise=noise if policy is None else label_slack, seed=seed)
    rng = np.random.default_rng([int(seed), 1])
    offset = np.zeros(3)
    if start_jitter > 0:
        offset = np.array([*rng.uniform(-start_jitter, start_jitter, 2), rng.uniform(0.0, start_jitter)])
    n_jitter = int(np.ceil(np.abs(offset).max() / MAX_DPOS - 1e-9)) if start_jitter > 0 else 0
    obs, info = env.reset(seed=seed)
    expert.reset()
    if policy is not None:
        policy.reset(obs["instruction"], u.tools)
    upright = _upright(u)
    cut = "time"
    ep = u.episode
    labels = [stage_labels(ep, k) for k in range(len(ep.stages))]
    segmenter = u.tools.segmenter
    instance_masks = instance_segmenter(u)
    limit = max_steps or (env.spec.max_episode_steps if env.spec and env.spec.max_episode_steps else 400)
    rec: dict[str, list] = {k: [] for k in ("rgb", "proprio", "action", "expert_action", "wrist_target", "stage",
                                            "token", "description", "mask", "target_px", PLACE_PX, *SENSORS)}
    if plan_chunk:
        rec[EXPERT_PLAN] = []
    for t in range(limit):
        k = int(info["stage"])
        token, desc = labels[k]
        rec["rgb"].append(obs["rgb"])
        rec["proprio"].append(obs["proprio"])
        for s in SENSORS:
            rec[s].append(obs[s])
        rec["wrist_target"].append(u.wrist_target.astype(np.float32))
        rec["stage"].append(k)
        rec["token"].append(token_index(token))
        rec["description"].append(desc)
        # The segmenter on the observed frame: what tools.segment(desc) returns at this step, without
        # re-rendering the RGB frame.
        rec["mask"].append(np.asarray(segmenter(obs["rgb"], desc), dtype=bool))
        rec["target_px"].append(mask_centroid(instance_masks.mask_of(ep.stages[k].targets[:1])))
        rec[PLACE_PX].append(mask_centroid(instance_masks.mask_of(["basket"])))
        if policy is not None and replan_every and t and t % replan_every == 0:
            expert = ScriptedExpert(env, noise=label_slack, seed=seed)
            expert.reset()
        if plan_chunk:  # before act(): the plan's row 0 is the action act() labels this state with
            rec[EXPERT_PLAN].append(expert.plan_chunk(plan_chunk))
        if policy is not None:
            expert.act(obs)  # the label at this state; the policy's action is executed
            a = np.asarray(policy.act(obs), dtype=np.float32)
        else:
            a = expert.act(obs)
        if noise > 0 and noise_on == "wrist":
            a = expert.last_clean_action.copy()
            a[:6] = np.clip(a[:6] + rng.normal(0.0, noise, 6), -1.0, 1.0)
        if t < n_jitter:
            a = a.copy()
            a[:3] = offset / n_jitter / MAX_DPOS
            a[3:6] = 0.0
        rec["action"].append(a)
        rec["expert_action"].append(expert.last_clean_action)
        obs, r, term, trunc, info = env.step(a)
        if policy is not None:
            why = label_invalid(u, info, upright)
            if why:
                cut = why
                break
        if term or trunc:
            cut = "done" if term else "time"
            break
    steps = {k: np.stack(v) if k != "description" else np.asarray(v, dtype=object) for k, v in rec.items()}
    for s in SENSORS:
        steps[s] = steps[s].astype(np.float32, copy=False)
    attrs = {"env_id": env.spec.id if env.spec else ep.task, "seed": int(seed), "subtask": ep.subtask,
             "instruction": ep.instruction, "task_success": bool(info["task_success"]),
             "sensing_success": bool(info["sensing_success"]),
             "manipulation_success": bool(info["manipulation_success"]), "steps": len(rec["action"]),
             "noise": float(noise), "noise_on": noise_on, "start_jitter": float(start_jitter),
             "start_offset": offset.astype(np.float32), "stage_results": json.dumps(info["stage_results"])}
    if policy is not None:
        attrs.update(dagger=True, policy=str(getattr(policy, "name", type(policy).__name__)),
                     replan_every=int(replan_every), label_slack=float(label_slack), cut=cut)
    return steps, attrs


# A drink counts as knocked over once its axis tilts past this from upright (a standing can or bottle
# never tilts more than a few degrees; lying down is 90).
TOPPLE_DEG = 45.0


def _upright(u) -> dict[str, np.ndarray]:
    """The up axis (world) of every placed drink's body at reset."""
    out = {}
    for inst in u.episode.placements:
        if u.scene.slots[inst].category == "drink":
            out[inst] = u.data.xmat[u.scene.instance_body[inst]].reshape(3, 3)[:, 2].copy()
    return out


def label_invalid(u, info: dict, upright: dict[str, np.ndarray]) -> str | None:
    """Why the expert's label stops being valid after this step, or None: "topple" (a drink's axis tilted
    past TOPPLE_DEG from where it stood) or "wrong commit" (the current stage committed to an object that is
    not one of its targets: the expert cannot undo either)."""
    for inst, z0 in upright.items():
        z = u.data.xmat[u.scene.instance_body[inst]].reshape(3, 3)[:, 2]
        if float(np.clip(z @ z0, -1.0, 1.0)) < np.cos(np.radians(TOPPLE_DEG)):
            return "topple"
    for k, res in enumerate(info["stage_results"]):
        committed = res.get("committed")
        if committed is not None and k < len(u.episode.stages) and committed not in u.episode.stages[k].targets:
            return "wrong commit"
    return None


_WORKER_ENVS: dict[tuple[str, int, str], gym.Env] = {}


def _record_job(job: tuple) -> tuple[int, dict, dict, float]:
    """One episode in a worker process (its envs cached per ID and kwargs; of one ID's variant sets only the
    latest): (seed, steps, attrs, seconds)."""
    env_id, image_size, seed, noise, max_steps, noise_on, start_jitter, env_kwargs, plan_chunk, prefix = job
    key = (env_id, image_size, json.dumps(env_kwargs, sort_keys=True))
    if key not in _WORKER_ENVS:
        for old in [k for k in _WORKER_ENVS if k[:2] == key[:2] and env_kwargs]:
            _WORKER_ENVS.pop(old).close()
        _WORKER_ENVS[key] = gym.make(env_id, sensors="all", image_size=image_size, **env_kwargs)
    t0 = time.perf_counter()
    steps, attrs = record_episode(_WORKER_ENVS[key], seed, noise, prefix or max_steps, noise_on, start_jitter,
                                  plan_chunk=plan_chunk)
    if prefix:  # cut on purpose after P steps: kept for its scene and labels, whatever task_success says
        attrs["prefix_steps"] = int(prefix)
    if env_kwargs:
        attrs["env_kwargs"] = key[2]
    return seed, steps, attrs, time.perf_counter() - t0


def takes_variant_set(env_id: str) -> bool:
    """Whether the ID's task takes the ``variant_set`` kwarg (one env per procedural variant set)."""
    from muse_envs.env import task_kwargs_of
    from muse_envs.tasks.registry import TASKS

    return "variant_set" in task_kwargs_of(TASKS[muse_envs.ENV_IDS[env_id]["task"]])


def _seed_jobs(env_id: str, episodes: int, seed_offset: int, variant_sets) -> list[tuple[int, dict]]:
    """(seed, env kwargs) of every episode of ``env_id``: seeds K.., or per variant set k K + k * stride.."""
    if variant_sets is None or not takes_variant_set(env_id):
        return [(s, {}) for s in range(seed_offset, seed_offset + episodes)]
    if episodes > SET_SEED_STRIDE:
        raise ValueError(f"--variant-sets: at most {SET_SEED_STRIDE} episodes per set, got {episodes}")
    return [(seed_offset + k * SET_SEED_STRIDE + i, {"variant_set": int(k)}) for k in variant_sets
            for i in range(episodes)]


def collect(ids: list[str], episodes: int, out: str | Path, noise: float = 0.0,
            seed_offset: int = DEFAULT_SEED_OFFSET, image_size: int = 64,
            heatmap_quantum: dict[str, float] | None = HEATMAP_QUANTUM, compression: str = "gzip",
            compression_level: int = 6, max_steps: int | None = None, noise_on: str = "wrist",
            start_jitter: float = 0.0, workers: int = 1, progress: bool = True,
            variant_sets=None, plan_chunk: int = 0, prefix_steps: int = 0) -> dict[str, dict]:
    """Collect seeds ``seed_offset .. seed_offset + episodes - 1`` of each ID into ``out`` (resumable);
    returns per ID: tried, kept, failed (this run), kept_total / failed_total (in the file), the seconds
    one episode took (``s_per_episode``, in the process that ran it) and the wall time.

    ``workers`` > 1 runs episodes in that many processes (spawned; each builds its own envs) while this
    process alone writes the file, in the order episodes finish; a kill loses only the episodes in flight.
    ``variant_sets`` (set indices, e.g. ``range(132)``): IDs that take ``variant_set`` run ``episodes`` seeds
    in each of those sets (module docstring); other IDs are unaffected. ``plan_chunk``: the expert's clean
    plan of that many steps from every recorded state (``expert_plan``; :func:`record_episode`).
    ``prefix_steps`` P > 0: only the first P steps of every seed, each kept (module docstring, "Scene
    prefixes"); it needs ``plan_chunk`` >= 1 (a prefix has no future rows to label its chunks with).
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if prefix_steps < 0:
        raise ValueError(f"prefix_steps must be >= 0, got {prefix_steps}")
    if prefix_steps and plan_chunk < 1:
        raise ValueError("prefix_steps needs plan_chunk >= 1: a prefix's chunk labels are the expert's plans "
                         "(its rows stop before the chunks they would label)")
    summary: dict[str, dict] = {}
    pool = None
    try:
        with DemoWriter(out, image_size, SENSORS, heatmap_quantum, compression, compression_level,
                        plan_chunk=plan_chunk, place=None) as w:
            if w.repaired and progress:
                print(f"{out}: deleted {len(w.repaired)} half-written episode(s) {w.repaired}; redoing them")
            for env_id in ids:
                wanted_jobs = _seed_jobs(env_id, episodes, seed_offset, variant_sets)
                wanted = [s for s, _ in wanted_jobs]
                todo = [(s, kw) for s, kw in wanted_jobs if (env_id, s) not in w.attempted]
                seeds = [s for s, _ in todo]
                s_ok = sum(w.attempted.get((env_id, s), False) for s in wanted)
                s_fail = sum(not w.attempted[(env_id, s)] for s in wanted if (env_id, s) in w.attempted)
                run = {"tried": 0, "kept": 0, "failed": 0, "seconds": 0.0, "steps": 0, "wall_s": 0.0}
                if seeds:
                    jobs = [(env_id, image_size, seed, noise, max_steps, noise_on, start_jitter, kw, plan_chunk,
                             prefix_steps) for seed, kw in todo]
                    if workers > 1 and len(jobs) > 1:
                        if pool is None:
                            import multiprocessing as mp

                            pool = mp.get_context("spawn").Pool(workers)
                        # One variant set's seeds go to one worker together (an env is built per set).
                        chunk = max(1, min(episodes, len(jobs) // workers)) if jobs[0][7] else 1
                        results = pool.imap_unordered(_record_job, jobs, chunksize=chunk)
                    else:
                        results = map(_record_job, jobs)
                    bar = tqdm(total=len(wanted), initial=len(wanted) - len(seeds), desc=env_id,
                               disable=not progress, dynamic_ncols=True)
                    bar.set_postfix(ok=s_ok, failed=s_fail)
                    t_wall = time.perf_counter()
                    for seed, steps, attrs, seconds in results:
                        ok = attrs["task_success"] or bool(prefix_steps)
                        if ok:
                            w.write_episode(steps, attrs)
                        w.record_attempt(env_id, seed, ok, attrs["steps"])
                        run["seconds"] += seconds
                        run["tried"] += 1
                        run["steps"] += attrs["steps"]
                        run["kept" if ok else "failed"] += 1
                        s_ok += ok
                        s_fail += not ok
                        bar.set_postfix(ok=s_ok, failed=s_fail)
                        bar.update(1)
                    run["wall_s"] = time.perf_counter() - t_wall
                    bar.close()
                summary[env_id] = {**run, "kept_total": s_ok, "failed_total": s_fail,
                                   "s_per_episode": run["seconds"] / max(run["tried"], 1)}
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        for e in _WORKER_ENVS.values():
            e.close()
        _WORKER_ENVS.clear()
    return summary


def _quantum(text: str) -> dict[str, float] | None:
    if text.lower() in ("none", "0", "off"):
        return None
    if text.lower() == "default":
        return dict(HEATMAP_QUANTUM)
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--heatmap-quantum: expected 'default', 'none' or three numbers "
                                         f"(thermal,acoustic,mmwave), got {text!r}") from None
    if len(vals) != 3 or any(v < 0 for v in vals):
        raise argparse.ArgumentTypeError(f"--heatmap-quantum: three non-negative numbers, got {text!r}")
    return dict(zip(SENSORS, vals))


def default_ids() -> list[str]:
    """Every registered ID but the unseen tasks' (``split == "unseen"``: never in a training file)."""
    from muse_envs.tasks.registry import TASKS

    return [i for i, s in muse_envs.ENV_IDS.items() if TASKS[s["task"]].split != "unseen"]


def _variant_sets(text: str) -> range:
    from muse_envs.variants import VARIANT_SETS

    n = len(VARIANT_SETS)
    if text == "all":
        return range(n)
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--variant-sets: expected A:B (sets A..B-1) or 'all', got {text!r}") from None
    if not 0 <= a < b <= n:
        raise argparse.ArgumentTypeError(f"--variant-sets: need 0 <= A < B <= {n}, got {text!r}")
    return range(a, b)


def main(argv: list[str] | None = None) -> None:
    from benchmarks.harness import check_ids

    p = argparse.ArgumentParser(prog="muse-bench collect", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ids", nargs="*", default=default_ids(),
                   help="env IDs (default: every training ID; the unseen tasks' are held out)")
    p.add_argument("--episodes", type=int, default=300, help="seeds tried per ID (failed ones are not kept)")
    p.add_argument("--noise", type=float, default=0.0,
                   help="std of the Gaussian noise added to the expert's actions (DART; the clean action is "
                        "stored as expert_action)")
    p.add_argument("--seed-offset", type=int, default=DEFAULT_SEED_OFFSET,
                   help="first seed (default 100000: the benchmark evaluates on seeds from 0, so training "
                        "seeds stay disjoint from evaluation seeds)")
    p.add_argument("--noise-on", choices=("wrist", "all"), default="wrist",
                   help="which action dims get the noise (default wrist: finger noise loosens grasps)")
    p.add_argument("--start-jitter", type=float, default=0.0,
                   help="m: the first steps carry the wrist to a random offset from home (recorded, labelled "
                        "with the expert's clean action); default 0")
    p.add_argument("--image-size", type=int, default=64)
    p.add_argument("--out", type=Path, default=Path("data/demos.h5"))
    p.add_argument("--heatmap-quantum", type=_quantum, default=dict(HEATMAP_QUANTUM),
                   help="heatmap rounding (thermal,acoustic,mmwave in deg C, dB, dB), 'default' "
                        f"({','.join(str(HEATMAP_QUANTUM[s]) for s in SENSORS)}: under the sensors' noise) or "
                        "'none' (plain float16); a new file only (an existing one keeps its own)")
    p.add_argument("--compression", choices=("gzip", "lzf"), default="gzip")
    p.add_argument("--compression-level", type=int, default=6, help="gzip level 0-9")
    p.add_argument("--max-steps", type=int, default=None, help="step limit (default: the env's)")
    p.add_argument("--variant-sets", type=_variant_sets, default=None, metavar="A:B|all",
                   help="for IDs whose task takes variant_set (MuseEnvs/PickPlaceVariety-v0): run --episodes "
                        "seeds in each variant set A..B-1 (or all), an env per set (default: set 0 only)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes running episodes (the file is written by this one); default 1")
    p.add_argument("--plan-chunk", type=int, default=PLAN_CHUNK,
                   help="steps of the expert's clean plan recorded from every state (expert_plan: the chunk "
                        f"labels); default {PLAN_CHUNK}, the small preset's chunk; 0: none (a new file only)")
    p.add_argument("--prefix-steps", type=int, default=0,
                   help="record only the first P steps of every seed and keep them all (scene prefixes for the "
                        "first chunk's choice; needs --plan-chunk >= 1); default 0: whole episodes, successes kept")
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    if a.episodes < 0:
        p.error(f"--episodes must be >= 0, got {a.episodes}")
    for name, v, lo in (("workers", a.workers, 1), ("image-size", a.image_size, 8), ("max-steps", a.max_steps, 1),
                        ("plan-chunk", a.plan_chunk, 0), ("prefix-steps", a.prefix_steps, 0)):
        if v is not None and v < lo:
            p.error(f"--{name} must be >= {lo}, got {v}")
    if a.noise < 0 or a.start_jitter < 0:
        p.error(f"--noise and --start-jitter must be >= 0, got {a.noise} and {a.start_jitter}")
    if not 0 <= a.compression_level <= 9:
        p.error(f"--compression-level must be in 0-9, got {a.compression_level}")
    if a.variant_sets is not None and not any(takes_variant_set(i) for i in a.ids):
        p.error("--variant-sets: none of --ids takes variant_set (MuseEnvs/PickPlaceVariety-v0 does)")
    if a.variant_sets is not None and a.episodes > SET_SEED_STRIDE:
        p.error(f"--variant-sets: --episodes is per set, at most {SET_SEED_STRIDE}, got {a.episodes}")
    if a.prefix_steps and a.plan_chunk < 1:
        p.error("--prefix-steps needs --plan-chunk >= 1: a prefix's chunk labels are the expert's plans")
    if a.out.is_dir():
        p.error(f"--out {a.out}: is a directory, expected a demo file (e.g. {a.out / 'demos.h5'})")
    try:
        summary = collect(a.ids, a.episodes, a.out, a.noise, a.seed_offset, a.image_size, a.heatmap_quantum,
                          a.compression, a.compression_level, a.max_steps, a.noise_on, a.start_jitter,
                          a.workers, variant_sets=a.variant_sets, plan_chunk=a.plan_chunk,
                          prefix_steps=a.prefix_steps)
    except (DemoDataError, OSError) as e:  # an existing --out that is corrupt, locked or of another layout
        p.error(str(e))
    print(f"{'env id':34s} {'tried':>6s} {'kept':>5s} {'failed':>6s} {'steps/ep':>8s} {'s/ep':>6s} {'wall s':>7s} "
          f"{'kept in file':>12s}")
    for env_id, s in summary.items():
        print(f"{env_id:34s} {s['tried']:6d} {s['kept']:5d} {s['failed']:6d} {s['steps'] / max(s['tried'], 1):8.0f} "
              f"{s['s_per_episode']:6.2f} {s['wall_s']:7.1f} {s['kept_total']:12d}")
    rep = file_size_report(a.out)
    print(f"{a.out}: {rep['episodes']} episodes, {rep['steps']} steps, {rep['file'] / 1024:.2f} KiB per step "
          f"on disk; per dataset (bytes/step): " +
          ", ".join(f"{k} {v:.0f}" for k, v in rep.items() if k not in ("total", "file", "steps", "episodes")))


if __name__ == "__main__":
    main()
