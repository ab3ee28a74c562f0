"""How much of a chunk's label is the target? (issue 28: the action expert ignored a target estimate it was
handed; is there anything in the labels for it to follow?)

    python -m benchmarks.studies.label_target --data data/th_demos_pre7200.h5 --steps 0 8 16 24

For every episode of a demo file recorded with expert plans (``collect --plan-chunk``) and every step t
asked for: the plan label's last wrist target (its x, y, z; from step 0 on, minus the commanded wrist pose
at t, the "relative" frame the policy predicts in) against the stage target's pixel (``target_px``) and the
commanded wrist position at t. Printed per step: the share of the label's variance (R², summed over x, y, z)
a quadratic least-squares fit explains from the target pixel alone, from the wrist alone and from both. At
step 0 every episode starts from the same pose, so the wrist explains nothing there and is left out. A fit
on the file's own rows, not a held-out score: how much the labels depend on each, not what a model learns.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import numpy as np


def _quad(x: np.ndarray) -> np.ndarray:
    """Columns of a full quadratic in the columns of ``x`` (no constant)."""
    cols = [x] + [x[:, i:i + 1] * x[:, j:j + 1] for i in range(x.shape[1]) for j in range(i, x.shape[1])]
    return np.concatenate(cols, axis=1)


def r2(features: np.ndarray, y: np.ndarray) -> float:
    """Share of the summed variance of ``y``'s columns a least-squares fit on ``features`` (+ constant) explains."""
    X = np.c_[features, np.ones(len(features))]
    coef = np.linalg.lstsq(X, y, rcond=None)[0]
    return float(1.0 - (y - X @ coef).var(0).sum() / y.var(0).sum())


def rows_at(path: Path, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(label (N, 3), target pixel (N, 2), wrist (N, 3)) at step ``t`` of every episode that lasts past it
    and shows its target there."""
    labels, targets, wrists = [], [], []
    with h5py.File(path, "r") as f:
        for name in f["episodes"]:
            e = f["episodes"][name]
            if "expert_plan" not in e:
                raise ValueError(f"{path}: episode {name} has no expert_plan (collect with --plan-chunk)")
            if e["expert_plan"].shape[0] <= t:
                continue
            tp = e["target_px"][t]
            if not np.isfinite(tp).all():
                continue
            w = e["wrist_target"][t][:3] if t else np.zeros(3)
            labels.append(e["expert_plan"][t][-1, :3] - w)
            targets.append(tp)
            wrists.append(e["wrist_target"][t][:3])
    return np.array(labels), np.array(targets), np.array(wrists)


def shares(path: Path, t: int) -> dict:
    y, tp, w = rows_at(path, t)
    if len(y) < 10:
        raise ValueError(f"{path}: {len(y)} episodes reach step {t} with a visible target; too few for a fit")
    row = {"step": t, "n": len(y), "target": r2(_quad(tp), y)}
    if t:
        row["wrist"] = r2(_quad(w[:, :2]), y)
        row["both"] = r2(np.c_[_quad(np.c_[tp, w[:, :2]]), w[:, 2:]], y)
    return row


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.label_target", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--steps", type=int, nargs="+", default=[0, 8, 16, 24])
    a = p.parse_args(argv)
    if not a.data.is_file():
        p.error(f"--data {a.data}: no such demo file")
    if min(a.steps) < 0:
        p.error("--steps: step indices >= 0")
    print("| step | episodes | R² from the target pixel | from the wrist | from both |\n|---:|---:|---:|---:|---:|")
    for t in a.steps:
        try:
            r = shares(a.data, t)
        except ValueError as e:
            p.error(str(e))
        w = f"{r['wrist']:.2f}" if "wrist" in r else "-"
        b = f"{r['both']:.2f}" if "both" in r else "-"
        print(f"| {t} | {r['n']} | {r['target']:.2f} | {w} | {b} |", flush=True)


if __name__ == "__main__":
    main()
