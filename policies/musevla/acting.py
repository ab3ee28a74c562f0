"""A trained MuseVLA checkpoint with other acting settings (``ACTING_FIELDS``), written as a new checkpoint.

    python -m policies.musevla.acting --from runs/x/s0.snapshots/step_0004000 --out runs/x/s0_snap \\
        --set anchor_snap=true

The weights, tokenizer, loss log and data hash are copied unchanged (the folder is read whole and checked
first); only fields that acting alone reads may change (``exec_steps``, ``infer_steps``, ``anchor_snap``),
each value JSON (``true``, ``8``). Anything the weights were trained with is refused, as is an ``--out``
that would overwrite ``--from``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from policies.checkpoint import CheckpointError, config_from_dict, read_checkpoint, save_checkpoint
from policies.musevla.config import ACTING_FIELDS, MuseVLAConfig


def with_acting(src: str | Path, dst: str | Path, overrides: dict[str, object]) -> Path:
    """Write ``dst``: the checkpoint ``src`` with its config's acting fields set from ``overrides``."""
    bad = sorted(set(overrides) - set(ACTING_FIELDS))
    if bad:
        raise ValueError(f"{', '.join(bad)}: not an acting setting (only {', '.join(ACTING_FIELDS)} may change "
                         "on a trained checkpoint; the others are what its weights were trained with)")
    src, dst = Path(src), Path(dst)
    if dst.resolve() == src.resolve():
        raise ValueError(f"--out {dst} is --from: write the changed checkpoint beside it")
    ck = read_checkpoint(src)
    if ck.policy != "musevla":
        raise CheckpointError(f"{src}: is a {ck.policy!r} checkpoint, not a MuseVLA one")
    config = dict(ck.config) | dict(overrides)
    config_from_dict(MuseVLAConfig, config, src / "config.json")  # the new values checked as the loader will
    return save_checkpoint(dst, ck.policy, config, ck.tensors, tokenizer_json=ck.tokenizer_json,
                           train_log=ck.train_log, data_hash=ck.data_hash)


def _parse(items: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {it!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(val)
        except json.JSONDecodeError:
            raise ValueError(f"--set {it!r}: the value must be JSON (true, 8, ...)") from None
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m policies.musevla.acting", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--from", dest="src", type=Path, required=True, help="a trained MuseVLA checkpoint folder")
    p.add_argument("--out", type=Path, required=True, help="the new checkpoint folder")
    p.add_argument("--set", nargs="+", required=True, metavar="KEY=VALUE", help="acting fields, JSON values")
    a = p.parse_args(argv)
    try:
        print(with_acting(a.src, a.out, _parse(a.set)))
    except (ValueError, CheckpointError) as e:
        p.error(str(e))


if __name__ == "__main__":
    main()
