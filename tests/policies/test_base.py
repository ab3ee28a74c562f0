"""The policy interface: registry, action contract, the random policy and the scripted expert."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import policies
from policies.base import Policy, check_action
from policies.random_policy import RandomPolicy
from policies.scripted import ScriptedPolicy


@pytest.fixture
def registry(monkeypatch):
    """A private copy of the registry table, restored after the test."""
    monkeypatch.setattr(policies, "REGISTRY", dict(policies.REGISTRY))
    return policies.REGISTRY


class Ghost(Policy):
    name = "ghost"

    def reset(self, instruction, tools):
        pass

    def act(self, obs):
        return np.zeros(18, np.float32)


# --- registry ----------------------------------------------------------------------------------------
def test_available_and_make():
    assert {"scripted", "random", "template", "musevla"} <= set(policies.available())
    assert policies.available() == sorted(policies.available())
    p = policies.make("random", seed=3)
    assert isinstance(p, RandomPolicy) and p.seed == 3 and not p.privileged


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(ValueError) as e:
        policies.make("musevla_typo")
    assert "musevla_typo" in str(e.value)
    for name in ("random", "scripted", "template"):
        assert name in str(e.value)


def test_register_lazy_and_class_entries(registry):
    policies.register("ghost", Ghost)
    assert "ghost" in policies.available()
    assert isinstance(policies.make("ghost"), Ghost)
    policies.register("ghost", Ghost)  # the same entry again is harmless
    with pytest.raises(ValueError, match="already registered"):
        policies.register("ghost", "tests.elsewhere:Ghost")
    policies.register("ghost", f"{__name__}:Ghost", override=True)
    assert isinstance(policies.make("ghost"), Ghost)
    # A lazy entry whose module does not exist is listed but only fails when made, naming the module.
    policies.register("phantom", "policies.no_such_module:Phantom")
    assert "phantom" in policies.available()
    with pytest.raises(ImportError, match="policies.no_such_module"):
        policies.make("phantom")


@pytest.mark.parametrize("entry,error", [("no_colon", "package.module:ClassName"), ("a:b:c", "package.module"),
                                         (42, "Policy subclass"), (dict, "Policy subclass")])
def test_register_rejects_bad_entry_points(registry, entry, error):
    with pytest.raises(ValueError, match=error):
        policies.register("bad", entry)


def test_class_name_must_match_the_registry_name(registry):
    policies.register("spectre", Ghost)  # Ghost.name is "ghost": its checkpoints would load as another policy
    with pytest.raises(TypeError, match="set it to 'spectre'"):
        policies.make("spectre")


def test_load_refuses_a_policy_without_checkpoints(tmp_path):
    import torch

    from policies.checkpoint import CheckpointError, save_checkpoint

    folder = save_checkpoint(tmp_path / "c", "random", {}, {"w": torch.zeros(1)})
    with pytest.raises(CheckpointError, match="not a TrainablePolicy"):
        policies.load(folder)


def test_import_policies_stays_light():
    code = ("import sys, policies; policies.available(); "
            "print(sorted(m for m in ('torch', 'safetensors', 'mujoco', 'policies.musevla', 'policies.template') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_policy_must_implement_act():
    class Half(Policy):
        name = "half"

        def reset(self, instruction, tools):
            pass

    with pytest.raises(TypeError):
        Half()
    assert Ghost().stats == {}


# --- the action contract ------------------------------------------------------------------------------
def test_check_action_accepts_the_contract():
    a = np.linspace(-1, 1, 18, dtype=np.float32)
    assert check_action(a, "x") is a


@pytest.mark.parametrize("action,problem", [
    (np.zeros(17, np.float32), "shape (17,)"),
    (np.zeros((1, 18), np.float32), "shape (1, 18)"),
    (np.zeros(18, np.float64), "float32"),
    (np.array([np.nan] + [0.0] * 17, np.float32), "non-finite values at indices [0]"),
    (np.array([0.0] * 17 + [np.inf], np.float32), "non-finite values at indices [17]"),
    (np.array([0.0] * 5 + [1.5] + [0.0] * 12, np.float32), "outside [-1, 1] at indices [5]"),
    ([0.0] * 18, "list"),
])
def test_check_action_names_the_policy_and_the_problem(action, problem):
    with pytest.raises(ValueError) as e:
        check_action(action, Ghost())
    assert "'ghost'" in str(e.value) and problem in str(e.value), str(e.value)


# --- random policy --------------------------------------------------------------------------------------
def test_random_policy_is_reproducible_per_seed():
    def run(seed):
        p = policies.make("random", seed=seed)
        out = []
        for _ in range(2):  # two episodes: reset does not reseed
            p.reset("pick up the hot drink", None)
            out += [check_action(p.act({}), p) for _ in range(20)]
        return np.stack(out)

    a, b, c = run(7), run(7), run(8)
    assert a.dtype == np.float32 and a.shape == (40, 18)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[:20], a[20:])
    assert a.min() >= -1 and a.max() <= 1 and a.min() < -0.9 and a.max() > 0.9  # spans the box


# --- scripted expert ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def thermal_env():
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", image_size=48)
    yield env
    env.close()


def _episode(env, policy, seed, max_steps=150):
    obs, info = env.reset(seed=seed)
    policy.reset(obs["instruction"], env.unwrapped.tools)
    for _ in range(max_steps):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            break
    return info


def test_scripted_policy_succeeds(thermal_env):
    p = policies.make("scripted", env=thermal_env)
    assert isinstance(p, ScriptedPolicy) and p.privileged and not RandomPolicy.privileged
    info = _episode(thermal_env, p, seed=0)
    assert info["task_success"]
    assert p.stats["steps"] <= 150 and p.aimed == {}


def test_scripted_random_aim_commits_to_random_candidates(thermal_env):
    """aim="random" manipulates perfectly but guesses: it lifts the candidate it drew, which on these
    seeds is not always the target the aim="target" expert takes."""
    target = policies.make("scripted", env=thermal_env, aim="target")
    guess = policies.make("scripted", env=thermal_env, aim="random", seed=0)
    committed_t, committed_g, wrong = [], [], 0
    for seed in (0, 1, 2):
        info = _episode(thermal_env, target, seed)
        committed_t.append(info["stage_results"][0]["committed"])
        assert info["task_success"]
        info = _episode(thermal_env, guess, seed)
        stage = thermal_env.unwrapped.episode.stages[0]
        aimed = guess.aimed[0]
        assert aimed in stage.candidates
        assert info["stage_results"][0]["committed"] == aimed  # it commits to what it aimed at
        assert info["manipulation_success"]  # and still manipulates it perfectly
        committed_g.append(aimed)
        wrong += aimed not in stage.targets
    assert committed_g != committed_t
    assert wrong >= 1


def test_scripted_aim_draws_are_seeded(thermal_env):
    def first_aims(seed):
        p = policies.make("scripted", env=thermal_env, aim="random", seed=seed)
        out = []
        for s in range(4):
            obs, _ = thermal_env.reset(seed=s)
            p.reset(obs["instruction"], thermal_env.unwrapped.tools)
            p.act(obs)  # the first act plans stage 0, which draws its aim
            out.append(p.aimed[0])
        return out

    assert first_aims(5) == first_aims(5)


def test_scripted_policy_arguments(thermal_env):
    with pytest.raises(ValueError, match="env=env"):
        policies.make("scripted")
    with pytest.raises(ValueError, match="aim must be one of"):
        policies.make("scripted", env=thermal_env, aim="nearest")
    with pytest.raises(ValueError, match="noise"):
        policies.make("scripted", env=thermal_env, noise=-1.0)
    with pytest.raises(RuntimeError, match="before reset"):
        policies.make("scripted", env=thermal_env).act({})
