"""The zero-shot study's shipped checkpoints (assets/zeroshot, issue 19): the two MuseVLA rows differ only in
the synthetic data, and the base-VLM stand-in never learned a sensor token."""

from __future__ import annotations

from pathlib import Path

import policies

ROOT = Path(__file__).resolve().parents[1] / "assets" / "zeroshot"


def test_rows_share_recipe_steps_and_real_data_and_differ_in_the_synthetic_file():
    a = policies.read_checkpoint(ROOT / "musevla-wo-pretrain")
    b = policies.read_checkpoint(ROOT / "musevla-pretrained")
    assert a.config == b.config, "the two rows must share every hyperparameter"
    assert a.train_log[-1]["step"] == b.train_log[-1]["step"] == a.config["steps"]
    # data_hash: the collected file's hash; the pretrained row's names the synthetic file and the mix too
    assert b.data_hash != a.data_hash and a.data_hash in b.data_hash and "synth" in b.data_hash
    for c in (a, b):
        assert c.config["max_instr_tokens"] >= 87, "the prompt must hold the longest synthesized instruction"


def test_base_vlm_is_a_caption_model_without_sensor_tokens():
    c = policies.read_checkpoint(ROOT / "base-vlm")
    last = c.train_log[-1]
    assert "caption_loss" in last and "sensor" not in last, "the base-VLM row is trained on captions only"
    assert last["step"] == c.config["steps"], "its training did not finish"
