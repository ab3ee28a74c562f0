"""Cloning an env as gym.make returns it (issue 20, item 3): muse_envs.get_state / set_state carry the wrappers'
state (TimeLimit's step count, OrderEnforcing's reset flag, ...), work as the first call on a fresh env, and
refuse a state of another wrapper chain; MuseEnv.set_state refuses a state of an env made with other arguments."""

from __future__ import annotations

import pickle
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import RecordEpisodeStatistics

import muse_envs
from muse_envs.env import STATE_ARGS
from muse_envs.wrappers import InstructionTokens

ID = "MuseEnvs/PickPlace-v0"
LIMIT = 6  # a short max_episode_steps keeps "step 195 of 200" fast


def _make(**kw) -> gym.Env:
    return gym.make(ID, **{"image_size": 32, "max_episode_steps": LIMIT, **kw})


def _actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 18)).astype(np.float32)


def test_a_state_near_the_step_limit_truncates_on_a_fresh_env():
    """A state taken at step LIMIT - 1 and set on a freshly made env truncates on the next step, as the
    source does (env.unwrapped.set_state alone leaves TimeLimit's counter at 0: it never truncated)."""
    acts = _actions(LIMIT)
    src = _make()
    src.reset(seed=0)
    for a in acts[:LIMIT - 1]:
        assert not src.step(a)[3]
    state = muse_envs.get_state(src)
    fresh = _make()
    muse_envs.set_state(fresh, pickle.loads(pickle.dumps(state)))  # the state pickles, too
    got, want = fresh.step(acts[-1]), src.step(acts[-1])
    assert got[3] and want[3] and not got[2]  # truncated, not terminated
    assert np.array_equal(got[0]["rgb"], want[0]["rgb"]) and got[1:4] == want[1:4]
    for e in (src, fresh):
        e.close()


def test_set_state_as_the_first_call_then_step():
    """No reset() before set_state: OrderEnforcing's flag comes with the state (it raised ResetNeeded), and a
    state taken right after reset (PassiveEnvChecker has not checked a step yet) steps too."""
    acts = _actions(4, seed=1)
    src = _make(sensors=["thermal"])
    src.reset(seed=4)
    after_reset = muse_envs.get_state(src)
    for a in acts[:2]:
        src.step(a)
    mid = muse_envs.get_state(src)
    ref = [src.step(a) for a in acts[2:]]
    for state, todo in ((mid, acts[2:]), (after_reset, acts[:2])):
        fresh = _make(sensors=("thermal",))  # the same arguments, spelt otherwise
        muse_envs.set_state(fresh, state)
        got = [fresh.step(a) for a in todo]
        if state is mid:
            for (o1, *r1), (o2, *r2) in zip(ref, got):
                assert all(np.array_equal(o1[k], o2[k]) for k in ("rgb", "proprio", "thermal"))
                assert r1 == r2
        fresh.close()
    src.close()


def test_wrapper_counters_come_with_the_state():
    src = RecordEpisodeStatistics(_make())
    src.reset(seed=0)
    for a in _actions(3):
        src.step(a)
    state = muse_envs.get_state(src)
    fresh = RecordEpisodeStatistics(_make())
    muse_envs.set_state(fresh, state)
    assert fresh.episode_lengths == 3 and fresh.episode_returns == src.episode_returns
    assert fresh.env._elapsed_steps == 3 and fresh.env.env._has_reset
    assert 0 <= time.perf_counter() - fresh.episode_start_time < 60
    for e in (src, fresh):
        e.close()


def test_a_state_of_another_wrapper_chain_is_refused():
    src = _make()
    src.reset(seed=0)
    src.step(_actions(1)[0])
    state = muse_envs.get_state(src)
    others = {"InstructionTokens": InstructionTokens(_make()), "max_episode_steps=7": _make(max_episode_steps=7),
              "no PassiveEnvChecker": _make(disable_env_checker=True)}
    for what, other in others.items():
        with pytest.raises(ValueError, match="wrapper chain") as e:
            muse_envs.set_state(other, state)
        msg = str(e.value)
        assert "<TimeLimit(max_episode_steps=6)<OrderEnforcing<PassiveEnvChecker<MuseEnv>>>>" in msg, (what, msg)
        assert other.unwrapped.episode is None, what  # refused before anything changed
        other.close()
    with pytest.raises(ValueError, match="env.unwrapped.set_state"):  # the MuseEnv's own state
        muse_envs.set_state(_make(), src.unwrapped.get_state())
    with pytest.raises(TypeError, match="not a MuseEnvs env"):
        muse_envs.get_state(gym.make("CartPole-v1"))
    src.close()


def test_a_state_of_an_env_made_with_other_arguments_is_refused():
    """MuseEnv.set_state names each differing argument with both values (it accepted them silently)."""
    src = gym.make(ID, image_size=32)
    src.reset(seed=0)
    state = src.unwrapped.get_state()
    assert set(state["args"]) == set(STATE_ARGS)
    other = gym.make(ID, image_size=48, sensors="all")
    with pytest.raises(ValueError) as e:
        other.unwrapped.set_state(state)
    msg = str(e.value)
    for needle in ("image_size", "(32, 32)", "(48, 48)", "sensors", "()", "'thermal', 'acoustic', 'mmwave'"):
        assert needle in msg, (needle, msg)
    assert other.unwrapped.episode is None
    with pytest.raises(ValueError, match="image_size"):  # and through the wrapper-aware helper
        muse_envs.set_state(other, muse_envs.get_state(src))
    for kw, needles in (({"subtask": "can"}, ["subtask", "None", "'can'"]),
                        ({"n_candidates": 2}, ["n_candidates", "2"]),
                        ({"shadows": True}, ["shadows", "False", "True"])):
        e2 = gym.make(ID, image_size=32, **kw)
        with pytest.raises(ValueError) as e:
            e2.unwrapped.set_state(state)
        assert all(n in str(e.value) for n in needles), (kw, str(e.value))
        e2.close()
    # What only changes render(), and the same arguments spelt otherwise, are accepted.
    same = gym.make(ID, image_size=(32, 32), subtask=None, render_mode="rgb_array", render_camera="head_rgb")
    same.unwrapped.set_state(state)
    assert same.unwrapped.episode.instruction == src.unwrapped.episode.instruction
    for e in (src, other, same):
        e.close()

