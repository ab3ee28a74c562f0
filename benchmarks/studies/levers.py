"""Which recipe lever buys closed-loop success, and at what budget? One variant trained with each named recipe
and training seed on one demo file, snapshots kept along one schedule, every snapshot rolled out on
selection seeds (below the demo seeds, never a reported seed): a learning curve per lever (issue 28).

    python -m benchmarks.studies.levers --data data/pp_plan.h5 --out runs/levers --variant musevla-rgb \\
        --ids MuseEnvs/PickPlace-v0 --recipes path plan plan+positions --seeds 0 1 --steps 6000 \\
        --snapshot-every 2000 --trials 40 --seed-start 50000
    python -m benchmarks.studies.levers ... --no-train      # roll out only the snapshots already written
    python -m benchmarks.studies.levers --data data/agg.h5 --recipes plan --name plan+dagger1 ...  # other data
    python -m benchmarks.studies.levers --table runs/levers/episodes.jsonl    # the table from the lines
    python -m benchmarks.studies.levers --table runs/levers/episodes.jsonl --plot results/curve.png

Every recipe is the ``small`` preset (the shipped suite's, from the frozen pretrained encoder unless
``--encoder`` is empty; ``plan+finetune`` fine-tunes that encoder instead) plus its overrides (``RECIPES``),
with the same data, steps, batch and training seeds; only the lever differs. Trainings run ``--lanes`` at a
time (one torch thread each), each resumable (``muse-bench train`` into ``OUT/<recipe>/s<seed>``, its
snapshots in ``...s<seed>.snapshots/step_N``); the rollouts go through the harness (``OUT/episodes.jsonl``,
resumable, one line per episode, row label ``<recipe>/s<seed>@<step>``). The table: per recipe and budget, successes pooled over the training seeds
with the Wilson 95 % interval, each seed's count, and Fisher's exact p against the first recipe at the
same budget.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.records import load_records
from benchmarks.stats import fisher_exact, wilson_interval

# name -> overrides of the small preset (muse-bench train --set); "path" is the shipped suite's recipe.
RECIPES: dict[str, dict[str, object]] = {
    "path": {},
    "plan": {"chunk_labels": "plan"},
    "plan+positions": {"chunk_labels": "plan", "state_input": "positions", "wrist_targets": "measured"},
    "plan+no_velocity": {"chunk_labels": "plan", "state_input": "no_velocity"},
    "plan+shift": {"chunk_labels": "plan", "shift_copies": 4},
    "plan+positions+shift": {"chunk_labels": "plan", "state_input": "positions", "wrist_targets": "measured",
                             "shift_copies": 4},
    # The pretrained encoder fine-tuned with the rest instead of frozen (its shift augmentation on, about
    # twice the cost per step): does the thermal target reach the cognition token (target_probe)?
    "plan+finetune": {"chunk_labels": "plan", "freeze_encoder": False},
    # scene prefixes (collect --prefix-steps) as 16 choice-only rows on top of every batch of 64 demo rows
    "plan+choice": {"chunk_labels": "plan", "choice_rows": 16},
    # the cognition token points at the target's cell (config pointer_weight): one cell, not a mean pixel
    "plan+pointer": {"chunk_labels": "plan", "pointer_weight": 0.1},
    "plan+choice+pointer": {"chunk_labels": "plan", "choice_rows": 16, "pointer_weight": 0.1},
    # and the action expert reads the aux head's target estimate (config expert_target)
    "plan+choice+pointer+target": {"chunk_labels": "plan", "choice_rows": 16, "pointer_weight": 0.1,
                                   "expert_target": True},
    # the estimate, with a state that cannot tell the motion under way (no velocities, no commanded pose)
    "plan+positions+choice+pointer+target": {"chunk_labels": "plan", "state_input": "positions",
                                             "wrist_targets": "measured", "choice_rows": 16,
                                             "pointer_weight": 0.1, "expert_target": True},
    # and half the rows' expert without the cognition feature (config expert_cog_dropout)
    "plan+choice+pointer+target+drop": {"chunk_labels": "plan", "choice_rows": 16, "pointer_weight": 0.1,
                                        "expert_target": True, "expert_cog_dropout": 0.5},
    # the chunk's x, y from the estimate's table point (wrist_targets="target"): it moves with the estimate
    "plan+choice+pointer+anchor": {"chunk_labels": "plan", "choice_rows": 16, "pointer_weight": 0.1,
                                   "expert_target": True, "wrist_targets": "target"},
    # the same from where the target stood when its stage began (wrist_targets="target_start")
    "plan+choice+pointer+anchor_start": {"chunk_labels": "plan", "choice_rows": 16, "pointer_weight": 0.1,
                                         "expert_target": True, "wrist_targets": "target_start"},
}
LABEL = re.compile(r"^(?P<recipe>[^/]+)/s(?P<seed>\d+)@(?P<step>\d+)$")


def run_dir(out: Path, recipe: str, seed: int) -> Path:
    return out / recipe / f"s{seed}"


def row_name(a, recipe: str) -> str:
    """The rows' label and run folder of ``recipe`` in this study: ``--name`` if given, else the recipe."""
    return a.name or recipe


def train_command(data: Path, out: Path, variant: str, recipe: str, seed: int, steps: int, snapshot_every: int,
                  encoder: str, name: str | None = None, init: str = "") -> list[str]:
    """The training of ``recipe``'s overrides with ``seed``, into the run folder of ``name`` (default: the
    recipe's own); ``init``: a checkpoint folder pattern, ``{seed}`` filled in, whose weights it starts from
    (config ``init_weights``: a two-phase recipe's second phase)."""
    cmd = [sys.executable, "-m", "policies.musevla.train", "--policy", variant, "--config", "small", "--data",
           str(data), "--out", str(run_dir(out, name or recipe, seed)), "--steps", str(steps), "--seed", str(seed),
           "--threads", "1", "--snapshot-every", str(snapshot_every)]
    over = dict(RECIPES[recipe])
    frozen = bool(over.pop("freeze_encoder", True))  # a train flag, not a --set: --encoder decides it there
    if encoder:
        cmd += ["--encoder", encoder] + (["--freeze-encoder"] if frozen else [])
    if init:
        over["init_weights"] = init.format(seed=seed)
    sets = [f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in over.items()]  # --set reads JSON
    return cmd + (["--set", *sets] if sets else [])


def _finished(folder: Path, steps: int) -> bool:
    from policies.checkpoint import CheckpointError, read_checkpoint

    try:
        log = read_checkpoint(folder).train_log
    except (CheckpointError, OSError, ValueError):
        return False
    return bool(log) and log[-1]["step"] >= steps


def train_all(jobs: list[tuple[str, int]], a) -> None:
    """Run the trainings ``lanes`` at a time; each writes its own log beside its run folder."""
    todo = [j for j in jobs if not _finished(run_dir(a.out, row_name(a, j[0]), j[1]), a.steps)]
    running: list[tuple[subprocess.Popen, tuple[str, int], object]] = []
    while todo or running:
        while todo and len(running) < a.lanes:
            recipe, seed = todo.pop(0)
            folder = run_dir(a.out, row_name(a, recipe), seed)
            folder.parent.mkdir(parents=True, exist_ok=True)
            log = open(folder.parent / f"s{seed}.log", "a")
            cmd = train_command(a.data, a.out, a.variant, recipe, seed, a.steps, a.snapshot_every, a.encoder,
                                row_name(a, recipe), a.init)
            print(f"train {recipe} seed {seed}: {' '.join(cmd[1:])}", flush=True)
            running.append((subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), (recipe, seed), log))
        time.sleep(5)
        for p, job, log in list(running):
            if p.poll() is not None:
                log.close()
                running.remove((p, job, log))
                if p.returncode != 0:
                    raise RuntimeError(f"training {job} failed (exit {p.returncode}); see its log in {a.out}")


def snapshots(out: Path, recipe: str, seed: int) -> list[tuple[int, Path]]:
    folder = run_dir(out, recipe, seed)
    snaps = sorted((folder.parent / f"{folder.name}.snapshots").glob("step_*"))
    return [(int(p.name.split("_")[1]), p) for p in snaps if (p / "config.json").is_file()]


def _cells(recs: list[dict]) -> dict[tuple[str, int], dict[int, dict[str, list[int]]]]:
    """(recipe, step) -> training seed -> env ID -> [successes, trials] of the study's episode lines."""
    cells: dict[tuple[str, int], dict[int, dict[str, list[int]]]] = {}
    for r in recs:
        m = LABEL.match(r["policy"])
        if not m:
            continue
        c = cells.setdefault((m["recipe"], int(m["step"])), {}).setdefault(int(m["seed"]), {})
        c = c.setdefault(r.get("env_id", ""), [0, 0])
        c[0] += bool(r["task_success"])
        c[1] += 1
    return cells


def _pooled(seeds: dict[int, dict[str, list[int]]], env_id: str | None = None) -> tuple[int, int]:
    ks = [v for per in seeds.values() for e, v in per.items() if env_id in (None, e)]
    return sum(v[0] for v in ks), sum(v[1] for v in ks)


def table(recs: list[dict]) -> str:
    """The learning-curve table of the episode lines (module docstring); with several env IDs, a column of
    each ID's successes pooled over the training seeds."""
    cells = _cells(recs)
    recipes = list(dict.fromkeys(k[0] for k in cells))
    steps = sorted({k[1] for k in cells})
    ids = sorted({e for seeds in cells.values() for per in seeds.values() for e in per})
    short = [e.split("/")[-1].removesuffix("-v0") for e in ids] if len(ids) > 1 else []
    base = recipes[0] if recipes else None
    lines = ["| recipe | steps | task success (pooled) | 95% CI | per training seed | "
             + "".join(f"{n} | " for n in short) + f"p vs {base} |",
             "|---|---:|---|---|---|" + "---|" * len(short) + "---:|"]
    for rec in recipes:
        for st in steps:
            if (rec, st) not in cells:
                continue
            seeds = cells[(rec, st)]
            k, n = _pooled(seeds)
            lo, hi = wilson_interval(k, n)
            per = ", ".join("s{} {}/{}".format(s, *_pooled({s: e})) for s, e in sorted(seeds.items()))
            by_id = "".join("{}/{} | ".format(*_pooled(seeds, e)) for e in ids) if short else ""
            p = ""
            if rec != base and (base, st) in cells:
                bk, bn = _pooled(cells[(base, st)])
                p = f"{fisher_exact(k, n - k, bk, bn - bk):.3g}"
            lines.append(f"| {rec} | {st} | {k}/{n} ({100 * k / max(n, 1):.0f}%) | {100 * lo:.0f}-{100 * hi:.0f}% | "
                         f"{per} | {by_id}{p} |")
    return "\n".join(lines)


def plot(recs: list[dict], path: Path, title: str = "") -> Path:
    """The learning curve as a PNG: per recipe, task success pooled over its training seeds against the
    training step with the Wilson 95 % interval, and each seed's own rate as small markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = _cells(recs)
    fig, ax = plt.subplots(figsize=(8.6, 3.8))
    for rec in dict.fromkeys(k[0] for k in cells):
        steps = sorted(st for r, st in cells if r == rec)
        pooled = [_pooled(cells[(rec, st)]) for st in steps]
        rate = [100 * k / n for k, n in pooled]
        ci = [wilson_interval(k, n) for k, n in pooled]
        err = [[r - 100 * lo for r, (lo, _) in zip(rate, ci)], [100 * hi - r for r, (_, hi) in zip(rate, ci)]]
        line = ax.errorbar(steps, rate, yerr=err, marker="o", capsize=3, label=f"{rec} (pooled, 95% CI)")
        for seed in sorted({s for st in steps for s in cells[(rec, st)]}):
            pts = [(st, _pooled({seed: cells[(rec, st)][seed]})) for st in steps if seed in cells[(rec, st)]]
            ax.plot([st for st, _ in pts], [100 * k / n for _, (k, n) in pts], linestyle=":", marker="x",
                    color=line[0].get_color(), alpha=0.6)  # one legend entry per recipe, not per seed
    ax.set_xlabel("training steps (batch 64)")
    ax.set_ylabel("task success (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.plot([], [], linestyle=":", marker="x", color="grey", alpha=0.6, label="each training seed")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)  # beside the axes
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.levers", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--table", type=Path, nargs="+", default=None, help="only print the table of these lines")
    p.add_argument("--plot", type=Path, default=None, help="also draw the learning curve into this PNG")
    p.add_argument("--title", default="", help="the plot's title")
    p.add_argument("--data", type=Path, help="the demo file every recipe trains on")
    p.add_argument("--out", type=Path, default=Path("runs/levers"))
    p.add_argument("--variant", default="musevla-rgb")
    p.add_argument("--ids", nargs="+", default=["MuseEnvs/PickPlace-v0"])
    p.add_argument("--recipes", nargs="+", default=["path", "plan"], choices=list(RECIPES))
    p.add_argument("--name", default="",
                   help="the row label and run folder of the one recipe in --recipes (default: the recipe's name): "
                        "the same overrides on other data, e.g. --recipes plan --name plan+dagger1 --data AGG")
    p.add_argument("--init", default="",
                   help="start each training from this checkpoint folder ({seed}: the training seed), e.g. "
                        "choice_learn --save's: the second phase of a two-phase recipe; needs --name")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1], help="training seeds")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--snapshot-every", type=int, default=2000)
    p.add_argument("--trials", type=int, default=40, help="rollouts per ID and snapshot")
    p.add_argument("--seed-start", type=int, default=50000, help="first selection seed (never a reported one)")
    p.add_argument("--lanes", type=int, default=2, help="trainings at a time (one thread each)")
    p.add_argument("--workers", type=int, default=2, help="rollout processes")
    p.add_argument("--no-train", action="store_true",
                   help="train nothing: roll out the snapshots already there (a study cut short, resumed later)")
    p.add_argument("--encoder", default="assets/encoder/encoder.safetensors",
                   help="the frozen pretrained encoder every recipe starts from ('' to train from scratch)")
    a = p.parse_args(argv)
    if a.table:
        recs = [r for f in a.table for r in load_records(f, resume=False)]
        print(table(recs))
        if a.plot:
            print(f"plot: {plot(recs, a.plot, a.title)}")
        return
    if a.data is None or not a.data.is_file():
        p.error(f"--data {a.data}: no such demo file")
    if min(a.steps, a.snapshot_every, a.trials, a.lanes, a.workers) < 1 or a.steps % a.snapshot_every:
        p.error("--steps, --snapshot-every, --trials, --lanes and --workers must be >= 1, and --steps a multiple "
                "of --snapshot-every")
    if a.encoder and not Path(a.encoder).is_file():
        p.error(f"--encoder {a.encoder}: no such file")
    if a.name and (len(a.recipes) != 1 or not re.fullmatch(r"[A-Za-z0-9_.+-]+", a.name)):
        p.error(f"--name {a.name!r}: names one recipe's rows (give one --recipes), in letters, digits and _.+-")
    if a.init and not a.name:
        p.error("--init needs --name: rows started from other weights are another recipe's rows")
    if a.init:
        try:
            folders = [Path(a.init.format(seed=s)) for s in a.seeds]
        except (KeyError, IndexError, ValueError) as e:
            p.error(f"--init {a.init!r}: a folder pattern with at most {{seed}} in it ({e})")
        missing = [f for f in folders if not f.is_dir()]
        if missing:
            p.error(f"--init: no checkpoint folder {missing[0]}")
    jobs = [(r, s) for s in a.seeds for r in a.recipes]  # seed-major: every recipe's first seed comes first
    if not a.no_train:
        train_all(jobs, a)
    from benchmarks.harness import evaluate, parse_policy, plan_trials

    specs = [parse_policy(f"{row_name(a, r)}/s{s}@{st}={path}") for r, s in jobs
             for st, path in snapshots(a.out, row_name(a, r), s)]
    out = a.out / "episodes.jsonl"
    try:
        recs = evaluate(plan_trials(specs, a.ids, a.trials, a.seed_start), out, workers=a.workers)
    except ValueError as e:
        p.error(str(e))
    print(table(recs))
    if a.plot:
        print(f"plot: {plot(recs, a.plot, a.title)}")


if __name__ == "__main__":
    main()
