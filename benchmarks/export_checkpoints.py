"""Export trained checkpoints as the shipped ones: float16 weights, same config, tokenizer and loss log.

    python -m benchmarks.export_checkpoints --runs runs/small --out assets/checkpoints

Every ``<runs>/<variant>/`` that is a complete checkpoint (``policies.read_checkpoint`` validates it whole)
is written to ``<out>/<variant>/`` with its floating-point tensors cast to float16, which halves the
repository cost (about 4.5 MB per variant instead of 9). Loading casts them back: ``load_state_dict``
copies into the float32 model, so the shipped checkpoint is what the benchmark evaluates. A variant whose
run did not finish (its ``.done`` marker missing) is skipped and named.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from policies.checkpoint import read_checkpoint, save_checkpoint


def export(src: Path, dst: Path) -> Path:
    import torch

    ck = read_checkpoint(src)
    tensors = {k: (v.to(torch.float16) if v.is_floating_point() else v) for k, v in ck.tensors.items()}
    return save_checkpoint(dst, ck.policy, ck.config, tensors, tokenizer_json=ck.tokenizer_json,
                           train_log=ck.train_log, data_hash=ck.data_hash)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench export-checkpoints", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=Path, default=Path("runs/small"), help="folder of training runs (train_suite.sh)")
    p.add_argument("--out", type=Path, default=Path("assets/checkpoints"))
    a = p.parse_args(argv)
    if not a.runs.is_dir():
        p.error(f"--runs {a.runs}: no such directory of training runs")
    if a.out.exists() and not a.out.is_dir():
        p.error(f"--out {a.out}: is a file, expected a folder for the exported checkpoints")
    folders = sorted(x for x in a.runs.iterdir() if x.is_dir() and not x.name.endswith(".train"))
    if not folders:
        p.error(f"--runs {a.runs}: holds no run folders to export")
    for folder in folders:
        if not (a.runs / f"{folder.name}.done").exists():
            print(f"skip {folder.name}: its run has not finished ({folder.name}.done missing)")
            continue
        try:
            out = export(folder, a.out / folder.name)
        except (ValueError, OSError) as e:  # CheckpointError: a run folder that is not a valid checkpoint
            p.error(str(e))
        size = sum(f.stat().st_size for f in out.iterdir())
        print(f"{folder.name}: {size / 2**20:.1f} MiB -> {out}")


if __name__ == "__main__":
    main()
