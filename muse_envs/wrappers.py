"""Wrappers that fit MuseEnvs to libraries with fixed-shape observations (stable-baselines3 and the like).

The env's ``obs["instruction"]`` is a ``str`` in a ``Text`` space: Gymnasium's own tools carry it, but
stable-baselines3 needs every observation to be a numpy array with a shape (its ``check_env`` says "must
be a numpy array"; its vec env fails with ``TypeError: 'NoneType' object is not iterable``).
:class:`InstructionTokens` turns the instruction into a fixed-length integer array:

    import gymnasium as gym
    import muse_envs
    from muse_envs.wrappers import InstructionTokens

    env = InstructionTokens(gym.make("MuseEnvs/ThermalPickPlace-v0", image_size=64))
    obs, info = env.reset(seed=0)
    obs["instruction"]            # (200,) int64 character codes, 0 = padding
    env.decode(obs["instruction"])  # back to the str

To drop the instruction instead, use Gymnasium's own
``gymnasium.wrappers.FilterObservation(env, ["rgb", "proprio"])`` (keep any sensor keys you enabled).

Observation dict after :class:`InstructionTokens` (all numpy arrays, every space a ``Box``):

| key          | space                               | meaning                                              |
|--------------|-------------------------------------|------------------------------------------------------|
| rgb          | Box(0, 255, (H, W, 3), uint8)       | head RGB camera (unchanged)                          |
| proprio      | Box((36,), float32)                 | wrist + finger joint positions, then velocities      |
| instruction  | Box(0, len(VOCAB), (max_length,), int64) | character codes: VOCAB[c - 1] for c >= 1, 0 pads |
| thermal ...  | Box((H, W), float32)                | each enabled sensor's heatmap (unchanged)            |
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from muse_envs.env import INSTRUCTION_CHARSET

VOCAB = INSTRUCTION_CHARSET  # token c >= 1 is VOCAB[c - 1]; 0 is padding
_CODE = {ch: i + 1 for i, ch in enumerate(VOCAB)}


def encode_instruction(text: str, max_length: int) -> np.ndarray:
    """(max_length,) int64 character codes of ``text`` (0-padded); ValueError if it does not fit."""
    if len(text) > max_length:
        raise ValueError(f"instruction of {len(text)} characters does not fit max_length={max_length}: {text!r}")
    bad = sorted({ch for ch in text if ch not in _CODE})
    if bad:
        raise ValueError(f"instruction {text!r} has characters outside the vocabulary: {bad}")
    out = np.zeros(max_length, dtype=np.int64)
    out[:len(text)] = [_CODE[ch] for ch in text]
    return out


def decode_instruction(tokens: np.ndarray) -> str:
    """The ``str`` that :func:`encode_instruction` encoded (padding dropped)."""
    return "".join(VOCAB[int(c) - 1] for c in np.asarray(tokens).ravel() if c > 0)


class InstructionTokens(gym.ObservationWrapper):
    """``obs["instruction"]``: ``str`` -> ``(max_length,)`` int64 character codes (module docstring).

    Args:
        env: a MuseEnvs env (or any env with a Dict observation holding a ``Text`` "instruction").
        max_length: the length of the code array (default 200, the ``Text`` space's own limit, so every
            instruction fits; the longest built-in instruction has under 100 characters). An instruction
            longer than this raises ``ValueError`` rather than being cut.

    Character-level codes keep the wrapper free of any tokenizer; a policy embeds them (vocabulary
    ``len(VOCAB) + 1`` with padding 0) or maps them back with :meth:`decode`.
    """

    def __init__(self, env: gym.Env, max_length: int = 200) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or not isinstance(space.spaces.get("instruction"), spaces.Text):
            raise ValueError(f"InstructionTokens needs a Dict observation space with a Text 'instruction'; got {space}")
        if isinstance(max_length, bool) or not isinstance(max_length, (int, np.integer)) or max_length < 1:
            raise ValueError(f"max_length={max_length!r} is not allowed; give an int >= 1")
        self.max_length = int(max_length)
        subs = dict(space.spaces)
        subs["instruction"] = spaces.Box(0, len(VOCAB), (self.max_length,), np.int64)
        self.observation_space = spaces.Dict(subs)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        out = dict(observation)
        out["instruction"] = encode_instruction(observation["instruction"], self.max_length)
        return out

    @staticmethod
    def decode(tokens: np.ndarray) -> str:
        """The instruction text of a code array."""
        return decode_instruction(tokens)
