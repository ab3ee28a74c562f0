"""Keeps the template policy working: make -> rollout in a real env -> save -> load -> identical actions.

Copy this file for a new policy (see policies/template.py)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import policies
from policies.base import check_action
from policies.checkpoint import CheckpointError
from policies.template import TemplatePolicy

NAME = "template"
CONFIG = {"thumb": 4, "hidden": 16, "seed": 1}


@pytest.fixture(scope="module")
def rollout():
    """A short rollout in a real env (32 px): the observations seen and the actions taken."""
    env = gym.make("MuseEnvs/PickPlace-v0", image_size=32)
    policy = policies.make(NAME, **CONFIG)
    obs, info = env.reset(seed=0)
    policy.reset(obs["instruction"], env.unwrapped.tools)
    seen, actions = [], []
    for _ in range(5):
        action = policy.act(obs)
        seen.append(obs)
        actions.append(action)
        obs, reward, terminated, truncated, info = env.step(action)
    env.close()
    return policy, seen, actions


def test_rollout_in_a_real_env(rollout):
    policy, seen, actions = rollout
    assert isinstance(policy, TemplatePolicy) and policy.stats == {"acts": 5}
    for a in actions:
        check_action(a, policy)
    assert not np.allclose(actions[0], actions[-1])  # it reacts to the observation (the hand moved)


def test_save_load_gives_identical_actions(rollout, tmp_path):
    policy, seen, actions = rollout
    folder = policy.save(tmp_path / "ckpt", train_log=[{"step": 0, "loss": 0.5}], data_hash="d41d8cd9")
    loaded = policies.load(folder)
    assert type(loaded) is TemplatePolicy
    assert loaded.config_dict() == policy.config_dict() == CONFIG
    for k, v in policy.tensors().items():
        assert torch.equal(loaded.tensors()[k], v), k
    loaded.reset(seen[0]["instruction"], None)
    for obs, a in zip(seen, actions):
        assert np.array_equal(loaded.act(obs), a)  # bit-identical actions
    ck = policies.read_checkpoint(folder)
    assert ck.policy == NAME and ck.data_hash == "d41d8cd9" and ck.train_log == [{"step": 0, "loss": 0.5}]


def test_other_seed_other_weights_and_global_rng_untouched():
    torch.manual_seed(123)
    expected = torch.rand(1)
    torch.manual_seed(123)
    a, b = policies.make(NAME, seed=0), policies.make(NAME, seed=1)
    assert torch.equal(torch.rand(1), expected)  # making a policy does not consume the global torch RNG
    assert not torch.equal(a.tensors()["mlp.0.weight"], b.tensors()["mlp.0.weight"])
    assert torch.equal(a.tensors()["mlp.0.weight"], policies.make(NAME, seed=0).tensors()["mlp.0.weight"])


def test_mismatched_checkpoint_is_refused(rollout, tmp_path):
    policy = rollout[0]
    folder = policy.save(tmp_path / "ckpt")
    manifest = json.loads((folder / "config.json").read_text())
    manifest["config"]["hidden"] = 32  # weights for 16 hidden units, an architecture with 32
    (folder / "config.json").write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match="model.safetensors.*shape mismatches"):
        policies.load(folder)
    manifest["config"] = {**CONFIG, "width": 3}
    (folder / "config.json").write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match=r"config.json: unknown TemplateConfig keys \['width'\]"):
        policies.load(folder)


def test_config_is_validated():
    with pytest.raises(ValueError, match="hidden must be a positive int, got 0"):
        policies.make(NAME, hidden=0)
    with pytest.raises(TypeError):
        policies.make(NAME, widht=3)
