"""Config expert_target (issue 28): the action expert reads the aux head's target estimate, detached, in the
unshifted camera frame, the same in training and acting; a run can start from weights without it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import MuseVLAModel
from policies.musevla.tokenizer import SEP
from policies.musevla.train import make_batch, prepare, set_normalisation


@pytest.fixture(scope="module")
def demos(thermal_demos):
    return thermal_demos


def _cfg(**kw):
    return make_config("tiny", **VARIANTS["musevla"], expert_target=True, **kw)


def test_needs_the_aux_head():
    with pytest.raises(ValueError, match="expert_target needs aux_weight > 0"):
        _cfg(aux_weight=0.0)


def _chunk(m, b, seed=0):
    cache, sn = m.encode_prefix(b["rgb"][:1], b["instr_ids"][:1, b["instr_valid"][0]], b["state"][:1])
    cache = m.teacher_force(cache, b["gen_ids"][0][b["gen_valid"][0]].tolist())
    return m.act_chunk(cache, b["sensor_imgs"][:1], b["sensor_types"][:1], sn,
                       generator=torch.Generator().manual_seed(seed))


def test_starts_as_the_model_without_it_and_then_follows_the_estimate(demos):
    """At its zero init the chunk is the one a model without the embedding samples from the same weights; once
    the embedding is non-zero, moving the aux head's estimate (and nothing else) moves the chunk."""
    cfg = _cfg()
    data, _, ds = prepare(demos, cfg, None, val_fraction=0.0)
    ds.close()
    torch.manual_seed(0)
    m = MuseVLAModel(cfg).eval()
    set_normalisation(m, data)
    with torch.no_grad():  # the expert's output layers start at zero: give it an output to compare
        for lin in (m.expert.out, m.expert.ada):
            lin.weight.normal_(0, 0.2)
    plain = MuseVLAModel(make_config("tiny", **VARIANTS["musevla"])).eval()
    plain.load_state_dict({k: v for k, v in m.state_dict().items() if "cond_target" not in k})
    b = make_batch(cfg, data, data.train_idx[:2], np.random.default_rng(0), augment=False)
    torch.testing.assert_close(_chunk(m, b), _chunk(plain, b))
    with torch.no_grad():
        m.expert.cond_target[2].weight.normal_(0, 0.5)
        before = _chunk(m, b)
        m.aux[2].bias += 0.5  # the estimate moves; the cognition feature does not
        after = _chunk(m, b)
    assert (before - after).abs().max() > 1e-3


def test_the_action_loss_does_not_train_the_aux_head(demos):
    cfg = _cfg()
    data, _, ds = prepare(demos, cfg, None, val_fraction=0.0)
    ds.close()
    torch.manual_seed(0)
    m = MuseVLAModel(cfg)
    set_normalisation(m, data)
    with torch.no_grad():  # non-zero output layers, so that the embedding gets a gradient at all
        for lin in (m.expert.cond_target[2], m.expert.out, m.expert.ada):
            lin.weight.normal_(0, 0.2)
    b = make_batch(cfg, data, data.train_idx[:8], np.random.default_rng(0), augment=True)
    m.loss_terms(b)["action"][1].backward()
    assert all(p.grad is None or not bool(p.grad.any()) for p in m.aux.parameters())
    assert m.expert.cond_target[0].weight.grad.abs().sum() > 0  # while the embedding itself trains


def test_a_shifted_row_gives_the_expert_the_unshifted_estimate(demos):
    """shift_xy is the augmentation's shift of the aux label in its own units: a head that predicted the
    shifted label exactly would hand the expert the unshifted one."""
    cfg = _cfg(shift_px=3)
    data, _, ds = prepare(demos, cfg, None, val_fraction=0.0)
    ds.close()
    idx = data.train_idx[:32]
    shifted = make_batch(cfg, data, idx, np.random.default_rng(1), augment=True)
    plain = make_batch(cfg, data, idx, np.random.default_rng(1), augment=False)
    v = shifted["target_valid"] & plain["target_valid"]
    assert v.sum() > 10 and bool(shifted["shift_xy"].abs().sum() > 0)
    torch.testing.assert_close(shifted["target_xy"][v] - shifted["shift_xy"][v], plain["target_xy"][v])
    assert not bool(plain["shift_xy"].any())
    m = MuseVLAModel(cfg)
    cog = torch.randn(len(idx), cfg.d_model)
    torch.testing.assert_close(m.expert_target(cog, shifted["shift_xy"]), m.aux(cog) - shifted["shift_xy"])


def test_a_run_starts_from_weights_without_the_embedding(demos, tmp_path):
    """init_weights from a checkpoint trained without expert_target: every saved key is loaded (at learning
    rate 0 the weights stay the saved ones) and the embedding keeps its zero output."""
    from policies.checkpoint import read_checkpoint
    from policies.musevla.train import train

    torch.set_num_threads(1)
    common = {"preset": "tiny", "progress": False, "steps": 1, "chunk_labels": "plan", "seed": 3}
    first = tmp_path / "plain"
    train("musevla", demos, first, **common)
    saved = read_checkpoint(first).tensors
    two = train("musevla", demos, tmp_path / "target", init_weights=str(first), expert_target=True,
                lr=0.0, **common).model.state_dict()
    assert set(two) - set(saved) == {k for k in two if k.startswith("expert.cond_target.")} != set()
    for k, v in saved.items():
        torch.testing.assert_close(two[k].float(), v.float(), msg=k)
    assert not bool(two["expert.cond_target.2.weight"].any())


def test_cog_dropout_needs_the_estimate_and_only_acts_in_training(demos):
    """expert_cog_dropout: refused without expert_target; in training nearly every row's expert then gets no
    cognition feature (its embedding's weights get no gradient), in eval mode every row gets it."""
    with pytest.raises(ValueError, match="expert_cog_dropout needs expert_target"):
        make_config("tiny", **VARIANTS["musevla"], expert_cog_dropout=0.5)
    with pytest.raises(ValueError, match=r"expert_cog_dropout must be in \[0, 1\)"):
        _cfg(expert_cog_dropout=1.0)
    cfg = _cfg(expert_cog_dropout=0.999)
    data, _, ds = prepare(demos, cfg, None, val_fraction=0.0)
    ds.close()
    torch.manual_seed(0)
    m = MuseVLAModel(cfg)
    set_normalisation(m, data)
    with torch.no_grad():
        for lin in (m.expert.out, m.expert.ada):
            lin.weight.normal_(0, 0.2)
    b = make_batch(cfg, data, data.train_idx[:8], np.random.default_rng(0), augment=False)
    grads = {}
    for mode in ("train", "eval"):
        getattr(m, mode)()
        m.zero_grad()
        m.loss_terms(b)["action"][1].backward()
        grads[mode] = m.expert.cond_cog.weight.grad.abs().sum().item()
    assert grads["train"] == 0.0 < grads["eval"]
