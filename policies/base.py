"""The one interface every MuseEnvs policy implements (DESIGN.md, "Policies").

A policy is driven episode by episode::

    obs, info = env.reset(seed=seed)
    policy.reset(obs["instruction"], env.unwrapped.tools)   # the harness hands over the tools, once
    while True:
        action = policy.act(obs)                             # (18,) float32 in [-1, 1]
        obs, reward, terminated, truncated, info = env.step(action)
        ...

What a policy sees is what a robot would:

``obs`` (the env's observation dict)
    ``"rgb"``          (H, W, 3) uint8, the head camera;
    ``"proprio"``      (36,) float32: wrist (6) and finger (12) joint positions, then their velocities;
    ``"instruction"``  str, the natural-language instruction;
    ``"thermal"`` / ``"acoustic"`` / ``"mmwave"``  optional (H, W) float32 heatmaps in physical units
                       (deg C, dB, dB), present only for the sensors the env was made with.
``tools`` (:class:`muse_envs.sensors.tools.SensorTools`), the sensors as on-demand tools:
    ``read(sensor)`` -> (H, W) float32 heatmap, ``segment(text)`` -> (H, W) bool mask,
    ``grounded_image(sensor, text)`` -> (H, W, 3) uint8, ``colorize(sensor, heatmap)`` -> (H, W, 3) uint8.
    Each call is counted (``tools.counts``), which is how the benchmark measures sensing cost.

The action is ``Box(-1, 1, (18,))``: wrist delta position (3), wrist delta rotation (3), 12 finger
targets scaled to the joint ranges. :func:`check_action` enforces the contract so a buggy policy fails
with its own name in the message instead of deep inside ``env.step``.

A policy never reads ``info`` (it holds the scorer's verdicts and the true targets) nor ``env.unwrapped``
(the hidden state): stage changes must be inferred from observations. The one declared exception is the
privileged scripted expert (:mod:`policies.scripted`), which says so with ``privileged = True`` so the
benchmark can label its rows as a reference, not a result.

Checkpointable policies subclass :class:`TrainablePolicy`: they describe themselves as a JSON config, a
flat dict of tensors and an optional tokenizer JSON, and rebuild from a
:class:`policies.checkpoint.Checkpoint`; the folder format lives in :mod:`policies.checkpoint`.
"""

from __future__ import annotations

import abc
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # torch stays out of `import policies`: the env side does not need it
    import torch

    from policies.checkpoint import Checkpoint

ACTION_DIM = 18  # muse_envs.robot.hand.ACTION_DIM, repeated so this module needs no MuJoCo import


def _policy_label(policy: Policy | str | None) -> str:
    if policy is None:
        return "policy"
    if isinstance(policy, str):
        return f"policy {policy!r}"
    return f"policy {getattr(policy, 'name', type(policy).__name__)!r} ({type(policy).__name__})"


def check_action(action: Any, policy: Policy | str | None = None) -> np.ndarray:
    """Validate a policy's output against the action contract and return it unchanged.

    The contract: a numpy array of shape (18,), dtype float32, every value finite and in [-1, 1]. The env
    would clip out-of-range values silently, which hides a policy that forgot its output squashing, so
    this refuses them instead. Raises ``ValueError`` naming ``policy`` (an instance or a name) and how to
    fix the output.
    """
    who = _policy_label(policy)
    if not isinstance(action, np.ndarray):
        raise ValueError(f"{who} returned {type(action).__name__}, expected a numpy array of shape "
                         f"({ACTION_DIM},) float32 (convert with np.asarray(a, dtype=np.float32))")
    if action.shape != (ACTION_DIM,):
        raise ValueError(f"{who} returned an action of shape {action.shape}, expected ({ACTION_DIM},): "
                         "3 wrist position deltas, 3 wrist rotation deltas, 12 finger targets")
    if action.dtype != np.float32:
        raise ValueError(f"{who} returned dtype {action.dtype}, expected float32 "
                         "(return a.astype(np.float32))")
    if not np.all(np.isfinite(action)):
        bad = np.flatnonzero(~np.isfinite(action)).tolist()
        raise ValueError(f"{who} returned non-finite values at indices {bad}: {action[bad].tolist()}")
    if np.any(np.abs(action) > 1.0):
        bad = np.flatnonzero(np.abs(action) > 1.0).tolist()
        raise ValueError(f"{who} returned values outside [-1, 1] at indices {bad}: {action[bad].tolist()} "
                         "(squash with tanh or np.clip(a, -1, 1))")
    return action


class Policy(abc.ABC):
    """A policy behind the benchmark's interface (see the module docstring for obs, tools and action).

    Subclasses set ``name`` to their registry name (``policies.REGISTRY``) and implement
    :meth:`reset` and :meth:`act`. ``privileged`` is True only for policies that read the simulator's
    hidden state; the benchmark reports them as references.
    """

    name: ClassVar[str]
    privileged: ClassVar[bool] = False

    @abc.abstractmethod
    def reset(self, instruction: str, tools: Any) -> None:
        """Start an episode: the instruction and the episode's ``SensorTools`` (kept for :meth:`act`)."""

    @abc.abstractmethod
    def act(self, obs: dict) -> np.ndarray:
        """One action, (18,) float32 in [-1, 1], from the current observation dict."""

    def reseed(self, seed: int) -> None:
        """Reset every random stream the policy draws from to ``seed``.

        The benchmark calls it before each episode with the episode's seed, so an episode's actions depend
        on that seed alone, not on which episodes ran before it in the same process: the results are then
        the same whichever worker or executor runs a trial. Deterministic policies need not override it."""

    @property
    def stats(self) -> dict[str, Any]:
        """Counters the benchmark logs per episode (e.g. ``{"sensor_calls": 3, "fallbacks": 0}``).

        Plain JSON values only. Empty unless a policy has something to count."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={getattr(self, 'name', '?')!r})"


class TrainablePolicy(Policy):
    """A policy that can be saved to and loaded from a checkpoint folder (:mod:`policies.checkpoint`).

    The split into config / tensors / tokenizer mirrors the folder's files, so no pickle is ever needed:
    ``config_dict`` goes to ``config.json`` and must rebuild the architecture on its own, ``tensors`` to
    ``model.safetensors``, ``tokenizer_json`` (if not None) to ``tokenizer.json``.
    """

    @abc.abstractmethod
    def config_dict(self) -> dict[str, Any]:
        """The JSON-serialisable config that rebuilds this policy's architecture (no weights)."""

    @abc.abstractmethod
    def tensors(self) -> dict[str, torch.Tensor]:
        """Every tensor needed to restore the weights (usually ``module.state_dict()``)."""

    def tokenizer_json(self) -> str | None:
        """The tokenizer serialised as JSON text (HF ``tokenizers``' ``Tokenizer.to_str()``), or None."""
        return None

    @classmethod
    @abc.abstractmethod
    def from_checkpoint(cls, ckpt: Checkpoint) -> Policy:
        """Rebuild a policy from a validated checkpoint (``policies.load`` calls this).

        Raise :class:`policies.checkpoint.CheckpointError` when the config or tensors do not fit (see
        ``checkpoint.config_from_dict`` and ``checkpoint.assign_tensors``)."""

    def save(self, folder: str | Path, train_log: list[dict] | None = None,
             data_hash: str | None = None) -> Path:
        """Write this policy as a checkpoint folder (atomically; see ``checkpoint.save_checkpoint``)."""
        from policies.checkpoint import save_checkpoint

        return save_checkpoint(folder, self.name, self.config_dict(), self.tensors(),
                               tokenizer_json=self.tokenizer_json(), train_log=train_log, data_hash=data_hash)
