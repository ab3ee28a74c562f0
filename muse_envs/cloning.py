"""Cloning an env as ``gym.make`` returns it, wrappers and all: :func:`get_state` / :func:`set_state`.

``env.unwrapped.get_state()`` copies the ``MuseEnv`` alone. ``gym.make`` wraps it
(``TimeLimit<OrderEnforcing<PassiveEnvChecker<MuseEnv>>>``) and those wrappers keep state of their own:
``TimeLimit`` counts the episode's steps (without it, a state of step 195 of 200 restored on a fresh env
would run on past 200 steps), ``OrderEnforcing`` refuses ``step()`` until it has seen a ``reset()``. These
functions walk the wrapper chain and carry, besides the env's state, what each wrapper of
``WRAPPER_STATE`` keeps (gymnasium 1.4's wrappers with per-episode state)::

    import gymnasium as gym
    import muse_envs

    env = gym.make("MuseEnvs/PickPlace-v0", image_size=32, max_episode_steps=10)
    env.reset(seed=0)
    for _ in range(8):
        env.step(env.action_space.sample())
    state = muse_envs.get_state(env)
    twin = gym.make("MuseEnvs/PickPlace-v0", image_size=32, max_episode_steps=10)
    muse_envs.set_state(twin, state)          # no reset() needed first
    twin.step(twin.action_space.sample())     # step 9 of 10; step 10 truncates, as in env

:func:`set_state` refuses (``ValueError``, before changing anything) a state whose wrapper chain differs
from the env's (other wrappers, another order, another ``max_episode_steps``), and, through
``MuseEnv.set_state``, a state of an env made with other arguments. Wrappers not in ``WRAPPER_STATE``
(``FilterObservation``, ``FlattenObservation``, ``InstructionTokens``, ...) hold no per-episode state;
``RecordVideo``'s recording (its files, frames and counters) is not carried: the target keeps its own.
The state is plain Python / numpy values: ``copy.deepcopy`` and ``pickle`` work on it.
"""

from __future__ import annotations

import copy
import time
from typing import Any

import gymnasium as gym
from gymnasium.wrappers import (Autoreset, DelayObservation, FrameStackObservation, NormalizeObservation,
                                NormalizeReward, OrderEnforcing, PassiveEnvChecker, RecordEpisodeStatistics,
                                StickyAction, TimeAwareObservation, TimeLimit)

CLONING_VERSION = 1  # the layout of get_state()'s result (the env's own part has MuseEnv's STATE_VERSION)

# The attributes each wrapper keeps between steps (gymnasium 1.4, gymnasium/wrappers/*.py).
WRAPPER_STATE: dict[type, tuple[str, ...]] = {
    TimeLimit: ("_elapsed_steps",),
    OrderEnforcing: ("_has_reset",),
    # _previous_data: the last reset/step output, which the checker compares with the next step's to catch
    # an env that reuses its buffers (a copy shares nothing with the target's, so the check passes).
    PassiveEnvChecker: ("checked_reset", "checked_step", "checked_render", "checked_data_reuse",
                        "_previous_data"),
    # and episode_start_time, carried as the episode's elapsed seconds (a perf_counter() is per process)
    RecordEpisodeStatistics: ("episode_count", "episode_returns", "episode_lengths", "time_queue",
                              "return_queue", "length_queue"),
    Autoreset: ("autoreset",),
    TimeAwareObservation: ("timesteps",),
    FrameStackObservation: ("obs_queue", "padding_value"),
    DelayObservation: ("observation_queue",),
    StickyAction: ("last_action", "is_sticky_actions", "num_repeats", "repeats_taken"),
    NormalizeObservation: ("obs_rms",),
    NormalizeReward: ("return_rms", "discounted_reward"),
}


def _muse_env_class() -> type:
    from muse_envs.env import MuseEnv  # here, not at import: `import muse_envs` stays light

    return MuseEnv


def _layers(env: gym.Env) -> list[gym.Wrapper]:
    """The wrappers from the outermost in; TypeError if the chain does not end in a MuseEnv."""
    out, e = [], env
    while isinstance(e, gym.Wrapper):
        out.append(e)
        e = e.env
    if not isinstance(e, _muse_env_class()):
        raise TypeError(f"muse_envs cloning: {env!r} is not a MuseEnvs env (its innermost env is "
                        f"{type(e).__name__}); give an env from gym.make('MuseEnvs/...') or a MuseEnv")
    return out


def _describe(w: gym.Wrapper) -> str:
    """A wrapper as the chain check compares it: its class, and the step limit of a TimeLimit."""
    name = f"{type(w).__module__}.{type(w).__qualname__}"
    if isinstance(w, TimeLimit):
        name += f"(max_episode_steps={w._max_episode_steps})"
    return name


def _fields(w: gym.Wrapper) -> tuple[str, ...]:
    names: list[str] = []
    for cls in type(w).__mro__:
        names += [f for f in WRAPPER_STATE.get(cls, ()) if f not in names]
    return tuple(names)


def _short(chain: list[str]) -> str:
    names = []
    for c in chain:
        head, paren, tail = c.partition("(")
        names.append(head.rsplit(".", 1)[-1] + paren + tail)
    names.append("MuseEnv")
    return "".join(f"<{n}" for n in names) + ">" * len(names)


def get_state(env: gym.Env) -> dict[str, Any]:
    """A copy of everything the next steps of ``env`` (a ``gym.make`` env or a bare ``MuseEnv``) depend
    on: ``MuseEnv.get_state()`` plus the state of each wrapper of ``WRAPPER_STATE`` in its chain.

    Raises ``RuntimeError`` before the first ``reset()`` and ``TypeError`` for an env that is not a
    MuseEnvs env (a vector env: clone its sub-envs where they live in this process).
    """
    layers = _layers(env)
    wrappers = []
    for w in layers:
        fields = {f: copy.deepcopy(getattr(w, f)) for f in _fields(w) if hasattr(w, f)}
        if isinstance(w, RecordEpisodeStatistics):
            start = w.episode_start_time
            fields["episode_time_s"] = None if start < 0 else time.perf_counter() - start
        wrappers.append(fields)
    return {"version": CLONING_VERSION, "chain": [_describe(w) for w in layers], "wrappers": wrappers,
            "env": env.unwrapped.get_state()}


def set_state(env: gym.Env, state: dict[str, Any]) -> None:
    """Restore a :func:`get_state` result on ``env``, made as the source was (same ID, arguments and
    wrappers); it need not have been reset. Refuses with ``ValueError``, before changing anything, a
    state whose wrapper chain differs from ``env``'s, or of an env made with other arguments. The state
    itself is not modified: restore it again at will."""
    if not isinstance(state, dict) or state.get("version") != CLONING_VERSION or "chain" not in state:
        hint = (" (that is env.unwrapped.get_state()'s result: restore it with env.unwrapped.set_state, or "
                "take muse_envs.get_state(env))" if isinstance(state, dict) and "data" in state else "")
        raise ValueError(f"muse_envs.set_state: not a muse_envs.get_state() result of version "
                         f"{CLONING_VERSION}{hint}")
    layers = _layers(env)
    chain = [_describe(w) for w in layers]
    if chain != state["chain"]:
        theirs, mine = _short(state["chain"]), _short(chain)
        if theirs == mine:  # classes of the same name from other modules
            theirs, mine = state["chain"], chain
        raise ValueError(f"muse_envs.set_state: the state's wrapper chain {theirs} differs from this env's "
                         f"{mine}; wrap the env as the one the state came from (same wrappers, order and "
                         "max_episode_steps)")
    env.unwrapped.set_state(state["env"])  # checks the env's arguments before it changes anything
    for w, fields in zip(layers, state["wrappers"]):
        for f, v in fields.items():
            if f == "episode_time_s":
                w.episode_start_time = -1 if v is None else time.perf_counter() - v
            else:
                setattr(w, f, copy.deepcopy(v))
