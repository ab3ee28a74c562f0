"""What each checkpoint's training was: steps, minutes, final losses and data, from its own files.

    muse-bench training assets/checkpoints            # every checkpoint folder under it
    muse-bench training runs/curve/musevla_4000 ...   # or named folders

Every figure is read from the checkpoint (``config.json`` and ``train_log.jsonl``, validated whole by
``policies.read_checkpoint``): the step count and budget, the training wall time (``wall_s`` of the last
log line, the run's own clock, summed over resumes), the last logged training and validation losses, and
the data hash, so a table of training times and losses can always be re-derived. Loss names depend on the
row: the DiT rows' ``action`` is an MSE on the clean chunk, the flow rows' an MSE on the flow velocity, so
action losses compare within a head, not across heads.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from benchmarks.harness import shipped_checkpoints
from policies.checkpoint import CONFIG_FILE, read_checkpoint

LOSSES = ("sensor", "target", "action", "aux", "pointer", "ki_tokens")


def summarise(folder: Path) -> dict[str, Any]:
    ck = read_checkpoint(folder)
    last = ck.train_log[-1] if ck.train_log else {}
    cfg = ck.config
    row: dict[str, Any] = {"folder": str(folder), "policy": ck.policy,
                           "sensor_input": cfg.get("sensor_input"), "action_head": cfg.get("action_head"),
                           "steps": last.get("step"), "budget": cfg.get("steps"),
                           "minutes": None if last.get("wall_s") is None else last["wall_s"] / 60,
                           "data_hash": ck.data_hash}
    for k in LOSSES:
        row[f"train_{k}"] = last.get(k)
        row[f"val_{k}"] = last.get(f"val_{k}")
    return row


def folders(paths: list[Path]) -> list[Path]:
    """Each path that is a checkpoint folder, else its checkpoint subfolders (sorted)."""
    out = []
    for p in paths:
        if not p.is_dir():
            raise ValueError(f"{p}: no such directory")
        if (p / CONFIG_FILE).is_file():
            out.append(p)
        else:
            subs = [Path(x) for x in shipped_checkpoints(p)]
            if not subs:
                raise ValueError(f"{p}: neither a checkpoint folder nor a folder of them")
            out += subs
    return out


def markdown(rows: list[dict[str, Any]]) -> str:
    def f(x, fmt=".4f"):
        return "-" if x is None else format(x, fmt)

    head = ("| checkpoint | sensor input | head | steps | minutes | " + " | ".join(f"val {k}" for k in LOSSES)
            + " | data |")
    out = [head, "|" + "---|" * (6 + len(LOSSES))]
    for r in rows:
        steps = f"{r['steps']}/{r['budget']}" if r["steps"] is not None else "-"
        out.append(f"| {Path(r['folder']).name} | {r['sensor_input'] or '-'} | {r['action_head'] or '-'} | {steps} | "
                   f"{f(r['minutes'], '.1f')} | " + " | ".join(f(r[f'val_{k}']) for k in LOSSES)
                   + f" | {(r['data_hash'] or '-')[:12]} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench training", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", type=Path, nargs="+", help="checkpoint folders, or folders holding them")
    a = p.parse_args(argv)
    try:
        rows = [summarise(x) for x in folders(a.paths)]
    except ValueError as e:
        p.error(str(e))
    print(markdown(rows))


if __name__ == "__main__":
    main()
