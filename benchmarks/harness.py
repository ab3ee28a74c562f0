"""The benchmark harness: policies x env IDs x seeded trials -> one JSON line per episode.

    muse-bench eval --policies assets/checkpoints/musevla expert expert-random --out runs/results.jsonl
    muse-bench eval --policies assets/checkpoints/* expert expert-random --workers 2       # the full protocol
    muse-bench eval ... --executor ray --address ray://head:10001                         # on a Ray cluster

Policies (``--policies``), each ``[label=]spec``:
  ``<folder>``          a checkpoint (``policies.load``); its row is named after its variant (``musevla-rgb`` ...)
  ``expert``            the privileged scripted expert: the ceiling (a reference row)
  ``expert-random``     the same expert aimed at a uniformly random candidate: perfect manipulation, no
                        sensing (a reference row)
  ``random``            uniform random actions
  ``oracle:<folder>``   the checkpoint fed the true sensor token and description (diagnostic, privileged)
  ``<row folder>``      one checkpoint per env ID, all of one variant (``benchmarks.per_task``: a folder with
                        ``per_task.json``); each trial runs its env ID's checkpoint; named after the variant

Trials: seeds ``seed_start .. seed_start + n - 1`` for every ID, ``n`` = ``--trials`` or the paper's protocol
(24 per base task, i.e. per modality, and 12 per multi-stage task). Evaluation seeds must lie below
``TRAIN_SEED_OFFSET`` (100000), where demonstration seeds start, so no trial replays a training scene.

Each finished episode is one JSON line (policy, checkpoint hash, env ID, seed, sub-task, instruction, sensing /
manipulation / task success, per-stage results, steps, sensor and segmenter invocations, generated tokens
and descriptions, git commit, and the machine-dependent timings under ``"measured"``), appended and fsynced
as it ends. A killed run restarts where it stopped: trials already in the file are skipped, a last line cut
short mid-write is dropped and rerun, and a trial is never written twice. Before every episode the policy
is reseeded with the episode's seed (``Policy.reseed``), so a line depends on its trial alone: the serial,
process-pool and Ray executors write the same lines (in completion order), apart from ``"measured"``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.per_task import env_ids_error  # the ID check (also imported from here)
from benchmarks.records import load_records  # noqa: F401  (the results file's reader; also imported from here)

HARNESS_VERSION = 1
TRAIN_SEED_OFFSET = 100000
"""Demonstrations are collected from this seed up (``benchmarks.collect``); evaluation stays below it."""
BASE_IDS = ("MuseEnvs/ThermalPickPlace-v0", "MuseEnvs/AcousticSearch-v0", "MuseEnvs/RadarBoxOpen-v0")
MULTI_IDS = ("MuseEnvs/RadarThenPick-v0", "MuseEnvs/RadarThenThermal-v0")
PROTOCOL_TRIALS = {**{i: 24 for i in BASE_IDS}, **{i: 12 for i in MULTI_IDS}}
"""The paper's protocol (Section 5): 24 trials per modality, 12 per multi-stage task."""
REFERENCE_KINDS = ("expert", "expert-random")
BUILTIN_KINDS = ("expert", "expert-random", "random")
IMAGE_SIZE = 64
"""Render size for policies that do not say (the scripted rows): the shipped checkpoints' size, so every
row runs the same env."""


# --- policies ---------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """One row of the benchmark: how to build the policy in any worker, and what to call it."""

    label: str
    kind: str  # "checkpoint" | "oracle" | one of BUILTIN_KINDS
    path: str | None = None
    sha256: str | None = None  # of the checkpoint's config.json (which holds every file's sha256)
    image_size: int = IMAGE_SIZE
    tasks: tuple[str, ...] | None = None  # kind "per-task": the env IDs it has a checkpoint for

    @property
    def reference(self) -> bool:
        return self.kind in REFERENCE_KINDS


def parse_policy(text: str) -> PolicySpec:
    """``[label=]spec`` (see the module docstring) -> a :class:`PolicySpec`; the checkpoint is validated."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"policy spec must be a non-empty string, got {text!r}")
    label = None
    if "=" in text:
        label, text = text.split("=", 1)
        if not label:
            raise ValueError(f"policy spec {text!r}: empty label before '='")
    if text in BUILTIN_KINDS:
        return PolicySpec(label=label or text, kind=text)
    kind = "checkpoint"
    if text.startswith("oracle:"):
        kind, text = "oracle", text[len("oracle:"):]
    folder = Path(text)
    if not folder.is_dir():
        raise ValueError(f"policy spec {text!r}: not one of {list(BUILTIN_KINDS)} and not a checkpoint folder "
                         "(no such directory)")
    from benchmarks.per_task import PER_TASK_FILE, checkpoint_info, read_per_task

    if (folder / PER_TASK_FILE).is_file():
        if kind == "oracle":
            raise ValueError(f"policy spec oracle:{text}: the oracle takes one checkpoint, not a per-task row")
        row = read_per_task(folder, IMAGE_SIZE)  # every member validated before any trial runs
        return PolicySpec(label=label or row.variant, kind="per-task", path=str(folder), sha256=row.sha256,
                          image_size=row.image_size, tasks=tuple(sorted(row.tasks)))
    name, size, sha = checkpoint_info(folder, IMAGE_SIZE)  # validated whole: a corrupt checkpoint is refused
    if kind == "oracle":
        name += "-oracle"
    return PolicySpec(label=label or name, kind=kind, path=str(folder), sha256=sha, image_size=size)


def build_policy(spec: PolicySpec, env, env_id: str | None = None):
    """The policy of ``spec`` for ``env`` (the privileged rows read it; the others only get its tools); a
    per-task row's checkpoint is ``env_id``'s."""
    import policies

    if spec.kind == "expert":
        return policies.make("scripted", env=env)
    if spec.kind == "expert-random":
        return policies.make("scripted", env=env, aim="random")
    if spec.kind == "random":
        return policies.make("random", seed=0)
    if spec.kind == "per-task":
        from benchmarks.per_task import row_checkpoints
        from policies.checkpoint import CheckpointError

        members, sha = row_checkpoints(spec.path)  # parse_policy validated every member; policies.load this one
        if sha != spec.sha256:
            raise CheckpointError(f"per-task row {spec.path}: its manifest or a checkpoint changed since the run "
                                  f"started (sha256 {sha[:12]} vs {spec.sha256[:12]}); start a new results file")
        if env_id not in members:
            raise ValueError(f"per-task row {spec.path} has no checkpoint for {env_id}")
        return policies.load(members[env_id])
    from benchmarks.per_task import manifest_sha

    _, sha = manifest_sha(Path(spec.path))
    if sha != spec.sha256:
        from policies.checkpoint import CheckpointError

        raise CheckpointError(f"checkpoint {spec.path}: config.json changed since the run started "
                              f"(sha256 {sha[:12]} vs {spec.sha256[:12]}); start a new results file")
    if spec.kind == "oracle":
        return policies.make("musevla-oracle", checkpoint=spec.path, env=env)
    return policies.load(spec.path)


# --- trials -----------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Trial:
    policy: PolicySpec
    env_id: str
    seed: int
    video: str | None = None  # write this episode's rollout video here

    @property
    def key(self) -> tuple:
        return (self.policy.label, self.env_id, self.seed)


def record_key(rec: dict) -> tuple:
    return (rec["policy"], rec["env_id"], rec["seed"])


MACHINE_FIELDS = ("measured", "git_commit")
"""The parts of a line that may differ between executors and machines for the same trial."""


def comparable(recs: Iterable[dict]) -> dict[tuple, dict]:
    """Records keyed by trial without their :data:`MACHINE_FIELDS`: equal for two runs of the same trials
    whichever executor ran them, and in whatever order they finished."""
    return {record_key(r): {k: v for k, v in r.items() if k not in MACHINE_FIELDS} for r in recs}


def plan_trials(specs: list[PolicySpec], ids: Iterable[str], trials: int | None = None, seed_start: int = 0,
                video_dir: Path | None = None) -> list[Trial]:
    """Every (policy, ID, seed) of the run, in a fixed order; the first trial of each (policy, ID) gets a
    video when ``video_dir`` is set."""
    ids = list(ids)
    if msg := env_ids_error(ids):
        raise ValueError(msg)
    if trials is not None and (not isinstance(trials, int) or trials < 1):
        raise ValueError(f"trials must be a positive int, got {trials!r}")
    if seed_start < 0:
        raise ValueError(f"seed_start must be >= 0, got {seed_start}")
    labels = [s.label for s in specs]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ValueError(f"two policies share the row label(s) {dup}; name them with label=spec")
    for spec in specs:
        if spec.tasks is not None and (missing := [i for i in ids if i not in spec.tasks]):
            raise ValueError(f"row {spec.label!r} ({spec.path}) is one checkpoint per task and has none for "
                             f"{missing}; it covers {list(spec.tasks)}: pass --ids among those")
    out = []
    for spec in specs:
        for env_id in ids:
            n = trials if trials is not None else PROTOCOL_TRIALS.get(env_id, 24)
            if seed_start + n > TRAIN_SEED_OFFSET:
                raise ValueError(f"evaluation seeds {seed_start}..{seed_start + n - 1} reach the training seeds "
                                 f"(demos are collected from {TRAIN_SEED_OFFSET}); lower --seed-start or --trials")
            for i in range(n):
                video = None
                if video_dir is not None and i == 0:
                    video = str(Path(video_dir) / f"{spec.label}__{env_id.split('/')[-1]}__seed{seed_start}.mp4")
                out.append(Trial(spec, env_id, seed_start + i, video))
    return out


_CACHE: dict[str, dict] = {"envs": {}, "policies": {}, "peak": {}}


def _worker_setup() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import torch

        torch.set_num_threads(1)  # one episode per core: intra-op threads would only fight each other
    except ImportError:
        pass


def _env(env_id: str, size: int):
    import gymnasium as gym

    import muse_envs  # noqa: F401  (registers the IDs in a fresh worker)

    key = (env_id, size)
    if key not in _CACHE["envs"]:
        _CACHE["envs"][key] = gym.make(env_id, image_size=size)
    return _CACHE["envs"][key]


def _policy(spec: PolicySpec, env_id: str, env):
    key = (spec, env_id) if spec.kind in ("expert", "expert-random", "oracle", "per-task") else (spec,)
    if key not in _CACHE["policies"]:
        _CACHE["policies"][key] = build_policy(spec, env, env_id)
    return _CACHE["policies"][key]


def video_frame(obs: dict, policy, scale: int = 4) -> np.ndarray:
    """The RGB frame, what the policy's pass 2 saw (the grounded or raw sensor images) and its generated
    token and description, side by side (for rollout videos)."""
    import cv2

    rgb = obs["rgb"]
    panels = [rgb]
    plan = getattr(policy, "last_plan", None)
    text = []
    if plan is not None:
        panels += [im for im in plan["images"]]
        if plan.get("token"):
            text.append(plan["token"])
        if plan.get("description"):
            text.append(plan["description"])
    row = np.concatenate([np.kron(p, np.ones((scale, scale, 1), np.uint8)) for p in panels], axis=1)
    band = np.full((32, row.shape[1], 3), 255, np.uint8)  # 32: keeps the height a multiple of 16 for H.264
    cv2.putText(band, " ".join(text) if text else "(no sensor token)", (6, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55,
                (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([row, band], axis=0)


class _quiet_fd2:
    """Send file descriptor 2 to /dev/null for the duration (C++ libraries write there directly)."""

    def __enter__(self):
        sys.stderr.flush()
        self.saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        os.close(null)

    def __exit__(self, *exc):
        os.dup2(self.saved, 2)
        os.close(self.saved)
        return False


def _chunk_peak_mb(spec: PolicySpec, policy) -> float | None:
    """Peak activation memory of one chunk (pass 1 + pass 2) of a MuseVLA-family policy with the three
    sensors available, measured once per worker with the allocator trace (``benchmarks.efficiency``); None
    for policies without a model."""
    if spec not in _CACHE["peak"]:
        cfg = getattr(policy, "cfg", None)
        if cfg is None or not hasattr(policy, "model"):
            _CACHE["peak"][spec] = None
        else:
            from benchmarks.efficiency import chunk_cost

            with _quiet_fd2():  # the profiler's C++ side prints start/stop lines on fd 2 in every worker
                row = chunk_cost(policy.model, spec.label, n_sensors=3, runs=1)
            _CACHE["peak"][spec] = round(row["chunk_peak_mb"], 3)
    return _CACHE["peak"][spec]


def run_trial(trial: Trial) -> dict:
    """Run one trial in this process (envs and policies are cached per worker); returns its record."""
    _worker_setup()  # every executor's workers come through here (a Ray task has no pool initializer)
    from benchmarks.rollout import run_episode

    spec = trial.policy
    env = _env(trial.env_id, spec.image_size)
    policy = _policy(spec, trial.env_id, env)
    policy.reseed(trial.seed)
    frames: list | None = [] if trial.video else None
    rec = run_episode(env, policy, trial.seed, frames=frames,
                      frame_fn=(lambda o: video_frame(o, policy)) if trial.video else None)
    if frames:
        import imageio

        Path(trial.video).parent.mkdir(parents=True, exist_ok=True)
        imageio.mimsave(trial.video, frames, fps=20)
    stats = rec.pop("policy_stats")
    model = getattr(policy, "model", None)
    params = int(sum(p.numel() for p in model.parameters())) if model is not None else None
    wall = rec.pop("wall_s")
    measured = {"wall_s": wall, "plan_ms_median": rec.pop("plan_ms_median"),
                "ms_per_step": round(1e3 * wall / max(rec["steps"], 1), 3),
                "chunk_peak_mb": _chunk_peak_mb(spec, policy)}
    out = {"harness": HARNESS_VERSION, "policy": spec.label, "policy_kind": spec.kind,
           "reference": spec.reference, "privileged": bool(getattr(policy, "privileged", False)),
           "checkpoint": spec.path, "checkpoint_sha256": spec.sha256, "params": params}
    out |= rec
    out |= {"tokens": stats.pop("tokens", []), "descriptions": stats.pop("descriptions", []),
            "policy_stats": stats, "video": trial.video, "measured": measured}
    return out


# --- executors --------------------------------------------------------------------------------------------
def _serial(trials: list[Trial], workers: int, address: str | None) -> Iterator[dict]:
    for t in trials:
        yield run_trial(t)


def _process(trials: list[Trial], workers: int, address: str | None) -> Iterator[dict]:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # spawn, not fork: a forked child would inherit the parent's GL and BLAS thread state
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        pending = {pool.submit(run_trial, t) for t in trials}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()


def _ray(trials: list[Trial], workers: int, address: str | None) -> Iterator[dict]:
    try:
        import ray
    except ImportError:
        raise ImportError("--executor ray needs Ray: pip install -e '.[ray]'") from None
    env_vars = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    started = not ray.is_initialized()
    if started:
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:  # a cluster's workers need the GL backend set; a local Ray's inherit this environment
            kw |= {"address": address, "runtime_env": {"env_vars": env_vars}}
        else:
            kw["num_cpus"] = workers
        ray.init(**kw)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_trial)
        pending = [remote.remote(t) for t in trials]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()


EXECUTORS = {"serial": _serial, "process": _process, "ray": _ray}


def git_commit() -> str | None:
    """HEAD of the checkout the harness runs from, with "-dirty" when tracked files differ from it."""
    here = Path(__file__).resolve().parent

    def git(*args):
        return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10, check=False)

    try:
        out = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def evaluate(trials: list[Trial], out: Path | None, executor: str = "serial", workers: int = 1,
             address: str | None = None, progress: bool = True) -> list[dict]:
    """Run every trial not yet in ``out``; append each record as it ends. Returns all records of
    ``trials`` (old and new)."""
    from tqdm import tqdm

    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {sorted(EXECUTORS)}, got {executor!r}")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    if executor == "serial" and workers != 1:
        executor = "process"
    if out is None:  # nothing kept: a throwaway file, so the loop below stays the one code path
        import tempfile

        tmp = tempfile.TemporaryDirectory()
        out = Path(tmp.name) / "results.jsonl"
    out = Path(out)
    old = load_records(out)
    wanted = {t.key: t for t in trials}
    have: dict[tuple, dict] = {}
    for rec in old:
        k = record_key(rec)
        if k in wanted:
            t = wanted[k]
            if rec.get("checkpoint_sha256") != t.policy.sha256:
                raise ValueError(f"{out}: row {k[0]!r} was measured with checkpoint "
                                 f"{str(rec.get('checkpoint_sha256'))[:12]}, this run passes "
                                 f"{str(t.policy.sha256)[:12]}: write to a new results file")
            have[k] = rec
    todo = [t for t in trials if t.key not in have]
    commit = git_commit()
    out.parent.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(trials), initial=len(trials) - len(todo), desc="eval", dynamic_ncols=True,
               disable=not progress)
    wins: dict[str, list[int]] = {}
    for rec in have.values():
        wins.setdefault(rec["policy"], []).append(int(rec["task_success"]))
    with out.open("a") as f:
        for rec in EXECUTORS[executor](todo, workers, address) if todo else ():
            k = record_key(rec)
            if k in have:  # an executor must never hand back a trial twice; refuse to write it twice
                raise RuntimeError(f"executor {executor} returned trial {k} twice")
            rec["git_commit"] = commit
            f.write(json.dumps(rec) + "\n")
            f.flush()
            os.fsync(f.fileno())
            have[k] = rec
            w = wins.setdefault(rec["policy"], [])
            w.append(int(rec["task_success"]))
            bar.set_postfix_str(f"{rec['policy']} task {np.mean(w):.0%} ({sum(w)}/{len(w)})")
            bar.update(1)
    bar.close()
    return [have[t.key] for t in trials]


def shipped_checkpoints(root: Path = Path("assets/checkpoints")) -> list[str]:
    """The checkpoint folders shipped in the repository (each a subfolder with a config.json)."""
    if not root.is_dir():
        return []
    return [str(p) for p in sorted(root.iterdir()) if (p / "config.json").is_file()]


def _common_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=1, help="episodes run side by side (a process pool when > 1)")
    p.add_argument("--executor", choices=sorted(EXECUTORS), default=None,
                   help="serial (default with 1 worker), process (default with more) or ray")
    p.add_argument("--address", default=None, help="Ray cluster address (--executor ray); default: a local Ray")
    p.add_argument("--videos", type=Path, default=None,
                   help="write the first trial of each (policy, ID) as an mp4 here: RGB, sensor image, token")
    p.add_argument("--tables", type=Path, default=None, help="also write the tables (md, csv, json) and the plot here")


def check_ids(p: argparse.ArgumentParser, ids: Iterable[str]) -> None:
    """Refuse (a usage error, exit 2) an env ID that is not registered."""
    if msg := env_ids_error(ids):
        p.error(msg)


def check_out(p: argparse.ArgumentParser, out: Path | None) -> None:
    """Refuse (a usage error) a results file eval cannot append to: a .gz name, or a folder."""
    if out is None:
        return
    if out.name.endswith(".gz"):
        p.error(f"--out {out}: eval appends plain JSON lines; write to a .jsonl file (gzip it afterwards: "
                "muse-bench table reads .jsonl.gz)")
    if out.is_dir():
        p.error(f"--out {out}: is a directory, expected a results file (e.g. {out / 'results.jsonl'})")


def _run(a, specs: list[PolicySpec], ids: list[str], trials: int | None) -> list[dict]:
    from benchmarks import tables

    plan = plan_trials(specs, ids, trials, getattr(a, "seed_start", 0), a.videos)
    executor = a.executor or ("process" if a.workers > 1 else "serial")
    t0 = time.perf_counter()
    recs = evaluate(plan, a.out, executor, a.workers, a.address)
    wall = time.perf_counter() - t0
    print(tables.render(recs))
    print(f"\n{len(recs)} episodes in {a.out} ({wall:.0f} s this run, executor {executor}, {a.workers} worker(s)); "
          f"rebuild the tables with: muse-bench table {a.out}")
    if a.tables is not None:
        for path in tables.write_all(recs, a.tables):
            print(f"wrote {path}")
    return recs


def main(argv: list[str] | None = None) -> None:
    """``muse-bench eval``."""
    p = argparse.ArgumentParser(prog="muse-bench eval", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policies", nargs="+", required=True, help="[label=]spec, see above")
    p.add_argument("--ids", nargs="+", default=list(BASE_IDS + MULTI_IDS))
    p.add_argument("--trials", type=int, default=None, help="trials per ID (default: the paper's 24 / 12)")
    p.add_argument("--seed-start", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/results.jsonl"))
    _common_args(p)
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    check_out(p, a.out)
    try:
        specs = [parse_policy(s) for s in a.policies]
        _run(a, specs, a.ids, a.trials)
    except (ValueError, OSError, ImportError) as e:  # bad seeds or results file, a bad checkpoint, missing packages
        p.error(str(e))


def main_job(argv: list[str] | None = None) -> None:
    """``muse-bench run``: the README's main job (the shipped checkpoints and both reference rows)."""
    p = argparse.ArgumentParser(
        prog="muse-bench run",
        description="The main job: every shipped checkpoint (assets/checkpoints) plus the two scripted reference "
                    "rows on the three base tasks, a few trials each, then Table 1. --full runs the paper's "
                    "protocol (24 trials per modality, 12 per multi-stage task) and every table.")
    p.add_argument("--full", action="store_true", help="the paper's protocol, base and multi-stage tasks")
    p.add_argument("--trials", type=int, default=3, help="trials per base task without --full (default 3)")
    p.add_argument("--checkpoints", type=Path, default=Path("assets/checkpoints"))
    p.add_argument("--out", type=Path, default=None,
                   help="results file (default runs/main_quick.jsonl, or runs/main_full.jsonl with --full)")
    _common_args(p)
    p.set_defaults(workers=2)
    a = p.parse_args(argv)
    ckpts = shipped_checkpoints(a.checkpoints)
    if not ckpts:
        p.error(f"no checkpoints under {a.checkpoints} (train them with bash benchmarks/train_suite.sh)")
    if a.out is None:
        a.out = Path("runs/main_full.jsonl" if a.full else "runs/main_quick.jsonl")
    check_out(p, a.out)
    try:
        specs = [parse_policy(c) for c in ckpts] + [parse_policy("expert"), parse_policy("expert-random")]
        if a.full:
            _run(a, specs, list(BASE_IDS + MULTI_IDS), None)
        else:
            _run(a, specs, list(BASE_IDS), a.trials)
    except (ValueError, OSError, ImportError) as e:
        p.error(str(e))


if __name__ == "__main__":
    main(sys.argv[1:])
