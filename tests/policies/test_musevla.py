"""MuseVLA: the incremental inference equals the training pass, training learns and resumes exactly,
checkpoints round-trip and refuse mismatches, every variant rolls out through the interface."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import muse_envs  # noqa: F401
import policies
from benchmarks.collect import collect
from benchmarks.rollout import run_episode
from policies.checkpoint import CheckpointError
from policies.musevla import train as train_mod
from policies.musevla.config import SENSORS, VARIANTS, make_config
from policies.musevla.model import MuseVLAModel
from policies.musevla.policy import MuseVLAPolicy
from policies.musevla.tokenizer import EOS, SENSOR_IDS, SEP
from policies.musevla.train import make_batch, prepare, set_normalisation, train

ENV = "MuseEnvs/ThermalPickPlace-v0"


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.h5"
    collect([ENV], 2, path, image_size=32, progress=False)
    return path


def _random_batch(cfg, B=1, seed=0):
    g = torch.Generator().manual_seed(seed)
    H = cfg.image_size
    S = {"none": 0, "raw_all": 3}.get(cfg.sensor_input, 1)
    gen = [SEP]
    if cfg.generates_token:
        gen.append(SENSOR_IDS["<Thermal>"])
    if cfg.generates_description:
        gen += [40, 41, 42]
    if cfg.generates_token:
        gen.append(EOS)
    return {"rgb": torch.randint(0, 255, (B, H, H, 3), generator=g, dtype=torch.uint8),
            "instr_ids": torch.randint(8, cfg.vocab_size, (B, 9), generator=g),
            "instr_valid": torch.ones(B, 9, dtype=torch.bool),
            "gen_ids": torch.tensor([gen] * B), "gen_valid": torch.ones(B, len(gen), dtype=torch.bool),
            "sensor_imgs": torch.randint(0, 255, (B, S, H, H, 3), generator=g, dtype=torch.uint8),
            "sensor_types": torch.ones(B, S, dtype=torch.long), "state": torch.randn(B, 42, generator=g)}


@pytest.mark.parametrize("variant", ["musevla", "musevla-rawadapt", "musevla-raw", "pi05-rgb"])
def test_incremental_inference_equals_the_training_pass(variant):
    """Pass 1 + pass 2 with the KV cache give the cognition feature the one-pass training sequence gives."""
    cfg = make_config("tiny", **VARIANTS[variant])
    torch.manual_seed(0)
    m = MuseVLAModel(cfg).eval()
    b = _random_batch(cfg)
    with torch.no_grad():
        h, _, _ = m.forward_sequence(b)
        cache, _ = m.encode_prefix(b["rgb"], b["instr_ids"], b["state"])
        cache = m.teacher_force(cache, b["gen_ids"][0].tolist())
        cog = m.cognition(cache, b["sensor_imgs"], b["sensor_types"])
    torch.testing.assert_close(cog, h[:, -1], rtol=1e-5, atol=1e-5)


def test_generation_order_is_causal():
    """What the model generates at a position cannot depend on tokens after it (the training mask)."""
    cfg = make_config("tiny", **VARIANTS["musevla"])
    torch.manual_seed(0)
    m = MuseVLAModel(cfg).eval()
    b = _random_batch(cfg)
    b2 = dict(b, gen_ids=b["gen_ids"].clone())
    b2["gen_ids"][0, -2] = 77  # change a late description token
    with torch.no_grad():
        h1, p, _ = m.forward_sequence(b)
        h2, _, _ = m.forward_sequence(b2)
    torch.testing.assert_close(h1[:, p:p + 3], h2[:, p:p + 3])  # <sep>, token, first word: unchanged
    assert not torch.allclose(h1[:, -1], h2[:, -1])  # the cognition token does see it


def test_training_lowers_the_loss_and_resumes_exactly(demos, tmp_path, monkeypatch):
    out = tmp_path / "run"
    policy = train("musevla", demos, out, "tiny", progress=False)
    log = [json.loads(line) for line in (out / "train_log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [20, 40, 60]
    assert log[-1]["loss"] < 0.7 * log[0]["loss"], log
    assert log[-1]["sensor"] < log[0]["sensor"]
    # killed at step 30 (after the step-20 checkpoint), then started again with the same command
    out2 = tmp_path / "run2"
    real = train_mod.lr_at

    def dies_at_30(step, cfg):
        if step == 30:
            raise KeyboardInterrupt("killed")
        return real(step, cfg)

    monkeypatch.setattr(train_mod, "lr_at", dies_at_30)
    with pytest.raises(KeyboardInterrupt):
        train("musevla", demos, out2, "tiny", progress=False)
    monkeypatch.setattr(train_mod, "lr_at", real)
    resumed = train("musevla", demos, out2, "tiny", progress=False)
    a, b = policy.tensors(), resumed.tensors()
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    log2 = [json.loads(line) for line in (out2 / "train_log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log2] == [20, 40, 60]
    # stopped at step 40 of the 60-step schedule (stop_at: issue 28's 4000 of 8000), then run on to its end:
    # the same learning rates, so the same weights as the uninterrupted run
    out3 = tmp_path / "run3"
    train("musevla", demos, out3, "tiny", progress=False, stop_at=40)
    log3 = [json.loads(line) for line in (out3 / "train_log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log3] == [20, 40]
    assert log3[-1]["lr"] == pytest.approx(log[1]["lr"])  # the 60-step cosine's, not a 40-step one's
    c = train("musevla", demos, out3, "tiny", progress=False).tensors()
    for k in a:
        assert torch.equal(a[k], c[k]), k
    with pytest.raises(ValueError, match="stop_at must be in 1..steps"):
        train("musevla", demos, tmp_path / "run4", "tiny", progress=False, stop_at=61)


def test_tiny_overfits_a_handful_of_samples(demos):
    """The tiny model memorises 16 demo steps: its sampled chunks (DDIM, from noise) land near the labels."""
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"], aux_weight=0.0)
    data, tok, ds = prepare(demos, cfg, None, val_fraction=0.0)
    ds.close()
    torch.manual_seed(0)
    m = MuseVLAModel(cfg)
    set_normalisation(m, data)
    idx = data.train_idx[::max(1, len(data.train_idx) // 16)][:16]
    batch = make_batch(cfg, data, idx, np.random.default_rng(0), augment=False)
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3)

    def sampled_error() -> float:
        m.eval()
        errs = []
        for i in range(len(idx)):
            one = {k: v[i:i + 1] for k, v in batch.items()}
            cache, sn = m.encode_prefix(one["rgb"], one["instr_ids"][:, one["instr_valid"][0]], one["state"])
            cache = m.teacher_force(cache, [SEP])
            pred = m.act_chunk(cache, one["sensor_imgs"], one["sensor_types"], sn,
                               generator=torch.Generator().manual_seed(i))
            errs.append((m.norm_actions(pred) - m.norm_actions(one["actions"][0])).abs().mean().item())
        m.train()
        return float(np.mean(errs))

    before = sampled_error()
    for _ in range(400):
        loss, _ = m.loss(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = sampled_error()
    assert after < 0.05 and after < 0.2 * before, (before, after)  # normalised actions span [-1, 1]


def test_checkpoint_round_trip_and_refusals(demos, tmp_path):
    policy = train("musevla-raw", demos, tmp_path / "ck", "tiny", progress=False, steps=20, checkpoint_every=20)
    loaded = policies.load(tmp_path / "ck")
    assert isinstance(loaded, MuseVLAPolicy) and loaded.variant == "musevla-raw"
    env = gym.make(ENV, image_size=32)
    acts = []
    for p in (policy, loaded):
        obs, _ = env.reset(seed=3)
        p.generator.manual_seed(5)
        p.reset(obs["instruction"], env.unwrapped.tools)
        seq = []
        for _ in range(6):
            a = p.act(obs)
            seq.append(a)
            obs, *_ = env.step(a)
        acts.append(np.stack(seq))
    env.close()
    np.testing.assert_array_equal(acts[0], acts[1])
    # a config that does not fit the weights is refused, naming the weights file
    cfg_file = tmp_path / "ck" / "config.json"
    manifest = json.loads(cfg_file.read_text())
    manifest["config"]["d_model"] = 48
    cfg_file.write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match="model.safetensors"):
        policies.load(tmp_path / "ck")
    # a tokenizer from another run (re-saved with a valid hash) is refused when its size does not fit
    manifest["config"]["d_model"] = 32
    manifest["config"]["vocab_size"] = 256
    cfg_file.write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError):
        policies.load(tmp_path / "ck")


def test_a_missing_tokenizers_package_says_which_install_fixes_it(tmp_path, monkeypatch):
    from policies.musevla import tokenizer as tok_mod

    MuseVLAPolicy(preset="tiny", variant="musevla").save(tmp_path / "ck", train_log=[], data_hash="t")

    def no_package(text):
        raise ModuleNotFoundError("No module named 'tokenizers'")

    monkeypatch.setattr(tok_mod.TextTokenizer, "from_json", staticmethod(no_package))
    with pytest.raises(ImportError, match=r"tokenizers.*pip install -e \"\.\[train\]\""):
        policies.load(tmp_path / "ck")


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_variant_acts_through_the_interface(variant):
    """Untrained tiny models of every row roll out in a real env; the sensor calls they report are the
    tools' own counts (Raw reads all three per chunk, RGB none)."""
    policy = policies.make("musevla", variant=variant, preset="tiny")
    env = gym.make(ENV, image_size=32)
    rec = run_episode(env, policy, seed=1, max_steps=6)
    env.close()
    chunks = rec["policy_stats"]["chunks"]
    assert chunks == 3  # exec_steps 2: a new chunk, and a new sensor token, every second step
    sensed = sum(rec["tool_counts"][s] for s in SENSORS)
    assert rec["policy_stats"]["sensor_calls"] == sensed
    if VARIANTS[variant]["sensor_input"] == "raw_all":
        assert sensed == 3 * chunks
    if VARIANTS[variant]["sensor_input"] == "none":
        assert sensed == 0 and rec["tool_counts"]["segment"] == 0
    if VARIANTS[variant]["sensor_input"] in ("raw_selected", "grounded_selected"):
        assert len(rec["policy_stats"]["tokens"]) == chunks
    # planning runs under inference_mode: nothing it leaves in the model may be an inference tensor, or the
    # same policy could not be trained further afterwards (fine-tuning, DAgger)
    held = list(policy.model.parameters()) + list(policy.model.buffers())
    assert not any(t.is_inference() for t in held)
    assert all(p.requires_grad for p in policy.model.parameters())


@pytest.mark.parametrize("words", ["the unicorns", ""])
def test_description_that_grounds_nothing_falls_back_to_rgb(monkeypatch, words):
    policy = policies.make("musevla", variant="musevla", preset="tiny")
    monkeypatch.setattr(policy.model, "generate",
                        lambda cache: (SENSOR_IDS["<Thermal>"], policy.tokenizer.encode(words), cache))
    env = gym.make(ENV, image_size=32)
    obs, _ = env.reset(seed=0)
    policy.reset(obs["instruction"], env.unwrapped.tools)
    seen = {}
    real = policy.model.act_chunk

    def spy(cache, imgs, types, state_n, generator=None):
        seen["img"] = imgs[0, 0].numpy().copy()
        return real(cache, imgs, types, state_n, generator)

    monkeypatch.setattr(policy.model, "act_chunk", spy)
    policy.act(obs)
    env.close()
    assert policy.stats["fallbacks"] == 1
    np.testing.assert_array_equal(seen["img"], obs["rgb"])


def test_normalisation_comes_from_the_training_split(demos):
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"])
    data, tok, ds = prepare(demos, cfg, None)
    ds.close()
    m = MuseVLAModel(cfg)
    set_normalisation(m, data)
    a = torch.from_numpy(data.actions[data.train_idx])
    n = m.norm_actions(a)
    assert n.min() >= -1.0 and n.max() <= 1.0 and n.min() < -0.9 and n.max() > 0.9
    torch.testing.assert_close(m.denorm_actions(n), a, rtol=1e-5, atol=1e-5)


def test_oracle_grounding_uses_the_true_stage_labels():
    """The diagnostic feeds the env's true token and description (and says it is privileged)."""
    from muse_envs.episodes.labels import stage_labels

    base = policies.make("musevla", variant="musevla", preset="tiny")
    env = gym.make(ENV, image_size=32)
    oracle = policies.make("musevla-oracle", policy=base, env=env)
    assert oracle.privileged and not base.privileged
    rec = run_episode(env, oracle, seed=2, max_steps=6)
    token, desc = stage_labels(env.unwrapped.episode, 0)
    env.close()
    assert rec["policy_stats"]["tokens"] == [token] * 3
    assert rec["policy_stats"]["descriptions"] == [desc] * 3
    assert rec["tool_counts"]["segment"] == 3 and rec["tool_counts"]["thermal"] == 3
    with pytest.raises(ValueError, match="takes no token"):
        policies.make("musevla-oracle", policy=policies.make("musevla", variant="musevla-rgb", preset="tiny"), env=env)
