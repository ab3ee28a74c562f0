"""The action normalisation switch (issue 18): ``action_norm="step"`` gives one min-max range per chunk step
and dimension; normalise / denormalise round-trip to float32 rounding; "dim" is the range it always was; a
checkpoint trained with "step" saves and loads with its (chunk, 18) range."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import policies
from benchmarks.collect import collect
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import MuseVLAModel
from policies.musevla.train import chunk_targets, prepare, set_normalisation, train


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.h5"
    collect(["MuseEnvs/PickPlace-v0"], 2, path, image_size=32, noise=0.2, progress=False)
    return path


def _model(demos, **over):
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"], **over)
    data, _tok, ds = prepare(demos, cfg, None, cache_images=True)
    ds.close()
    torch.manual_seed(0)
    model = MuseVLAModel(cfg)
    set_normalisation(model, data)
    return cfg, data, model


def test_per_step_range_and_exact_round_trip(demos):
    cfg, data, model = _model(demos, wrist_targets="relative", action_norm="step")
    assert model.act_lo.shape == model.act_hi.shape == (cfg.chunk, 18)
    labels = torch.from_numpy(chunk_targets(cfg, data, data.train_idx))  # (N, chunk, 18)
    n = model.norm_actions(labels)
    # every training label sits inside its own step's range (2 % margin each side), each step's extremes near +-1
    assert float(n.abs().max()) <= 1.0
    lo_n, hi_n = n.amin(0), n.amax(0)
    wide = (model.act_hi - model.act_lo) > 2e-3  # dimensions that move (the floor keeps the rest finite)
    assert torch.allclose(lo_n[wide], torch.tensor(-1 + 0.04 / 1.04), atol=1e-5)
    assert torch.allclose(hi_n[wide], torch.tensor(1 - 0.04 / 1.04), atol=1e-5)
    # round trip: denorm(norm(a)) == a to float32 rounding of the span (no clamp is active inside the range)
    back = model.denorm_actions(n)
    span = (model.act_hi - model.act_lo).expand_as(labels)
    assert float(((back - labels).abs() / span).max()) < 1e-6
    # and the other way round, on the normalised grid
    g = torch.linspace(-1, 1, 9)[:, None, None].expand(9, cfg.chunk, 18)
    torch.testing.assert_close(model.norm_actions(model.denorm_actions(g)), g, rtol=0, atol=1e-6)
    # the point of the lever: a relative chunk's first step spans less than its last (wrist position)
    span_pos = (model.act_hi - model.act_lo)[:, :3]
    assert bool((span_pos[0] < span_pos[-1]).all())


def test_dim_range_is_unchanged(demos):
    for frame in ("absolute", "relative"):
        cfg, data, model = _model(demos, wrist_targets=frame)
        assert cfg.action_norm == "dim" and model.act_lo.shape == (18,)
        acts = (chunk_targets(cfg, data, data.train_idx).reshape(-1, 18) if frame == "relative"
                else data.actions[data.train_idx])
        lo, hi = acts.min(0), acts.max(0)
        span = np.maximum(hi - lo, 1e-3)
        assert torch.equal(model.act_lo, torch.from_numpy(lo - 0.02 * span))
        assert torch.equal(model.act_hi, torch.from_numpy(hi + 0.02 * span))
        # the per-step ranges' union is the per-dimension range
        _, _, ms = _model(demos, wrist_targets=frame, action_norm="step")
        if frame == "relative":
            torch.testing.assert_close(ms.act_lo.amin(0), model.act_lo, rtol=0, atol=0.03 * float(span.max()))


def test_step_norm_checkpoint_round_trip(demos, tmp_path):
    pol = train("musevla-rgb", demos, tmp_path / "run", "tiny", progress=False, steps=2, checkpoint_every=2,
                wrist_targets="relative", action_norm="step")
    loaded = policies.load(tmp_path / "run")
    assert loaded.cfg.action_norm == "step"
    assert torch.equal(loaded.model.act_lo, pol.model.act_lo) and loaded.model.act_lo.shape == (4, 18)


def test_bad_action_norm():
    with pytest.raises(ValueError, match="action_norm"):
        make_config("tiny", action_norm="chunk")
