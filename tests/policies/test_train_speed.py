"""The training speed levers (issue 18 item 5, train.SpeedLevers) change how a step runs, not what it
computes: over a few steps on the tiny preset the loss and weights with and without each are the same
(bit-identical where the arithmetic is the same; to float32 rounding where only the summation order or the
kernel differs, with the reason)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import MuseVLAModel
from policies.musevla.train import (SLOW, SpeedLevers, make_batch, make_ema, make_optimizer, optimizer_step,
                                    prepare, set_normalisation, train)

STEPS = 5


@pytest.fixture(scope="module")
def demos(thermal_demos):
    return thermal_demos


def _run(demos, variant: str, levers: SpeedLevers, tokenizer=None):
    """STEPS steps of train()'s loop body with these levers: (losses, EMA weights, raw weights, text width)."""
    torch.set_num_threads(1)
    cfg = make_config("tiny", **VARIANTS[variant], shift_px=2)  # the shift runs after the cached images
    data, tok, ds = prepare(demos, cfg, tokenizer, cache_images=levers.cache_images)
    ds.close()
    torch.manual_seed(0)
    model = MuseVLAModel(cfg)
    set_normalisation(model, data)
    ema = make_ema(model)
    opt = make_optimizer(model, cfg, fused=levers.fused_adamw)
    rng = np.random.default_rng(0)
    losses, width = [], 0
    for step in range(STEPS):
        idx = rng.choice(data.train_idx, size=cfg.batch_size)
        batch = make_batch(cfg, data, idx, rng, augment=True, trim_text=levers.trim_text)
        width = batch["instr_ids"].shape[1] + batch["gen_ids"].shape[1]
        loss, _ = optimizer_step(model, opt, ema, batch, step, levers.foreach_ema, levers.outputs_only)
        losses.append(loss.item())
    return losses, ema.state_dict(), model.state_dict(), width, tok


def _equal(a: dict, b: dict) -> bool:
    return all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def slow(demos):
    return {v: _run(demos, v, SLOW) for v in ("musevla", "musevla-raw")}


@pytest.mark.parametrize("variant", ["musevla", "musevla-raw"])
def test_cached_sensor_images_and_foreach_ema_are_bit_identical(demos, slow, variant):
    ref = slow[variant]
    got = _run(demos, variant, dataclasses.replace(SLOW, cache_images=True, foreach_ema=True), ref[4])
    assert got[0] == ref[0]
    assert _equal(got[1], ref[1]) and _equal(got[2], ref[2])


def test_trimmed_text_gives_the_same_loss(demos, slow):
    """Padding keys are masked out of every query, so trimming them changes only how many (zero-weighted)
    terms the attention and matmul reductions run over: the same loss to float32 rounding. Weights agree to
    a fraction of one step's size (lr 3e-3): Adam's m / sqrt(v) turns a rounding-level difference of a
    near-zero gradient into a visible one on those few elements."""
    ref = slow["musevla"]
    got = _run(demos, "musevla", dataclasses.replace(SLOW, trim_text=True), ref[4])
    cfg = make_config("tiny")
    assert got[3] < cfg.max_instr_tokens + cfg.max_desc_tokens + 3 == ref[3]  # it did trim
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-5, atol=0)
    for k in ref[2]:
        torch.testing.assert_close(got[2][k], ref[2][k], rtol=1e-3, atol=3e-4)


def test_fused_adamw_gives_the_same_loss(demos, slow):
    """The fused CPU kernel computes AdamW's update in another operation order: equal to float32 rounding
    (and the same optimizer state layout, so a run can resume across the switch)."""
    ref = slow["musevla"]
    got = _run(demos, "musevla", dataclasses.replace(SLOW, fused_adamw=True), ref[4])
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-5, atol=0)
    for k in ref[2]:
        torch.testing.assert_close(got[2][k], ref[2][k], rtol=1e-3, atol=3e-4)
    cfg = make_config("tiny")
    assert make_optimizer(MuseVLAModel(cfg), cfg, fused=True).defaults["fused"] is True  # this build has it


@pytest.mark.parametrize("variant,pointer", [("musevla", 0.0), ("musevla-rgb", 0.0), ("pi05-raw", 0.0),
                                             ("musevla", 0.1), ("musevla-rgb", 0.1)])
def test_last_block_on_the_read_outputs_only_gives_the_same_loss(demos, slow, variant, pointer):
    """Only the generated positions and the cognition token's outputs reach a loss (and, with the pointer
    on, the image tokens it scores); the other positions are keys and values of the last block's attention
    but not its queries. Skipping their queries, projection and MLP leaves every loss term and gradient the
    same to float32 rounding: one step's loss terms and the gradient on every weight, with and without, on
    three variants (one that generates, one that does not, the pi0.5 head that reads the cognition token
    twice) and the pointer over the sensor slot (musevla) and over the RGB tokens (musevla-rgb)."""
    torch.set_num_threads(1)
    cfg = make_config("tiny", **VARIANTS[variant], pointer_weight=pointer)
    data, _, ds = prepare(demos, cfg, None)
    ds.close()
    torch.manual_seed(0)
    model = MuseVLAModel(cfg)
    set_normalisation(model, data)
    batch = make_batch(cfg, data, np.random.default_rng(0).choice(data.train_idx, size=cfg.batch_size),
                       np.random.default_rng(1), augment=False)
    grads, terms = [], []
    for only in (False, True):
        torch.manual_seed(5)  # the diffusion noise and step draws
        t = model.loss_terms(batch, only)
        loss = sum(w * v for w, v in t.values())
        model.zero_grad()
        loss.backward()
        terms.append({k: v.item() for k, (_, v) in t.items()})
        grads.append({n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None})
    assert terms[0].keys() == terms[1].keys() and len(terms[0]) >= 2
    assert ("pointer" in terms[0]) == (pointer > 0)
    for k in terms[0]:
        assert terms[1][k] == pytest.approx(terms[0][k], rel=1e-5, abs=1e-7), k
    assert grads[0].keys() == grads[1].keys()
    for n in grads[0]:
        torch.testing.assert_close(grads[1][n], grads[0][n], rtol=1e-4, atol=1e-6)


def test_train_with_and_without_the_levers(demos, tmp_path):
    """train() itself: the default levers and the old loop log the same losses over a short run."""
    logs = []
    for name, levers in (("slow", SLOW), ("fast", SpeedLevers())):
        train("musevla", demos, tmp_path / name, "tiny", progress=False, levers=levers, steps=6, checkpoint_every=3)
        logs.append([json.loads(x) for x in (tmp_path / name / "train_log.jsonl").read_text().splitlines()])
    for a, b in zip(*logs):
        for key in ("loss", "action", "sensor", "val_action"):
            assert b[key] == pytest.approx(a[key], rel=1e-4), key
