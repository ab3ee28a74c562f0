"""The pointer loss (config ``pointer_weight``, issue 28): the cognition token names one cell of the image
as the target's, by cross-entropy over the cells; its label is the aux label's pixel."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from policies.musevla.config import make_config
from policies.musevla.model import MuseVLAModel


def _model(**over) -> MuseVLAModel:
    torch.manual_seed(0)
    return MuseVLAModel(make_config("small", pointer_weight=0.1, **over))


def _identity(m: MuseVLAModel) -> None:
    with torch.no_grad():
        for lin in (m.pointer_q, m.pointer_k):
            lin.weight.copy_(torch.eye(lin.weight.shape[0]))
            lin.bias.zero_()


def _norm(px: float, size: int) -> float:
    return (px + 0.5) / size * 2 - 1  # the aux label's normalisation (train.make_batch)


def test_the_label_is_the_cell_holding_the_target_pixel_row_major():
    """On the small preset's 64 px image and 4 x 4 cells of 16 px: the cell whose token (row-major, as the
    encoder flattens its grid) matches the query gives a near-zero loss, every other cell a large one."""
    m = _model()
    _identity(m)
    T, d, H = m.cfg.tokens_per_image, m.cfg.d_model, m.cfg.image_size
    assert (T, H) == (16, 64)
    cog = torch.zeros(1, d)
    cog[0, 0] = 40.0
    xy = torch.tensor([[_norm(50, H), _norm(20, H)]])  # x 50 -> column 3, y 20 -> row 1: cell 7
    losses = []
    for cell in range(T):
        vis = torch.zeros(1, T, d)
        vis[0, cell, 0] = 40.0
        losses.append(m._pointer_loss(cog, vis, xy).item())
    assert int(np.argmin(losses)) == 7 and losses[7] < 1e-3
    assert min(v for i, v in enumerate(losses) if i != 7) > 50
    # no cell preferred: the uniform softmax's log(16)
    assert m._pointer_loss(cog, torch.zeros(1, T, d), xy).item() == pytest.approx(math.log(T), rel=1e-5)


def test_a_cell_scores_from_all_the_slots_images():
    """With two images in the slot (raw_all gives three), a cell is the target if any image's token there
    matches: the same near-zero loss whichever image holds the match."""
    m = _model()
    _identity(m)
    T, d, H = m.cfg.tokens_per_image, m.cfg.d_model, m.cfg.image_size
    cog = torch.zeros(1, d)
    cog[0, 3] = 40.0
    xy = torch.tensor([[_norm(5, H), _norm(60, H)]])  # column 0, row 3: cell 12
    for image in (0, 1):
        vis = torch.zeros(1, 2, T, d)
        vis[0, image, 12, 3] = 40.0
        assert m._pointer_loss(cog, vis.flatten(1, 2), xy).item() < 1e-3


def test_edge_pixels_clamp_into_the_grid_and_off_means_no_head():
    m = _model()
    _identity(m)
    T, d = m.cfg.tokens_per_image, m.cfg.d_model
    cog = torch.zeros(1, d)
    cog[0, 0] = 40.0
    vis = torch.zeros(1, T, d)
    vis[0, T - 1, 0] = 40.0  # the last cell
    assert m._pointer_loss(cog, vis, torch.tensor([[1.0, 1.0]])).item() < 1e-3  # the far corner's edge
    off = MuseVLAModel(make_config("small"))
    assert not hasattr(off, "pointer_q")
    assert not any(k.startswith("pointer") for k in off.state_dict())  # old checkpoints keep their keys
    with pytest.raises(ValueError, match="pointer_weight"):
        make_config("small", pointer_weight=-0.1)


def test_training_logs_the_pointer_and_the_checkpoint_keeps_its_head(thermal_demos, tmp_path):
    """A short training with the pointer on logs its term (train and validation) and the checkpoint loads
    back with the head (training-only, like the aux head: acting never reads it)."""
    import json

    import policies
    from policies.musevla.train import train

    torch.set_num_threads(1)
    out = tmp_path / "run"
    train("musevla", thermal_demos, out, "tiny", progress=False, steps=4, checkpoint_every=2, pointer_weight=0.1)
    log = [json.loads(x) for x in (out / "train_log.jsonl").read_text().splitlines()]
    assert all(np.isfinite(r["pointer"]) and r["pointer"] > 0 for r in log)
    assert "val_pointer" in log[-1]
    pol = policies.load(out)
    assert pol.cfg.pointer_weight == 0.1
    assert {"pointer_q.weight", "pointer_k.weight"} <= set(pol.model.state_dict())


@pytest.mark.parametrize("variant", ["musevla", "musevla-raw"])
def test_the_probe_reads_the_cell_training_scores(variant):
    """pointer_cell (pass 1 + pass 2 with the KV cache, what target_probe reads) names the cell whose
    logit is highest in the one-pass training sequence, over one image or three; the cell's centre pixel
    is what the probe compares with the candidates."""
    from policies.musevla.config import VARIANTS
    from tests.policies.test_musevla import _random_batch

    cfg = make_config("tiny", **VARIANTS[variant], pointer_weight=0.1)
    for seed in range(4):
        torch.manual_seed(seed)
        m = MuseVLAModel(cfg).eval()
        b = _random_batch(cfg, seed=seed)
        with torch.no_grad():
            h, p, _ = m.forward_sequence(b)
            pos = m._pointer_positions(p, b["gen_ids"].shape[1], b["sensor_types"].shape[1] * cfg.tokens_per_image)
            want = m._pointer_logits(h[:, -1], h[:, pos.start:pos.stop])[0]
            cache, _ = m.encode_prefix(b["rgb"], b["instr_ids"], b["state"])
            cache = m.teacher_force(cache, b["gen_ids"][0].tolist())
            got = m.pointer_cell(cache, b["sensor_imgs"], b["sensor_types"])
        assert got == int(want.argmax()), seed


def test_pointer_pixel_is_the_named_cells_centre(monkeypatch):
    import gymnasium as gym

    import muse_envs  # noqa: F401
    from benchmarks.studies.target_probe import pointer_pixel, probe
    from policies.musevla.policy import MuseVLAPolicy

    pol = MuseVLAPolicy(preset="tiny", variant="musevla", pointer_weight=0.1)
    n = math.isqrt(pol.cfg.tokens_per_image)
    side = pol.cfg.image_size / n
    monkeypatch.setattr(pol.model, "pointer_cell", lambda *a: n + 2)  # row 1, column 2
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", sensors="all", image_size=pol.cfg.image_size)
    try:
        obs, _ = env.reset(seed=50_000)
        pol.reset(obs["instruction"], env.unwrapped.tools)
        np.testing.assert_allclose(pointer_pixel(pol, obs), [2.5 * side - 0.5, 1.5 * side - 0.5])
        assert isinstance(probe(pol, env, 50_000)["pointer_right"], bool)
    finally:
        env.close()
    plain = MuseVLAPolicy(preset="tiny", variant="musevla")
    with pytest.raises(ValueError, match="no pointer head"):
        plain.model.pointer_cell(None, None, None)


def test_the_probes_label_cell_is_the_cell_training_scores(monkeypatch):
    """target_probe.label_cell (the label-cell column's cell) is the class _pointer_loss trains for a target pixel: a
    pointer whose logits peak there has no loss, one cell over has a large one; every cell's centre maps
    back to that cell."""
    from benchmarks.studies.target_probe import cell_centre, label_cell
    from policies.musevla.config import VARIANTS

    cfg = make_config("tiny", **VARIANTS["musevla"], pointer_weight=0.1)
    m = MuseVLAModel(cfg).eval()
    size, T = cfg.image_size, cfg.tokens_per_image
    rng = np.random.default_rng(0)
    for px in rng.uniform(-0.5, size - 0.5, size=(20, 2)):
        cell = label_cell(cfg, px)
        xy = torch.tensor((px + 0.5) / size * 2 - 1, dtype=torch.float32)[None]
        for named, low in ((cell, True), ((cell + 1) % T, False)):
            logits = torch.full((1, T), -30.0)
            logits[0, named] = 30.0
            monkeypatch.setattr(m, "_pointer_logits", lambda cog, vis, lg=logits: lg)
            loss = float(m._pointer_loss(None, None, xy))
            assert (loss < 1e-6) if low else (loss > 10), (px, named)
    assert [label_cell(cfg, cell_centre(cfg, c)) for c in range(T)] == list(range(T))


def test_a_pointer_naming_its_label_cell_scores_the_label_cell_column(monkeypatch):
    """The probe's label-cell column is what a pointer that always names the target's label cell scores."""
    import gymnasium as gym

    import muse_envs  # noqa: F401
    from muse_envs.perception import mask_centroid
    from benchmarks.studies.sensor_choice import candidate_masks
    from benchmarks.studies.target_probe import label_cell, probe
    from policies.musevla.policy import MuseVLAPolicy

    pol = MuseVLAPolicy(preset="tiny", variant="musevla", pointer_weight=0.1)
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", sensors="all", image_size=pol.cfg.image_size)

    def oracle(*inputs):  # the first target's centroid, as collect labels target_px, and its cell
        u = env.unwrapped
        st = u.episode.stages[0]
        return label_cell(pol.cfg, mask_centroid(candidate_masks(u)[st.candidates.index(st.targets[0])]))

    monkeypatch.setattr(pol.model, "pointer_cell", oracle)
    try:
        for seed in range(50_000, 50_006):
            r = probe(pol, env, seed)
            assert r["cell_right"] is not None and r["pointer_right"] == r["cell_right"], seed
    finally:
        env.close()
