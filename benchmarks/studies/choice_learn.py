"""Can the backbone learn the choice at all? MuseVLA trained on the choice alone, read on new scenes (issue 28
item 6: is the thermal choice lost to the action loss's competition, or is it out of this backbone's reach?).

    python -m benchmarks.studies.choice_learn --data data/demos_v5_prefix.h5 \\
        --ids MuseEnvs/ThermalPickPlace-v0 --steps 4000 --eval-at 500 1000 2000 4000
    python -m benchmarks.studies.choice_learn --data data/demos_v5_prefix.h5 --set pointer_weight=0.1

The recipe's model (``small``, MuseVLA, the frozen pretrained encoder, ``--set`` overrides as
``muse-bench train --set``) is trained on the file's rows of ``--ids`` with every row choice-only: the text
losses (sensor token, description), the aux pixel and, with ``pointer_weight``, the pointer. The action
loss is off (``action_valid`` false on every row), so nothing competes for the backbone and the cognition
token but the choice. At each ``--eval-at`` step the raw (not EMA) weights are read by
:func:`benchmarks.studies.target_probe.probe` on new scenes (selection seeds from ``--seed-start``): how
often the aux head's pixel, and the pointer's cell, is nearest a target, per subtask. The same probe on
scenes it trained on (``--train-seed-start``, e.g. 600000 for the prefixes) says whether it learnt the rule
or the scenes.

What it costs: no action expert, no EMA and no validation passes. Side by side on the 2-core machine (three
one-thread processes sharing it) a choice-only step took 0.69 s and a full `plan` training step 1.69 s
(2026-12-24). It trains no policy that acts: a probe, not a benchmark row. ``--save DIR`` keeps the last
step's weights as a checkpoint, the first phase of a two-phase recipe: ``muse-bench train ... --set
init_weights=DIR`` then trains the whole recipe from that backbone (its action expert untrained).

    python -m benchmarks.studies.choice_learn --data data/th_pre2400.h5 --set pointer_weight=0.1 \
        --steps 2000 --eval-at 2000 --save runs/choice_first/s0
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

DEFAULT_ENCODER = "assets/encoder/encoder.safetensors"


def build(data: Path, ids: list[str], overrides: dict[str, object], preset: str = "small", seed: int = 0,
          encoder: str = DEFAULT_ENCODER, progress: bool = False, variant: str = "musevla"):
    """(policy, train data, optimizer) for a choice-only training of ``variant`` (a MuseVLA-family row: the
    same phase 1 for every row of a table); the encoder frozen and its tokens cached."""
    from policies.musevla.config import VARIANTS, make_config
    from policies.musevla.policy import MuseVLAPolicy
    from policies.musevla.train import init_encoder, make_optimizer, prepare, set_normalisation

    over = {"chunk_labels": "plan", "freeze_encoder": bool(encoder), "encoder_init": encoder, "seed": seed,
            "threads": 1} | overrides
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose from {sorted(VARIANTS)}")
    cfg = make_config(preset, **(VARIANTS[variant] | over))
    d, tokenizer, ds = prepare(data, cfg, None, ids, seed=seed, cache_images=True)
    ds.close()
    policy = MuseVLAPolicy(cfg, tokenizer=tokenizer)
    init_encoder(policy.model, cfg, d, progress)
    set_normalisation(policy.model, d)
    return policy, d, make_optimizer(policy.model, cfg)


def train_steps(policy, data, opt, steps: int, rng: np.random.Generator, start: int = 0) -> list[dict]:
    """``steps`` choice-only steps (batch_size rows of the training split each, augmented as in training,
    the recipe's learning-rate schedule); returns the logged terms per step."""
    from policies.musevla.train import lr_at, make_batch, optimizer_step

    model, cfg = policy.model, policy.cfg
    model.train()
    logs = []
    for step in range(start, start + steps):
        idx = rng.choice(data.train_idx, size=cfg.batch_size)
        batch = make_batch(cfg, data, idx, rng, augment=True)
        batch["action_valid"] = torch.zeros(len(idx), dtype=torch.bool)  # every row choice-only
        for g in opt.param_groups:
            g["lr"] = lr_at(step, cfg)
        logs.append(optimizer_step(model, opt, None, batch, step)[1])  # no EMA: the raw weights are probed
    model.eval()
    return logs


def evaluate(policy, env_ids: list[str], seeds: range, by_subtask: bool = True) -> list[dict]:
    """:func:`benchmarks.studies.target_probe.summary` per ID (and per subtask kind), each with its ``group``."""
    import gymnasium as gym

    import muse_envs  # noqa: F401
    from benchmarks.studies.target_probe import groups, probe, summary

    out = []
    for env_id in env_ids:
        env = gym.make(env_id, sensors="all", image_size=policy.cfg.image_size)
        try:
            rows = [probe(policy, env, s) for s in seeds]
        finally:
            env.close()
        out += [{"group": name} | summary(rs) for name, rs in groups(env_id, rows, by_subtask)]
    return out


def save(policy, folder: Path, data: Path, encoder: str, log: list[dict]) -> Path:
    """The choice-only weights as a policy checkpoint (raw weights, no EMA; ``log`` its probe steps' losses),
    its data_hash naming the demo file and the encoder: what ``init_weights`` starts a full training from."""
    from policies.musevla.pretrain import encoder_file_sha256
    from policies.musevla.train import run_data_hash

    dhash = run_data_hash(data, encoder_sha=encoder_file_sha256(encoder) if encoder else "")
    policy.model.eval()
    return policy.save(folder, train_log=log, data_hash=dhash)


def main(argv: list[str] | None = None) -> None:
    from benchmarks.harness import check_ids
    from policies.musevla.train import _config_override

    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.choice_learn", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, type=Path)
    p.add_argument("--ids", nargs="+", default=["MuseEnvs/ThermalPickPlace-v0"],
                   help="the IDs whose rows train, and the probe's IDs")
    p.add_argument("--variant", default="musevla",
                   help="the row whose phase 1 this is (policies.musevla.config.VARIANTS), default musevla")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", type=_config_override,
                   help="config overrides, as muse-bench train --set (e.g. pointer_weight=0.1)")
    p.add_argument("--steps", type=int, default=4000, help="the schedule's length (the learning rate's cosine)")
    p.add_argument("--eval-at", nargs="+", type=int, default=[500, 1000, 2000, 4000])
    p.add_argument("--seeds", type=int, default=48, help="new scenes per probe")
    p.add_argument("--seed-start", type=int, default=50_000)
    p.add_argument("--train-seed-start", type=int, default=None,
                   help="also probe this many trained scenes from here (600000: the prefixes' seeds)")
    p.add_argument("--encoder", default=DEFAULT_ENCODER, help="pretrained encoder, frozen ('' = from scratch, trained)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save", type=Path, default=None,
                   help="write the last step's weights here as a checkpoint (a new folder): the init_weights "
                        "of a two-phase recipe")
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    if not a.data.is_file():
        p.error(f"--data {a.data}: no such file")
    if a.encoder and not Path(a.encoder).is_file():
        p.error(f"--encoder {a.encoder}: no such file")
    if a.save is not None and a.save.exists():
        p.error(f"--save {a.save}: exists; name a new folder")
    bad = [s for s in a.eval_at if not 0 < s <= a.steps]
    if bad:
        p.error(f"--eval-at {bad}: each must be in 1..--steps ({a.steps})")
    over = dict(a.set) | {"steps": a.steps}  # the schedule the learning rate follows
    torch.set_num_threads(1)
    torch.manual_seed(a.seed)
    try:
        policy, data, opt = build(a.data, a.ids, over, seed=a.seed, encoder=a.encoder, progress=True,
                                  variant=a.variant)
    except (ValueError, TypeError) as e:  # a bad --set value, a demo file without these IDs or plans
        p.error(str(e))
    rng = np.random.default_rng(a.seed)
    print(f"choice-only training on {len(data.train_idx)} rows of {a.ids}; overrides {over}")
    print("| step | minutes | scenes | group | aux head right | pointer right | pointer on its label cell | chance |\n"
          "|---|---|---|---|---|---|---|---|")
    done, t0, log = 0, time.time(), []
    bar = tqdm(total=max(a.eval_at), desc="choice-only", dynamic_ncols=True)
    for stop in sorted(set(a.eval_at)):
        logs = train_steps(policy, data, opt, stop - done, rng, start=done)
        bar.update(stop - done)
        done = stop
        minutes = (time.time() - t0) / 60
        probes = [("new", range(a.seed_start, a.seed_start + a.seeds))]
        if a.train_seed_start is not None:
            probes.append(("trained", range(a.train_seed_start, a.train_seed_start + a.seeds)))
        for label, seeds in probes:
            for r in evaluate(policy, a.ids, seeds):
                ptr = "-" if r["pointer"] is None else f"{r['pointer']}/{r['n']}"
                bar.write(f"| {stop} | {minutes:.1f} | {label} | {r['group']} | {r['aux']}/{r['n']} | {ptr} | "
                          f"{r['label_cell']}/{r['label_cell_n']} | {100 * r['chance']:.0f}% |")
        last = {k: float(np.mean([t[k] for t in logs[-50:] if k in t])) for k in logs[-1]}
        bar.write("  losses over the last 50 steps: " + ", ".join(f"{k} {v:.4f}" for k, v in last.items()))
        log.append({"step": stop, "wall_s": round(time.time() - t0, 1), "phase": "choice-only"} | last)
        policy.model.train()
    bar.close()
    if a.save is not None:
        save(policy, a.save, a.data, a.encoder, log)
        print(f"saved the choice-only weights (step {done}) to {a.save}")


if __name__ == "__main__":
    main()
