"""The token probe (benchmarks/studies/token_probe.py) reads the token that covers the target and scores a
probe that can fail: the cell index matches the encoder's token order, the probe finds a linear rule and
stays near chance on labels with none, and bad arguments are refused with what is wrong."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from benchmarks.studies.token_probe import cell_pixels, encoder_tokens, fit_probe, main, target_token
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import ConvEncoder


def test_the_target_cell_is_the_token_the_encoder_makes_of_it():
    cfg = make_config("small", **VARIANTS["musevla"])
    grid = int(round(cfg.tokens_per_image ** 0.5))
    cell = cfg.image_size // grid
    torch.manual_seed(0)
    enc = ConvEncoder(cfg).eval()
    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (1, cfg.image_size, cfg.image_size, 3), dtype=np.uint8)
    for col, row in ((0, 0), (3, 1), (1, 2), (2, 3)):
        px = np.array([[col * cell + cell / 2, row * cell + cell / 2]], np.float32)
        k = int(target_token(px, cfg.image_size, grid)[0])
        assert k == row * grid + col
        img = base.copy()
        img[0, row * cell + 4:(row + 1) * cell - 4, col * cell + 4:(col + 1) * cell - 4] = 255 - img[
            0, row * cell + 4:(row + 1) * cell - 4, col * cell + 4:(col + 1) * cell - 4]
        with torch.no_grad():
            d = (enc(torch.from_numpy(img)) - enc(torch.from_numpy(base))).norm(dim=-1)[0]
        assert int(d.argmax()) == k  # the token that changes most is the cell that changed
        np.testing.assert_array_equal(cell_pixels(img, np.array([k]), grid)[0],
                                      img[0, row * cell:(row + 1) * cell, col * cell:(col + 1) * cell].reshape(-1))
        tok = encoder_tokens(enc, img, np.array([k]))
        with torch.no_grad():
            np.testing.assert_allclose(tok[0], enc(torch.from_numpy(img))[0, k].numpy(), rtol=1e-5, atol=1e-6)


def test_the_probe_finds_a_linear_rule_and_not_one_that_is_absent():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(600, 20)).astype(np.float32)
    w = rng.normal(size=(20, 3))
    y = (x @ w).argmax(1)
    pred = fit_probe(x[:300], y[:300], x[300:])
    assert (pred == y[300:]).mean() > 0.9
    y_rand = rng.integers(0, 3, 600)
    pred = fit_probe(x[:300], y_rand[:300], x[300:])
    assert (pred == y_rand[300:]).mean() < 0.45  # chance is 1/3


def test_bad_arguments_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["--data", str(tmp_path / "none.h5")])
    assert e.value.code == 2 and "no such demo file" in capsys.readouterr().err
    (tmp_path / "d.h5").write_bytes(b"")
    with pytest.raises(SystemExit) as e:
        main(["--data", str(tmp_path / "d.h5"), "--encoder", str(tmp_path / "enc.safetensors")])
    assert e.value.code == 2 and "no such encoder file" in capsys.readouterr().err
