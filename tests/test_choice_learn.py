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


def test_an_rgb_row_gets_the_same_phase_one(demos):
    """--variant: the RGB row's choice-only phase (describe_target: its token and description as text) trains
    its text and pointer from RGB alone; the checkpoint is that row's."""
    from benchmarks.studies.choice_learn import build, train_steps

    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy, data, opt = build(demos, ["MuseEnvs/ThermalPickPlace-v0"], {"pointer_weight": 0.1, "describe_target": True},
                              preset="tiny", encoder="", variant="musevla-rgb")
    assert policy.variant == "musevla-rgb" and policy.cfg.generates_description
    logs = train_steps(policy, data, opt, 40, np.random.default_rng(0))
    assert np.mean([t["sensor"] for t in logs[-5:]]) < 0.5 * np.mean([t["sensor"] for t in logs[:5]])
    assert all(t["action"] == 0.0 for t in logs)
    from benchmarks.studies.choice_learn import evaluate

    whole = evaluate(policy, ["MuseEnvs/ThermalPickPlace-v0"], range(50_000, 50_002))[0]
    assert whole["n"] == 2 and whole["pointer"] is None and 0 <= whole["aux"] <= 2  # no sensor slot to probe


def test_refusals(demos, capsys):
    from benchmarks.studies import choice_learn

    for argv, needle in ((["--data", str(demos), "--ids", "MuseEnvs/Nope-v0"], "unknown env IDs"),
                         (["--data", str(demos), "--steps", "100", "--eval-at", "200"], "--eval-at"),
                         (["--data", str(demos) + ".missing"], "no such file"),
                         (["--data", str(demos), "--set", "nope=1"], "--set"),
                         (["--data", str(demos), "--variant", "nope"], "unknown variant")):
        with pytest.raises(SystemExit) as exc:
            choice_learn.main(argv)
        assert exc.value.code == 2 and needle in capsys.readouterr().err.strip().splitlines()[-1], argv


def test_a_full_training_starts_from_the_saved_choice_weights(demos, tmp_path):
    """Two phases: the choice-only weights saved, then muse-bench train with init_weights starts from them
    (at learning rate 0 its weights are the saved ones, not a fresh draw), and refuses a missing folder or
    another variant's checkpoint by name."""
    from benchmarks.studies.choice_learn import build, save, train_steps
    from policies.checkpoint import CheckpointError, read_checkpoint
    from policies.musevla.train import train

    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy, data, opt = build(demos, ["MuseEnvs/ThermalPickPlace-v0"], {"pointer_weight": 0.1}, preset="tiny",
                              encoder="")
    train_steps(policy, data, opt, 5, np.random.default_rng(0))
    first = save(policy, tmp_path / "phase1", demos, "", [{"step": 5}])
    saved = read_checkpoint(first).tensors
    common = {"preset": "tiny", "progress": False, "steps": 1, "chunk_labels": "plan", "pointer_weight": 0.1,
              "lr": 0.0, "seed": 3}
    two = train("musevla", demos, tmp_path / "phase2", init_weights=str(first), **common).model.state_dict()
    fresh = train("musevla", demos, tmp_path / "fresh", **common).model.state_dict()
    norm = {"act_lo", "act_hi", "state_mean", "state_std", "wrist_lo", "wrist_hi"}  # this run's data (split)
    assert set(two) == set(saved) and norm < set(two)
    for k, v in saved.items():
        torch.testing.assert_close(two[k].float(), (fresh if k in norm else saved)[k].float(), msg=k)
    assert not torch.equal(fresh["pointer_q.weight"].float(), saved["pointer_q.weight"].float())
    assert "+init:" in read_checkpoint(tmp_path / "phase2").data_hash
    with pytest.raises(CheckpointError, match="init_weights: checkpoint .*nowhere: no such folder"):
        train("musevla", demos, tmp_path / "x", init_weights=str(tmp_path / "nowhere"), **common)
    with pytest.raises(CheckpointError, match="is a 'musevla' checkpoint; this run trains 'musevla-rgb'"):
        train("musevla-rgb", demos, tmp_path / "y", init_weights=str(first), **common)
    # an RGB row's phase 1 starts that row's phase 2 (every MuseVLA row saves as policy "musevla")
    rgb, rdata, ropt = build(demos, ["MuseEnvs/ThermalPickPlace-v0"], {"pointer_weight": 0.1}, preset="tiny",
                             encoder="", variant="musevla-rgb")
    rgb_first = save(rgb, tmp_path / "rgb1", demos, "", [{"step": 0}])
    train("musevla-rgb", demos, tmp_path / "rgb2", init_weights=str(rgb_first), **common)
    with pytest.raises(CheckpointError, match="is a 'musevla-rgb' checkpoint; this run trains 'musevla'"):
        train("musevla", demos, tmp_path / "z", init_weights=str(rgb_first), **common)
