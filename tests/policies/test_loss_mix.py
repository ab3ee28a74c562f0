"""benchmarks.studies.loss_mix (issue 18 item 4): the per-term gradients on the shared weights add up to the
gradient of the loss train.py steps on, the shares sum to 1, a term with weight 0 has share 0, and a fresh
model's action term does not reach the shared weights (the expert's zero-initialised output layers)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from benchmarks.studies.loss_mix import SHARED, loss_mix, main, parameter_groups, shares, term_gradients
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import MuseVLAModel
from policies.musevla.train import make_batch, prepare, set_normalisation


@pytest.fixture(scope="module")
def demos(thermal_demos):
    return thermal_demos


def _setup(demos, variant: str, perturb: bool = True, **over):
    torch.set_num_threads(1)
    cfg = make_config("tiny", **VARIANTS[variant], **over)
    data, _tok, ds = prepare(demos, cfg, None, cache_images=True)
    ds.close()
    torch.manual_seed(0)
    model = MuseVLAModel(cfg)
    set_normalisation(model, data)
    if perturb:  # a trained expert's output layers are not zero: let the action term reach the backbone
        with torch.no_grad():
            for name, p in model.expert.named_parameters():
                if "ada" in name or "out" in name:
                    p.normal_(0, 0.05)
    model.train()
    batch = make_batch(cfg, data, data.train_idx[:8], np.random.default_rng(0), augment=True)
    return cfg, data, model, batch


@pytest.mark.parametrize("variant,terms", [("musevla-rgb", {"aux", "action"}),
                                           ("musevla", {"sensor", "target", "aux", "action"})])
def test_per_term_gradients_sum_to_the_loss_gradient(demos, variant, terms):
    cfg, _, model, batch = _setup(demos, variant)
    groups = parameter_groups(model)
    assert {n for g in groups.values() for n, _ in g} == {n for n, _ in model.named_parameters()}
    assert all(n.startswith("encoder.") for n, _ in groups["encoder"]) and groups["backbone"]
    params = [p for g in groups for _, p in groups[g]]
    torch.manual_seed(3)  # the diffusion noise: the same draws in both passes
    loss, logs = model.loss(batch)
    total = torch.cat([g.reshape(-1) for g in torch.autograd.grad(loss, params, materialize_grads=True)])
    torch.manual_seed(3)
    w, g, v = term_gradients(model, batch)
    assert set(g) == terms
    assert w["action"] == cfg.lambda_diffusion and w["aux"] == cfg.aux_weight
    assert all(logs[k] == pytest.approx(v[k], rel=1e-6) for k in terms)
    summed = sum(w[k] * torch.cat([g[k][m] for m in groups]) for k in g)
    torch.testing.assert_close(summed, total, rtol=1e-5, atol=1e-7)
    s = shares(g, w)
    for gname in ("encoder", "backbone", "shared", "all"):
        assert sum(s[gname]["share"].values()) == pytest.approx(1.0, abs=1e-9)
        assert all(s[gname]["norm"][k] > 0 for k in terms)
    # the action term reaches the shared weights; the aux head's weights only the aux term
    assert s["shared"]["share"]["action"] != 0


def test_a_term_with_weight_zero_has_share_zero(demos):
    _, _, model, batch = _setup(demos, "musevla")
    w, g, _ = term_gradients(model, batch)
    for k in g:
        ws = dict(w) | {k: 0.0}
        s = shares(g, ws)
        for gname in ("encoder", "backbone", "shared", "all"):
            assert s[gname]["share"][k] == 0.0 and s[gname]["norm"][k] == 0.0
            assert sum(s[gname]["share"].values()) == pytest.approx(1.0, abs=1e-9)
    # the shares scale with the weights the way the projection says: doubling every weight changes none
    a, b = shares(g, w), shares(g, {k: 2 * x for k, x in w.items()})
    for k in g:
        assert a["shared"]["share"][k] == pytest.approx(b["shared"]["share"][k], rel=1e-9)
        assert b["shared"]["norm"][k] == pytest.approx(2 * a["shared"]["norm"][k], rel=1e-9)


def test_fresh_model_action_term_does_not_reach_the_shared_weights(demos):
    cfg, data, model, _ = _setup(demos, "musevla-rgb", perturb=False)
    r = loss_mix(model, cfg, data, batches=2, batch_size=8, lambdas=(1e-2, 1.0), aux_weights=(0.1, 0.0))
    assert [(row["lambda_diffusion"], row["aux_weight"]) for row in r["rows"]] == [
        (1e-2, 0.1), (1.0, 0.1), (1e-2, 0.0), (1.0, 0.0)]
    for row in r["rows"]:
        assert all(row[m]["norm"]["action"] == 0.0 for m in SHARED)
        assert row["all"]["norm"]["action"] > 0  # it does train the expert
    assert r["rows"][2]["shared"]["share"] == {"aux": 0.0, "action": 0.0}  # no gradient at all: shares 0


def test_cli_usage_errors(demos, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["--policy", "musevla-rgb", "--data", str(tmp_path / "none.h5")])
    assert e.value.code == 2 and "no such demonstration file" in capsys.readouterr().err
    for policy in ("not-a-variant", str(tmp_path)):  # neither a variant nor a checkpoint folder
        with pytest.raises(SystemExit) as e:
            main(["--policy", policy, "--data", str(demos), "--batches", "1"])
        assert e.value.code == 2 and capsys.readouterr().err.strip()
    with pytest.raises(SystemExit) as e:
        main(["--policy", "musevla-rgb", "--data", str(demos), "--lambdas", "-1"])
    assert e.value.code == 2 and ">= 0" in capsys.readouterr().err
