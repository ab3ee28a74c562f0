"""Encoder pretraining (issue 18 item 7, policies.musevla.pretrain): the frames' labels are the simulator's,
a bad frames or encoder file is refused, the encoder learns the labels, and a frozen encoder's cached
tokens are exactly what it computes per batch."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from benchmarks.collect import collect
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import ConvEncoder, MuseVLAModel
from policies.musevla.pretrain import (CELL, CLASSES, PretrainError, _losses, fit, load_encoder, main, read_frames,
                                       render_scenes, sensor_pictures, write_frames, _batch, _pool_of_poses,
                                       PretrainHead)
from policies.musevla.train import cache_tokens, make_batch, prepare, set_normalisation, train

IDS = ["MuseEnvs/ThermalPickPlace-v0", "MuseEnvs/AcousticSearch-v0"]


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("pre") / "demos.h5"
    collect(IDS, 1, path, image_size=32, noise=0.2, progress=False)
    return path


@pytest.fixture(scope="module")
def frames(demos, tmp_path_factory):
    poses = _pool_of_poses(demos)
    scenes = render_scenes(IDS, 2, 3, poses, image_size=32, progress=False)
    sensors = sensor_pictures(demos, 40, progress=False)
    path = tmp_path_factory.mktemp("pre") / "frames.h5"
    write_frames(path, scenes, sensors, {"ids": IDS})
    return path


def test_scene_labels_are_the_simulators(frames):
    d = read_frames(frames)
    cls, depth = d["scene_classes"], d["scene_depth"].astype(np.float32)
    assert cls.shape == (12, 32 // CELL, 32 // CELL)
    thermal, acoustic = cls[:6], cls[6:]
    # ThermalPickPlace places drinks and no coverings; AcousticSearch places coverings (over phones)
    assert (thermal == CLASSES.index("drink")).any() and not (thermal == CLASSES.index("covering")).any()
    assert (acoustic == CLASSES.index("covering")).any() and not (acoustic == CLASSES.index("drink")).any()
    assert (cls == CLASSES.index("basket")).any()
    # depth: the head camera looks down at the table, so background rows get farther towards the top
    bg = np.where(cls == 0, depth, np.nan)
    rows = np.nanmedian(bg, axis=(0, 2))
    assert 0.3 < np.nanmin(rows) and np.nanmax(rows) < 3.0
    assert rows[1] > rows[-2]
    # objects stand above the table: nearer than the table behind them, on average
    obj = (cls >= 2) & (cls != CLASSES.index("basket"))
    assert depth[obj].mean() < depth[cls == 0].mean()


def test_sensor_labels_are_the_target_cell(demos, frames):
    d = read_frames(frames)
    g = 32 // CELL
    assert len(d["sensor_images"]) == 80  # a grounded and a raw picture of each of 40 steps
    assert set(np.unique(d["sensor_types"])) <= {1, 2, 3}
    # both pictures of one step share its target cell, and the grounded one differs from the raw one
    assert np.array_equal(d["sensor_target_cell"][0::2], d["sensor_target_cell"][1::2])
    assert (d["sensor_target_cell"] < g * g).all()
    assert not np.array_equal(d["sensor_images"][0], d["sensor_images"][1])


def test_bad_frames_files_are_refused(frames, tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5")
    with pytest.raises(PretrainError, match="not a readable HDF5"):
        read_frames(junk)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "muse-demos"
    with pytest.raises(PretrainError, match="not a muse-pretrain-frames"):
        read_frames(other)
    bad = tmp_path / "bad.h5"
    d = read_frames(frames)
    scenes = {k[6:]: v for k, v in d.items() if k.startswith("scene_")}
    sensors = {k[7:]: v for k, v in d.items() if k.startswith("sensor_")}
    scenes["classes"] = scenes["classes"].copy()
    scenes["classes"][0, 0, 0] = len(CLASSES)  # a class that does not exist
    write_frames(bad, scenes, sensors, {})
    with pytest.raises(PretrainError, match="out-of-range"):
        read_frames(bad)


def test_the_encoder_learns_the_labels(frames, tmp_path):
    cfg = make_config("tiny")
    d = read_frames(frames)
    torch.manual_seed(0)
    enc, head = ConvEncoder(cfg), PretrainHead(cfg)
    b = _batch(d, np.arange(12), np.arange(40), np.random.default_rng(0), shift=0)
    with torch.no_grad():
        before = {k: float(v) for k, v in _losses(enc, head, b).items()}
    meta = fit(frames, tmp_path / "enc", steps=150, batch_size=16, lr=3e-3, preset="tiny", progress=False)
    load_encoder(tmp_path / "enc" / "encoder.safetensors", enc)
    head.load_state_dict(load_file(str(tmp_path / "enc" / "head.safetensors")))
    with torch.no_grad():
        after = {k: float(v) for k, v in _losses(enc, head, b).items()}
    assert after["classes"] < 0.7 * before["classes"]
    assert after["depth"] < 0.7 * before["depth"]
    assert after["target"] < before["target"]
    assert meta["frames_sha256"] and meta["encoder_sha256"]


def test_load_encoder_refuses_what_does_not_fit(tmp_path):
    enc = ConvEncoder(make_config("tiny"))
    with pytest.raises(PretrainError, match="not an existing .safetensors"):
        load_encoder(tmp_path / "missing.safetensors", enc)
    wrong = tmp_path / "wrong.safetensors"
    save_file({k: v.contiguous() for k, v in ConvEncoder(make_config("small")).state_dict().items()}, str(wrong))
    before = {k: v.clone() for k, v in enc.state_dict().items()}
    with pytest.raises(PretrainError, match="do not match"):
        load_encoder(wrong, enc)
    assert all(torch.equal(before[k], v) for k, v in enc.state_dict().items())  # nothing half-loaded
    corrupt = tmp_path / "corrupt.safetensors"
    corrupt.write_bytes(wrong.read_bytes()[:100])
    with pytest.raises(PretrainError, match="unreadable"):
        load_encoder(corrupt, enc)


def test_frozen_encoder_tokens_equal_the_encoders_and_stay_fixed(demos, tmp_path):
    torch.set_num_threads(1)
    enc_file = tmp_path / "encoder.safetensors"
    torch.manual_seed(3)
    pre = ConvEncoder(make_config("tiny"))
    save_file({k: v.contiguous() for k, v in pre.state_dict().items()}, str(enc_file))
    over = dict(encoder_init=str(enc_file), freeze_encoder=True)
    cfg = make_config("tiny", **VARIANTS["musevla"], **over)
    data, _, ds = prepare(demos, cfg, None, cache_images=True)
    ds.close()
    model = MuseVLAModel(cfg)
    load_encoder(enc_file, model.encoder)
    set_normalisation(model, data)
    cache_tokens(model.encoder, data)
    idx = data.train_idx[:8]
    rng = np.random.default_rng(0)
    b = make_batch(cfg, data, idx, rng, augment=True)
    assert "rgb_tokens" in b
    plain = {k: v for k, v in b.items() if k not in ("rgb_tokens", "sensor_tokens")}
    torch.manual_seed(0)
    with torch.no_grad():
        cached = model.loss_terms(b)
    torch.manual_seed(0)
    with torch.no_grad():
        computed = model.loss_terms(plain)  # the encoder run on the same (unshifted) images
    for k in cached:
        assert torch.allclose(cached[k][1], computed[k][1], atol=1e-6), k
    # shifted copies (shift_copies): version 0 is the unshifted one, version c the encoder on the images
    # shifted by that version's draw, and a training batch takes a version per sample with its shift
    from policies.musevla.train import _shift

    plain_tokens = data.rgb_tokens[0].copy()
    cache_tokens(model.encoder, data, copies=3, shift_px=4, seed=5)
    assert data.rgb_tokens.shape[0] == 3 and np.array_equal(data.rgb_tokens[0], plain_tokens)
    assert (data.token_shifts[0] == 0).all() and np.abs(data.token_shifts[1:]).max() <= 4
    i = idx[:3]
    dx, dy = data.token_shifts[2, i, 0], data.token_shifts[2, i, 1]
    with torch.no_grad():
        want = model.encoder(torch.from_numpy(_shift(data.arrays["rgb"][i], dx, dy, 4))).numpy()
        want_s = model.encoder(torch.from_numpy(_shift(data.sensor_imgs[i, 0], dx, dy, 4))).numpy()
    np.testing.assert_allclose(data.rgb_tokens[2, i], want, atol=1e-6)
    np.testing.assert_allclose(data.sensor_tokens[2, i, 0], want_s, atol=1e-6)
    b2 = make_batch(cfg, data, idx, np.random.default_rng(1), augment=True)
    picked = [next(c for c in range(3) if np.array_equal(b2["rgb_tokens"][j].numpy(), data.rgb_tokens[c, idx[j]]))
              for j in range(len(idx))]
    assert len(set(picked)) > 1  # the versions are drawn per sample
    txy_px = (b2["target_xy"].numpy() + 1) / 2 * cfg.image_size - 0.5
    ok = b2["target_valid"].numpy()
    want_px = data.arrays["target_px"][idx] + data.token_shifts[picked, idx]
    np.testing.assert_allclose(txy_px[ok], want_px[ok], atol=1e-4)
    policy = train("musevla", demos, tmp_path / "run", "tiny", progress=False, steps=6, **over)
    for k, v in pre.state_dict().items():
        assert torch.equal(policy.model.encoder.state_dict()[k], v), k
    assert any(not torch.equal(a, b) for a, b in zip(policy.model.expert.parameters(),
                                                        MuseVLAModel(cfg).expert.parameters()))
    # a frozen random encoder is refused, not trained with
    with pytest.raises(ValueError, match="needs a pretrained encoder"):
        make_config("tiny", freeze_encoder=True)


def test_cli_usage_errors(demos, tmp_path, capsys):
    from policies.musevla.train import main as train_main

    with pytest.raises(SystemExit) as e:
        train_main(["--policy", "musevla", "--config", "tiny", "--data", str(demos), "--out", str(tmp_path / "o"),
                    "--encoder", str(tmp_path / "missing.safetensors")])
    assert e.value.code == 2 and "not an existing .safetensors file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit) as e:
        train_main(["--policy", "musevla", "--data", str(tmp_path / "x.h5"), "--out", str(tmp_path / "o"),
                    "--freeze-encoder"])
    assert e.value.code == 2 and "--freeze-encoder needs --encoder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["fit", "--frames", str(tmp_path / "none.h5"), "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "no such frames file" in capsys.readouterr().err


def test_shipped_encoder_is_whole_and_fits_the_small_encoder():
    import json
    from pathlib import Path

    from policies.musevla.pretrain import file_sha256

    root = Path(__file__).resolve().parents[2] / "assets" / "encoder"
    meta = json.loads((root / "encoder.json").read_text())
    assert meta["format"] == "muse-encoder"
    assert file_sha256(root / "encoder.safetensors") == meta["encoder_sha256"]
    enc = ConvEncoder(make_config("small"))
    before = [p.clone() for p in enc.parameters()]
    load_encoder(root / "encoder.safetensors", enc)
    assert any(not torch.equal(a, b) for a, b in zip(before, enc.parameters()))
    # its held-out figures were logged by fit (RESULTS.md, "Encoder pretraining")
    last = meta["log"][-1]
    assert last["val_fg_class_acc"] > 0.8 and last["val_target_within_1_cell"] > 0.7
