"""The shipped checkpoints (assets/checkpoints): every benchmarked variant, trained fairly, loads and acts."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import muse_envs
import policies
from policies.musevla.config import VARIANTS

ROOT = Path(__file__).resolve().parents[1] / "assets" / "checkpoints"
SWITCHES = ("sensor_input", "action_head")


def _ckpts():
    return {v: policies.read_checkpoint(ROOT / v) for v in VARIANTS}


def test_every_variant_is_shipped_small_and_trained_on_the_same_data_with_the_same_budget():
    ck = _ckpts()
    ref = ck["musevla"]
    for v, c in ck.items():
        assert {k: c.config[k] for k in SWITCHES} == VARIANTS[v], v
        same = {k: x for k, x in c.config.items() if k not in SWITCHES}
        assert same == {k: x for k, x in ref.config.items() if k not in SWITCHES}, f"{v}: hyperparameters differ"
        assert c.data_hash == ref.data_hash, f"{v} was trained on other data"
        assert c.train_log and c.train_log[-1]["step"] == c.config["steps"], f"{v}: training did not finish"
        size = sum(f.stat().st_size for f in (ROOT / v).iterdir())
        assert size < 6 * 2**20, f"{v}: {size / 2**20:.1f} MiB is too big for the repository"
    n = {v: sum(int(np.prod(t.shape)) for t in c.tensors.values()) for v, c in ck.items()}
    assert max(n.values()) <= 1.1 * min(n.values()), f"parameter counts differ by more than 10%: {n}"


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_loads_through_the_registry_and_acts_in_every_env(variant):
    policy = policies.load(ROOT / variant)
    assert policy.variant == variant
    for env_id in muse_envs.ENV_IDS:
        env = gym.make(env_id, image_size=policy.cfg.image_size)
        obs, _ = env.reset(seed=0)
        policy.reset(obs["instruction"], env.unwrapped.tools)
        for _ in range(policy.cfg.exec_steps + 1):  # past the first chunk: the second plan runs too
            a = policies.check_action(policy.act(obs), policy)
            obs, *_ = env.step(a)
        assert policy.stats["chunks"] == 2
        env.close()
