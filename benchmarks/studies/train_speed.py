"""What does each training speed lever buy? Training samples/s with and without the speed levers (issue 18
item 5, ``train.SpeedLevers``), side by side.

    python -m benchmarks.studies.train_speed --data data/pp_train.h5 --variant musevla --steps 30 --rounds 3
    python -m benchmarks.studies.train_speed --data data/demos_v5.h5 --variant musevla --encoder \
        assets/encoder/encoder.safetensors --each --lever outputs_only   # the suite's frozen-encoder path

Both settings are built once (data in memory, model, EMA copy, optimizer), then timed in alternating
blocks (old, new, old, new, ...) of ``--steps`` training steps after ``--warmup`` untimed ones, so a change
in the machine's load hits both alike; the 1-minute load average is printed with every block. A step is
the whole of ``train()``'s loop body: batch assembly (sensor images, random shift), forward, backward,
gradient clipping, the optimizer and the EMA update. ``--each`` also times every lever alone against the
old loop. One torch thread by default (the ``small`` preset's).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

from policies.musevla.config import PRESETS, VARIANTS


def _setup(variant: str, preset: str, data_path: Path, levers, tokenizer, overrides: dict):
    """Data, model, EMA and optimizer as ``train()`` builds them; with ``encoder_init`` and ``freeze_encoder``
    in ``overrides`` (``--encoder``: the shipped suite's recipe) the pretrained encoder is loaded, frozen and
    its tokens cached, so a step is the cached path's."""
    import torch

    from policies.musevla.config import VARIANTS, make_config
    from policies.musevla.model import MuseVLAModel
    from policies.musevla.train import init_encoder, make_ema, make_optimizer, prepare, set_normalisation

    cfg = make_config(preset, **(VARIANTS[variant] | overrides))
    data, tok, ds = prepare(data_path, cfg, tokenizer, cache_images=levers.cache_images)
    ds.close()
    torch.manual_seed(cfg.seed)
    model = MuseVLAModel(cfg).train()
    init_encoder(model, cfg, data)
    set_normalisation(model, data)
    ema = make_ema(model)
    opt = make_optimizer(model, cfg, fused=levers.fused_adamw)
    return {"cfg": cfg, "data": data, "model": model, "ema": ema, "opt": opt, "levers": levers,
            "rng": np.random.default_rng(cfg.seed), "step": 0, "tok": tok}


def _steps(s: dict, n: int) -> tuple[float, float]:
    """Run n steps of train()'s loop body; (seconds, mean sequence length the backbone saw)."""
    from policies.musevla.train import lr_at, make_batch, optimizer_step

    cfg, data, model, opt, lv = s["cfg"], s["data"], s["model"], s["opt"], s["levers"]
    seq = []
    t0 = time.perf_counter()
    for _ in range(n):
        idx = s["rng"].choice(data.train_idx, size=cfg.batch_size)
        batch = make_batch(cfg, data, idx, s["rng"], augment=True, trim_text=lv.trim_text)
        for g in opt.param_groups:
            g["lr"] = lr_at(s["step"], cfg)
        optimizer_step(model, opt, s["ema"], batch, s["step"], lv.foreach_ema, lv.outputs_only)
        s["step"] += 1
        n_img = batch["sensor_imgs"].shape[1] + 1
        seq.append(n_img * cfg.tokens_per_image + batch["instr_ids"].shape[1] + batch["gen_ids"].shape[1] + 1)
    return time.perf_counter() - t0, float(np.mean(seq))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench train-speed", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, type=Path, help="a demo file at the preset's image size")
    p.add_argument("--variant", default="musevla", choices=sorted(VARIANTS))
    p.add_argument("--preset", default="small", choices=sorted(PRESETS))
    p.add_argument("--steps", type=int, default=30, help="timed steps per block (default 30)")
    p.add_argument("--warmup", type=int, default=3, help="untimed steps before each block (default 3)")
    p.add_argument("--rounds", type=int, default=3, help="old/new block pairs (default 3)")
    p.add_argument("--batch-size", type=int, default=None, help="default: the preset's")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--each", action="store_true", help="also time each lever alone against the old loop, and the "
                   "new loop without each lever")
    p.add_argument("--lever", nargs="+", default=None, metavar="NAME",
                   help="with --each: only these levers (SpeedLevers field names)")
    p.add_argument("--encoder", type=Path, default=None,
                   help="a pretrained encoder (encoder.safetensors), kept frozen with its tokens cached as the "
                   "shipped suite trains (the old loop then caches the sensor images too: the frozen path needs "
                   "them)")
    a = p.parse_args(argv)
    if a.encoder is not None and not a.encoder.is_file():
        p.error(f"--encoder {a.encoder}: no such file")
    if not a.data.is_file():
        p.error(f"--data {a.data}: no such demonstration file")
    for name in ("steps", "rounds", "threads"):
        if getattr(a, name) < 1:
            p.error(f"--{name} must be >= 1, got {getattr(a, name)}")
    if a.warmup < 0 or (a.batch_size is not None and a.batch_size < 1):
        p.error("--warmup must be >= 0 and --batch-size >= 1")
    import torch

    from policies.musevla.train import SLOW, SpeedLevers

    names = [f.name for f in dataclasses.fields(SpeedLevers)]
    if a.lever is not None and (not a.each or set(a.lever) - set(names)):
        p.error(f"--lever needs --each and names from {names}, got {a.lever}")
    torch.set_num_threads(a.threads)
    over = {} if a.batch_size is None else {"batch_size": a.batch_size}
    old = SLOW
    if a.encoder is not None:
        over |= {"encoder_init": str(a.encoder), "freeze_encoder": True}
        old = dataclasses.replace(SLOW, cache_images=True)
    settings = {"old": old, "new": SpeedLevers()}
    if a.each:
        for f in dataclasses.fields(SpeedLevers):
            if getattr(old, f.name) or (a.lever is not None and f.name not in a.lever):
                continue
            settings[f"old+{f.name}"] = dataclasses.replace(old, **{f.name: True})
            settings[f"new-{f.name}"] = dataclasses.replace(SpeedLevers(), **{f.name: False})
    t0 = time.perf_counter()
    built, tok = {}, None
    for name, lv in settings.items():
        try:  # a corrupt demo file or one at another image size (DemoDataError / ValueError): a usage error
            built[name] = _setup(a.variant, a.preset, a.data, lv, tok, over)
        except (ValueError, OSError) as e:
            p.error(str(e))
        tok = built[name]["tok"]
    cfg = built["old"]["cfg"]
    print(f"{a.variant} ({a.preset}, batch {cfg.batch_size}, {a.threads} thread(s), torch {torch.__version__}) "
          f"on {a.data}: {len(built['old']['data'].train_idx)} training steps in memory; setup "
          f"{time.perf_counter() - t0:.0f} s", flush=True)
    rates: dict[str, list[float]] = {k: [] for k in settings}
    for r in range(a.rounds):
        for name, s in built.items():
            _steps(s, a.warmup)
            sec, seq = _steps(s, a.steps)
            rate = a.steps * cfg.batch_size / sec
            rates[name].append(rate)
            print(f"round {r + 1} {name:>18}: {rate:6.1f} samples/s ({1000 * sec / a.steps:.0f} ms/step, "
                  f"sequence {seq:.1f} tokens) load {os.getloadavg()[0]:.2f}", flush=True)
    base = float(np.median(rates["old"]))
    for name, v in rates.items():
        print(f"median {name:>18}: {np.median(v):6.1f} samples/s (range {min(v):.1f}-{max(v):.1f}), "
              f"x{np.median(v) / base:.2f} of old", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
