"""config place_input (issue 28): the action expert reads where the basket is, relative to the target's table
point. The segmenter finds the basket as a fixture, collection records its pixel, training reads the
episode's first one and acting the first chunk's mask, kept for the episode."""

from __future__ import annotations

import gymnasium as gym
import h5py
import numpy as np
import pytest
import torch

import muse_envs  # noqa: F401  (registers the IDs)
from muse_envs.sensors.calibration import scene_rig
from policies.musevla.anchor import pixel_anchor
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import MuseVLAModel
from policies.musevla.policy import MuseVLAPolicy
from policies.musevla.train import make_batch, prepare, set_normalisation


def _cfg(**kw):
    return make_config("tiny", **VARIANTS["musevla"], **({"expert_target": True, "wrist_targets": "target_start",
                                                          "chunk_labels": "plan", "place_input": True} | kw))


def test_the_segmenter_finds_the_basket_where_the_camera_sees_it_and_in_no_object_s_mask():
    env = gym.make("MuseEnvs/AcousticSearch-v0", image_size=64)
    try:
        env.reset(seed=5)
        u = env.unwrapped
        m = u.tools.segment("the basket")
        assert m.sum() > 20
        ys, xs = np.nonzero(m)
        bx, by = u.episode.basket_xy
        px = scene_rig().project_rgb(np.array([[bx, by, 0.02]]), (64, 64))[0]
        assert np.hypot(xs.mean() - px[0], ys.mean() - px[1]) < 3.0  # its centre, seen from above the front
        for inst in u.episode.placements:  # no object's mask holds a basket pixel
            assert not (u.tools.segmenter.mask_of([inst]) & m).any()
        with pytest.raises(ValueError, match="matches no object"):  # objects are grounded as before
            u.tools.segment("the red phone" if "phone_0" not in u.episode.placements else "the apple")
    finally:
        env.close()


def test_config_and_files_without_the_basket_are_refused(tmp_path, thermal_demos):
    with pytest.raises(ValueError, match="place_input needs wrist_targets"):
        _cfg(wrist_targets="relative", expert_target=False)
    old = tmp_path / "old.h5"
    with h5py.File(thermal_demos) as src, h5py.File(old, "w") as dst:
        for k, v in src.attrs.items():
            if k != "place_px":
                dst.attrs[k] = v
        for k in src:
            src.copy(k, dst)
        for g in dst["episodes"].values():
            del g["place_px"]
    with pytest.raises(ValueError, match="does not record"):
        prepare(old, _cfg(), None, val_fraction=0.0)


@pytest.fixture(scope="module")
def loaded(thermal_demos):
    cfg = _cfg()
    data, tok, ds = prepare(thermal_demos, cfg, None, val_fraction=0.0)
    ds.close()
    return cfg, data, tok, thermal_demos


def test_training_reads_the_episode_s_first_basket_pixel(loaded):
    cfg, data, _, path = loaded
    ep = data.arrays["episode"]
    with h5py.File(path) as f:
        keys = sorted(f["episodes"])
        for e in np.unique(ep):
            first = f["episodes"][keys[e]]["place_px"][0]
            rows = ep == e
            np.testing.assert_allclose(data.place[rows], np.broadcast_to(pixel_anchor(first, cfg.image_size),
                                                                         (rows.sum(), 2)), atol=1e-6)
    b = make_batch(cfg, data, data.train_idx[:8], np.random.default_rng(0), augment=False)
    torch.testing.assert_close(b["place"], torch.from_numpy(data.place[data.train_idx[:8]]))


def _chunk(m, b, place_px):
    cache, sn = m.encode_prefix(b["rgb"][:1], b["instr_ids"][:1, b["instr_valid"][0]], b["state"][:1])
    cache = m.teacher_force(cache, b["gen_ids"][0][b["gen_valid"][0]].tolist())
    return m.act_chunk(cache, b["sensor_imgs"][:1], b["sensor_types"][:1], sn,
                       generator=torch.Generator().manual_seed(0), place_px=place_px)


def test_the_expert_reads_the_basket_and_learns_from_it(loaded):
    """Its embedding starts at zero (the model as without it) and gets gradient; once non-zero, moving the
    basket's pixel moves the chunk, and an unseen basket (NaN) reads as a zero offset."""
    cfg, data, _, _ = loaded
    torch.manual_seed(0)
    m = MuseVLAModel(cfg)
    set_normalisation(m, data)
    with torch.no_grad():
        for lin in (m.expert.out, m.expert.ada):
            lin.weight.normal_(0, 0.2)
    b = make_batch(cfg, data, data.train_idx[:8], np.random.default_rng(0), augment=False)
    loss, _ = m.loss(b)
    loss.backward()
    assert m.expert.cond_place[2].weight.grad.abs().sum() > 0
    m.eval()
    zero = _chunk(m, b, torch.tensor([[10.0, 28.0]]))
    torch.testing.assert_close(_chunk(m, b, torch.tensor([[22.0, 28.0]])), zero)  # at init: the model without it
    with torch.no_grad():
        m.expert.cond_place[2].weight.normal_(0, 0.5)
    near, far = _chunk(m, b, torch.tensor([[10.0, 28.0]])), _chunk(m, b, torch.tensor([[22.0, 28.0]]))
    assert (near[:, :2] - far[:, :2]).abs().max() > 1e-3
    torch.testing.assert_close(_chunk(m, b, torch.tensor([[np.nan, np.nan]])), _chunk(m, b, None))


def test_the_policy_asks_for_the_basket_once_per_episode():
    cfg = _cfg()
    pol = MuseVLAPolicy(cfg)
    asked = []

    class Tools:
        def segment(self, text):
            asked.append(text)
            m = np.zeros((cfg.image_size, cfg.image_size), bool)
            m[20:24, 4:10] = True
            return m

    pol.tools = Tools()
    pol._place = None
    np.testing.assert_allclose(pol.place_pixel(), [6.5, 21.5])
    pol.place_pixel()
    assert asked == ["the basket"]


def test_a_file_keeps_its_format_when_appended_to(tmp_path, thermal_demos):
    """A file with place_px refuses episodes written without it (and the other way round), by name; the
    writer collect uses (place=None) records it in a new file and appends to a file in its own format."""
    import shutil

    from muse_envs.episodes.demos import DemoDataError, DemoWriter

    copy = tmp_path / "copy.h5"  # the session's shared file is never opened for writing
    shutil.copy(thermal_demos, copy)
    for path, has in ((copy, True), (tmp_path / "new.h5", True)):
        with DemoWriter(path, image_size=32, plan_chunk=4, place=None) as w:
            assert w.place is has and "place_px" in w.schema
    with pytest.raises(DemoDataError, match="records the basket's pixel"):
        DemoWriter(copy, image_size=32, plan_chunk=4, place=False)
    plain = tmp_path / "plain.h5"
    DemoWriter(plain, image_size=32, plan_chunk=4).close()
    with DemoWriter(plain, image_size=32, plan_chunk=4, place=None) as w:
        assert w.place is False and "place_px" not in w.schema
    with pytest.raises(DemoDataError, match="does not record"):
        DemoWriter(plain, image_size=32, plan_chunk=4, place=True)
