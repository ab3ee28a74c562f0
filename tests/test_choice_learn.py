"""benchmarks.studies.choice_learn: MuseVLA trained on the choice alone (no action loss), probed on scenes."""

from __future__ import annotations

import numpy as np
import pytest
import torch


@pytest.fixture(scope="module")
def demos(thermal_demos):
    return thermal_demos


def test_only_the_choice_trains_and_the_probe_reads_both_heads(demos):
    """Every row is choice-only: the action expert gets no gradient and the action term is 0, while the text
    losses fall; the probe counts the aux head's and the pointer's right answers per subtask."""
    from benchmarks.studies.choice_learn import build, evaluate, train_steps

    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy, data, opt = build(demos, ["MuseEnvs/ThermalPickPlace-v0"], {"pointer_weight": 0.1}, preset="tiny",
                              encoder="")
    logs = train_steps(policy, data, opt, 40, np.random.default_rng(0))
    assert all(t["action"] == 0.0 for t in logs)
    assert all(p.grad is None or not bool(p.grad.any()) for p in policy.model.expert.parameters())
    assert np.mean([t["sensor"] for t in logs[-5:]]) < 0.5 * np.mean([t["sensor"] for t in logs[:5]])
    assert np.isfinite([t["pointer"] for t in logs]).all()
    rows = evaluate(policy, ["MuseEnvs/ThermalPickPlace-v0"], range(50_000, 50_003))
    whole = rows[0]
    assert whole["group"] == "ThermalPickPlace-v0" and whole["n"] == 3
    assert 0 <= whole["aux"] <= 3 and 0 <= whole["pointer"] <= 3 and 0 < whole["chance"] < 1
    assert sum(r["n"] for r in rows[1:]) == 3  # the subtask rows split the scenes


def test_refusals(demos, capsys):
    from benchmarks.studies import choice_learn

    for argv, needle in ((["--data", str(demos), "--ids", "MuseEnvs/Nope-v0"], "unknown env IDs"),
                         (["--data", str(demos), "--steps", "100", "--eval-at", "200"], "--eval-at"),
                         (["--data", str(demos) + ".missing"], "no such file"),
                         (["--data", str(demos), "--set", "nope=1"], "--set")):
        with pytest.raises(SystemExit) as exc:
            choice_learn.main(argv)
        assert exc.value.code == 2 and needle in capsys.readouterr().err.strip().splitlines()[-1], argv
