"""The stable-baselines3 adapter (policies/sb3.py): PPO trained briefly on the InstructionTokens-wrapped env
acts in the unwrapped env exactly as model.predict does on the wrapped one, and survives save/load without
pickle, byte for byte in its actions; a corrupted or mismatched checkpoint is refused."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

import policies  # noqa: E402
from benchmarks.rollout import run_episode  # noqa: E402
from muse_envs.wrappers import InstructionTokens  # noqa: E402
from policies.base import Policy  # noqa: E402
from policies.checkpoint import CheckpointError  # noqa: E402

ENV_ID = "MuseEnvs/PickPlace-v0"
SIZE = 40  # NatureCNN (SB3's image extractor) needs >= 36 px
STEPS = 24  # steps of each compared rollout


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Single-sample convolutions on two busy cores run ~10x slower with two torch threads than with one."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def ppo(one_thread):
    from stable_baselines3 import PPO

    env = InstructionTokens(gym.make(ENV_ID, image_size=SIZE))
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32, 32]})
    with torch.random.fork_rng(devices=[]):
        model.learn(total_timesteps=256)
    yield model
    env.close()


class Recorder(Policy):
    """Passes every call through to ``inner`` and keeps the actions it returned."""

    name = "recorder"

    def __init__(self, inner: Policy) -> None:
        self.inner, self.actions = inner, []

    def reset(self, instruction, tools):
        self.inner.reset(instruction, tools)

    def act(self, obs):
        a = self.inner.act(obs)
        self.actions.append(a.copy())
        return a


def _rollout(policy: Policy, seed: int) -> tuple[dict, list[np.ndarray]]:
    env = gym.make(ENV_ID, image_size=SIZE)  # unwrapped: obs["instruction"] is the str
    rec = Recorder(policy)
    try:
        record = run_episode(env, rec, seed, max_steps=STEPS)
    finally:
        env.close()
    return record, rec.actions


def test_adapter_acts_in_the_unwrapped_env_as_predict_does_on_the_wrapped_one(ppo):
    adapter = policies.make("sb3", model=ppo)
    assert adapter.algo == "PPO" and adapter.policy_alias == "MultiInputPolicy"
    record, actions = _rollout(adapter, seed=3)
    assert record["steps"] == STEPS and adapter.stats == {"acts": STEPS}
    # Replay the same actions in a wrapped env: the state is the same at every step, so predict must agree.
    wrapped = InstructionTokens(gym.make(ENV_ID, image_size=SIZE))
    wobs, _ = wrapped.reset(seed=3)
    for i, a in enumerate(actions):
        ref, _ = ppo.predict(wobs, deterministic=True)
        assert ref.dtype == a.dtype and np.array_equal(ref, a), f"step {i}: adapter {a} vs predict {ref}"
        wobs, *_ = wrapped.step(a)
    wrapped.close()
    assert len({a.tobytes() for a in actions}) > 1  # the actions depend on the observation


def test_save_load_round_trip_gives_identical_actions_without_pickle(ppo, tmp_path):
    adapter = policies.make("sb3", model=ppo)
    folder = adapter.save(tmp_path / "ppo")
    manifest = json.loads((folder / "config.json").read_text())
    cfg = manifest["config"]
    assert manifest["policy"] == "sb3" and cfg["algo"] == "PPO" and cfg["policy"] == "MultiInputPolicy"
    # SB3 transposes images to channel-first (VecTransposeImage); its policy's space says so and its
    # predict transposes an (H, W, 3) frame itself, so the adapter feeds the env's frame as it comes.
    assert cfg["observation_space"]["spaces"]["rgb"] == {"type": "Box", "shape": [3, SIZE, SIZE],
                                                         "dtype": "uint8", "low": 0, "high": 255}
    assert cfg["policy_kwargs"]["net_arch"] == [32, 32]
    assert cfg["policy_kwargs"]["activation_fn"] == {"__class__": "torch.nn.modules.activation:Tanh"}
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "model.safetensors", "train_log.jsonl"]
    loaded = policies.load(folder)
    assert type(loaded).__name__ == "SB3Policy" and loaded.model is None
    assert loaded.sb3_policy.observation_space == ppo.observation_space
    assert loaded.sb3_policy.action_space == ppo.action_space
    _, before = _rollout(adapter, seed=5)
    _, after = _rollout(loaded, seed=5)
    assert len(before) == len(after) == STEPS
    for i, (a, b) in enumerate(zip(before, after)):
        assert np.array_equal(a, b), f"step {i}: saved {a} vs loaded {b}"


def test_corrupt_or_mismatched_checkpoint_is_refused(ppo, tmp_path):
    folder = policies.make("sb3", model=ppo).save(tmp_path / "ppo")
    weights = folder / "model.safetensors"
    good = weights.read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0xFF  # one flipped byte inside a tensor buffer
    weights.write_bytes(bytes(bad))
    with pytest.raises(CheckpointError, match="model.safetensors.*sha256"):
        policies.load(folder)
    weights.write_bytes(good[:-100])
    with pytest.raises(CheckpointError, match="model.safetensors.*bytes"):
        policies.load(folder)
    # Consistent files whose config does not fit the weights: rebuilt, then refused by assign_tensors.
    other = policies.make("sb3", model=ppo)
    other_folder = tmp_path / "wider"
    cfg = other.config_dict()
    cfg["policy_kwargs"]["net_arch"] = [64, 64]
    from policies.checkpoint import save_checkpoint

    save_checkpoint(other_folder, "sb3", cfg, other.tensors())
    with pytest.raises(CheckpointError, match="model.safetensors.*shape mismatches"):
        policies.load(other_folder)
    cfg["policy_kwargs"]["activation_fn"] = {"__class__": "os:system"}  # only torch / SB3 classes resolve
    save_checkpoint(other_folder, "sb3", cfg, other.tensors())
    with pytest.raises(CheckpointError, match="config.json.*not allowed"):
        policies.load(other_folder)


def test_adapter_refuses_what_it_cannot_serve(ppo):
    adapter = policies.make("sb3", model=ppo)
    env = gym.make(ENV_ID, image_size=SIZE)
    obs, _ = env.reset(seed=0)
    env.close()
    with pytest.raises(ValueError, match="lacks \\['proprio'\\]"):
        adapter.act({k: v for k, v in obs.items() if k != "proprio"})
    with pytest.raises(ValueError, match="does not fit max_length"):
        adapter.reset("x" * 500, None)
    with pytest.raises(ValueError, match="stable-baselines3 algorithm"):
        policies.make("sb3", model=object())
    from stable_baselines3 import PPO

    plain = PPO("MultiInputPolicy", gym.wrappers.FilterObservation(gym.make(ENV_ID, image_size=SIZE),
                                                                 ["rgb", "proprio"]), n_steps=64, device="cpu")
    with pytest.raises(ValueError, match="InstructionTokens"):
        policies.make("sb3", model=plain)
