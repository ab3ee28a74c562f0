"""Any stable-baselines3 model behind the policy interface, saved in our checkpoint format (no pickle).

    from stable_baselines3 import PPO
    from muse_envs.wrappers import InstructionTokens
    import policies

    env = InstructionTokens(gym.make("MuseEnvs/PickPlace-v0", image_size=48))
    model = PPO("MultiInputPolicy", env).learn(10_000)
    policy = policies.make("sb3", model=model)      # acts in the *unwrapped* env, like any other policy
    policy.save("runs/ppo_pickplace")               # config.json + model.safetensors, no pickle
    policy = policies.load("runs/ppo_pickplace")    # rebuilt from the spaces, the tensors assigned

**Observations.** SB3 trains on the :class:`muse_envs.wrappers.InstructionTokens`-wrapped env (SB3 cannot
hold the ``Text`` instruction); the benchmark hands policies the env's own observation dict. ``act`` applies
the wrapper's transform (``encode_instruction`` with the model's code length, the wrapper's own function)
and then calls ``model.predict(obs, deterministic=True)``, so it gives exactly the action the model gives on
the wrapped env at the same state. An observation already encoded (from a wrapped env) is passed through.

**Checkpoint.** SB3's own ``.zip`` pickles the model (cloudpickle) and its ``policy.save`` uses
``torch.load(weights_only=False)``; neither is used here. ``config.json``'s policy config holds::

    {"algo": "PPO", "policy": "MultiInputPolicy",            # the algorithm and its policy alias
     "observation_space": {...}, "action_space": {...},      # spaces as JSON (shape, dtype, bounds)
     "policy_kwargs": {...},                                 # the policy's constructor arguments
     "instruction_max_length": 200, "sb3_version": "2.x"}

``policy_kwargs`` is SB3's ``policy._get_constructor_parameters()`` (what its ``BasePolicy.save`` records)
minus the spaces and the learning-rate schedule, plus ``share_features_extractor``. Classes in it
(``activation_fn``, ``features_extractor_class``, ``optimizer_class``) are stored as ``"module:QualName"``
and resolved on load only from ``torch``, ``stable_baselines3`` and ``sb3_contrib``; any other value that is
not plain JSON makes ``save`` raise, naming the key. ``model.safetensors`` holds ``model.policy.state_dict()``.

Loading rebuilds ``ALGO.policy_aliases[policy](obs_space, act_space, lr_schedule, **policy_kwargs)`` on the
CPU and assigns the tensors strictly (:func:`policies.checkpoint.assign_tensors`). The loaded adapter
predicts with that policy's ``predict`` (which is what ``BaseAlgorithm.predict`` delegates to); it carries
no optimizer state or rollout buffer, so it is for evaluation, not for resuming SB3 training.

Limits: recurrent policies (sb3_contrib's ``RecurrentPPO``) would need their hidden state carried between
calls and are refused; the model's action space must be the env's ``Box(-1, 1, (18,))``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from gymnasium import spaces

from muse_envs.wrappers import encode_instruction
from policies.base import ACTION_DIM, TrainablePolicy, check_action
from policies.checkpoint import CONFIG_FILE, MODEL_FILE, Checkpoint, CheckpointError, assign_tensors

if TYPE_CHECKING:
    import torch

# Packages whose classes a checkpoint's policy_kwargs may name (resolved by import + getattr on load).
CLASS_PACKAGES = ("torch", "stable_baselines3", "sb3_contrib")
ALGO_PACKAGES = ("stable_baselines3", "sb3_contrib")
_DROPPED_KWARGS = ("observation_space", "action_space", "lr_schedule")


# --- spaces as JSON -----------------------------------------------------------------------------------
def _scalar_json(x: Any, dtype: np.dtype) -> int | float | str | bool:
    if np.issubdtype(dtype, np.bool_):
        return bool(x)
    if np.issubdtype(dtype, np.integer):
        return int(x)
    x = float(x)
    if np.isnan(x):
        raise ValueError("a space bound is NaN; it cannot be stored")
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x  # a float32 bound is exact as a double, and repr round-trips it


def _bound_json(a: np.ndarray) -> Any:
    """A uniform bound as one value, otherwise the flat list (row-major, the space's shape restores it)."""
    flat = np.asarray(a).ravel()
    if flat.size and np.all(flat == flat[0]):
        return _scalar_json(flat[0], flat.dtype)
    return [_scalar_json(v, flat.dtype) for v in flat]


def _bound_array(v: Any, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    vals = [float(x) if isinstance(x, str) else x for x in (v if isinstance(v, list) else [v])]
    arr = np.asarray(vals, dtype=np.float64 if np.issubdtype(dtype, np.floating) else None)
    if arr.size == 1:
        return np.full(shape, arr.ravel()[0]).astype(dtype)
    if arr.size != int(np.prod(shape)):
        raise ValueError(f"bound of {arr.size} values does not fit shape {list(shape)}")
    return arr.reshape(shape).astype(dtype)


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """A JSON description of a Box / Discrete / MultiDiscrete / MultiBinary / Dict space (bounds included)."""
    if isinstance(space, spaces.Dict):
        return {"type": "Dict", "spaces": {k: space_to_json(s) for k, s in space.spaces.items()}}
    if isinstance(space, spaces.Box):
        return {"type": "Box", "shape": list(space.shape), "dtype": np.dtype(space.dtype).name,
                "low": _bound_json(space.low), "high": _bound_json(space.high)}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiDiscrete):
        return {"type": "MultiDiscrete", "nvec": np.asarray(space.nvec).tolist(), "dtype": np.dtype(space.dtype).name}
    if isinstance(space, spaces.MultiBinary):
        n = space.n
        return {"type": "MultiBinary", "n": n if isinstance(n, int) else list(np.asarray(n).tolist())}
    raise ValueError(f"cannot describe a {type(space).__name__} space as JSON (supported: Box, Discrete, "
                     "MultiDiscrete, MultiBinary, Dict)")


def space_from_json(d: Any) -> spaces.Space:
    """The space :func:`space_to_json` described; ValueError on a malformed description."""
    if not isinstance(d, dict) or "type" not in d:
        raise ValueError(f"a space description must be an object with a 'type', got {d!r}")
    kind = d["type"]
    if kind == "Dict":
        return spaces.Dict({k: space_from_json(s) for k, s in d["spaces"].items()})
    if kind == "Box":
        shape, dtype = tuple(int(n) for n in d["shape"]), np.dtype(d["dtype"])
        return spaces.Box(_bound_array(d["low"], shape, dtype), _bound_array(d["high"], shape, dtype), shape, dtype)
    if kind == "Discrete":
        return spaces.Discrete(int(d["n"]), start=int(d.get("start", 0)))
    if kind == "MultiDiscrete":
        return spaces.MultiDiscrete(np.asarray(d["nvec"]), dtype=np.dtype(d["dtype"]))
    if kind == "MultiBinary":
        return spaces.MultiBinary(d["n"])
    raise ValueError(f"unknown space type {kind!r}")


# --- policy constructor arguments as JSON ---------------------------------------------------------------
def _class_path(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _resolve_class(path: str) -> type:
    module_name, _, qualname = path.partition(":")
    if not qualname or module_name.split(".")[0] not in CLASS_PACKAGES:
        raise ValueError(f"class {path!r} is not allowed: only classes from {list(CLASS_PACKAGES)} are loaded")
    obj: Any = importlib.import_module(module_name)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    if not isinstance(obj, type):
        raise ValueError(f"{path!r} is not a class")
    return obj


def _kwarg_to_json(key: str, value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        if not np.isfinite(value):
            raise ValueError(f"policy_kwargs[{key!r}] = {value!r} is not finite")
        return value
    if isinstance(value, (list, tuple)):
        return [_kwarg_to_json(key, v) for v in value]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise ValueError(f"policy_kwargs[{key!r}] has non-string keys: {list(value)}")
        if "__class__" in value:
            raise ValueError(f"policy_kwargs[{key!r}] uses the reserved key '__class__'")
        return {k: _kwarg_to_json(f"{key}.{k}", v) for k, v in value.items()}
    if isinstance(value, type):
        path = _class_path(value)
        if value.__module__.split(".")[0] not in CLASS_PACKAGES:
            raise ValueError(f"policy_kwargs[{key!r}] is {path}; only classes from {list(CLASS_PACKAGES)} can be "
                             "saved without pickle (register your own class in one of them, or save another way)")
        return {"__class__": path}
    raise ValueError(f"policy_kwargs[{key!r}] is a {type(value).__name__} ({value!r}), which is not JSON; "
                     "pass plain values or classes from torch / stable_baselines3 in policy_kwargs")


def _kwarg_from_json(value: Any) -> Any:
    if isinstance(value, list):
        return [_kwarg_from_json(v) for v in value]
    if isinstance(value, dict):
        if set(value) == {"__class__"}:
            return _resolve_class(value["__class__"])
        return {k: _kwarg_from_json(v) for k, v in value.items()}
    return value


def policy_kwargs_json(sb3_policy: Any) -> dict[str, Any]:
    """The constructor arguments that rebuild ``sb3_policy`` (spaces and lr schedule left out), as JSON."""
    params = dict(sb3_policy._get_constructor_parameters())
    if hasattr(sb3_policy, "share_features_extractor"):  # not in SB3's list, but it changes the state dict
        params["share_features_extractor"] = bool(sb3_policy.share_features_extractor)
    return {k: _kwarg_to_json(k, v) for k, v in params.items() if k not in _DROPPED_KWARGS}


def _algo_class(name: str) -> type:
    for pkg in ALGO_PACKAGES:
        try:
            module = importlib.import_module(pkg)
        except ImportError:
            continue
        cls = getattr(module, name, None)
        if isinstance(cls, type) and hasattr(cls, "policy_aliases"):
            return cls
    raise ValueError(f"unknown SB3 algorithm {name!r} (looked in {list(ALGO_PACKAGES)})")


class SB3Policy(TrainablePolicy):
    """A stable-baselines3 model (or its policy network) behind :class:`policies.base.Policy`.

    Args:
        model: a trained ``BaseAlgorithm`` (``PPO``, ``SAC``, ...) whose observation space is the
            ``InstructionTokens``-wrapped MuseEnvs dict; or, with ``algo``, a bare SB3 ``BasePolicy``
            (that is what :meth:`from_checkpoint` passes).
        algo: the algorithm's class name; taken from ``model`` when it is an algorithm.
        policy_alias: the algorithm's name for the policy class (``"MultiInputPolicy"``); looked up in
            ``policy_aliases`` when not given.
    """

    name: ClassVar[str] = "sb3"

    def __init__(self, model: Any, algo: str | None = None, policy_alias: str | None = None) -> None:
        from stable_baselines3.common.base_class import BaseAlgorithm
        from stable_baselines3.common.policies import BasePolicy

        if isinstance(model, BaseAlgorithm):
            if algo is not None and algo != type(model).__name__:
                raise ValueError(f"algo={algo!r} but the model is a {type(model).__name__}")
            self.model, self.sb3_policy, self.algo = model, model.policy, type(model).__name__
        elif isinstance(model, BasePolicy):
            if algo is None:
                raise ValueError("a bare SB3 policy needs algo='PPO' (or the algorithm it came from) to be saved")
            self.model, self.sb3_policy, self.algo = None, model, algo
        else:
            raise ValueError(f"model must be a stable-baselines3 algorithm (e.g. PPO) or policy, got "
                             f"{type(model).__name__}")
        algo_cls = _algo_class(self.algo)
        if policy_alias is None:
            found = [a for a, c in algo_cls.policy_aliases.items() if c is type(self.sb3_policy)]
            if not found:
                raise ValueError(f"{type(self.sb3_policy).__name__} is not one of {self.algo}'s policy aliases "
                                 f"{sorted(algo_cls.policy_aliases)}; only those can be rebuilt from a checkpoint")
            policy_alias = found[0]
        elif algo_cls.policy_aliases.get(policy_alias) is not type(self.sb3_policy):
            raise ValueError(f"policy_alias {policy_alias!r} of {self.algo} is not {type(self.sb3_policy).__name__}")
        self.policy_alias = policy_alias
        if "Recurrent" in type(self.sb3_policy).__name__:
            raise ValueError(f"{type(self.sb3_policy).__name__} keeps a hidden state between steps; this adapter "
                             "handles feed-forward policies only")
        obs_space, act_space = self.sb3_policy.observation_space, self.sb3_policy.action_space
        inst = obs_space.spaces.get("instruction") if isinstance(obs_space, spaces.Dict) else None
        if not (isinstance(inst, spaces.Box) and len(inst.shape) == 1 and np.issubdtype(inst.dtype, np.integer)):
            raise ValueError(f"the model's observation space must be the InstructionTokens-wrapped dict with a "
                             f"(max_length,) integer 'instruction'; got {obs_space} (train it on "
                             "muse_envs.wrappers.InstructionTokens(env))")
        if not (isinstance(act_space, spaces.Box) and act_space.shape == (ACTION_DIM,)):
            raise ValueError(f"the model's action space is {act_space}; MuseEnvs acts with Box(-1, 1, ({ACTION_DIM},))")
        self.max_length = int(inst.shape[0])
        self.keys = tuple(obs_space.spaces)
        self._predictor = self.model if self.model is not None else self.sb3_policy  # same predict either way
        self._acts = 0

    # --- acting ----------------------------------------------------------------------------------------
    def observation(self, obs: dict) -> dict[str, Any]:
        """``obs`` as the ``InstructionTokens``-wrapped env gives it (the wrapper's encode function)."""
        out = dict(obs)
        text = obs.get("instruction")
        if isinstance(text, str):
            out["instruction"] = encode_instruction(text, self.max_length)
        elif not (isinstance(text, np.ndarray) and text.shape == (self.max_length,)):
            raise ValueError(f"obs['instruction'] must be the instruction str (or its ({self.max_length},) codes), "
                             f"got {type(text).__name__}")
        if set(out) != set(self.keys):
            missing, extra = sorted(set(self.keys) - set(out)), sorted(set(out) - set(self.keys))
            raise ValueError(f"{self.algo} model was trained on observation keys {sorted(self.keys)}; this obs "
                             f"lacks {missing} and has extra {extra} (make the env with the same sensors)")
        return out

    def reset(self, instruction: str, tools: Any = None) -> None:
        if isinstance(instruction, str):
            encode_instruction(instruction, self.max_length)  # refuse an instruction that cannot be encoded now
        self._acts = 0

    def act(self, obs: dict) -> np.ndarray:
        action, _ = self._predictor.predict(self.observation(obs), deterministic=True)
        self._acts += 1
        return check_action(np.asarray(action, dtype=np.float32), self)

    @property
    def stats(self) -> dict[str, Any]:
        return {"acts": self._acts}

    # --- checkpoint ------------------------------------------------------------------------------------
    def config_dict(self) -> dict[str, Any]:
        import stable_baselines3

        p = self.sb3_policy
        cfg = {"algo": self.algo, "policy": self.policy_alias,
               "observation_space": space_to_json(p.observation_space),
               "action_space": space_to_json(p.action_space),
               "policy_kwargs": policy_kwargs_json(p), "instruction_max_length": self.max_length,
               "sb3_version": stable_baselines3.__version__}
        for key in ("observation_space", "action_space"):  # fail at save, not at load
            if space_from_json(cfg[key]) != getattr(p, key):
                raise ValueError(f"{key} {getattr(p, key)} does not survive its JSON description")
        return cfg

    def tensors(self) -> dict[str, torch.Tensor]:
        return dict(self.sb3_policy.state_dict())

    @classmethod
    def from_checkpoint(cls, ckpt: Checkpoint) -> SB3Policy:
        cfg = ckpt.config
        where = ckpt.folder / CONFIG_FILE
        need = ("algo", "policy", "observation_space", "action_space", "policy_kwargs")
        missing = [k for k in need if k not in cfg]
        if missing:
            raise CheckpointError(f"{where}: the sb3 config lacks {missing} (needs {list(need)})")
        try:
            algo_cls = _algo_class(cfg["algo"])
            if cfg["policy"] not in algo_cls.policy_aliases:
                raise ValueError(f"{cfg['algo']} has no policy {cfg['policy']!r} "
                                 f"(known: {sorted(algo_cls.policy_aliases)})")
            policy_cls = algo_cls.policy_aliases[cfg["policy"]]
            obs_space = space_from_json(cfg["observation_space"])
            act_space = space_from_json(cfg["action_space"])
            kwargs = _kwarg_from_json(cfg["policy_kwargs"])
            if not isinstance(kwargs, dict):
                raise ValueError(f"policy_kwargs must be an object, got {type(kwargs).__name__}")
            sb3_policy = policy_cls(obs_space, act_space, lambda _progress: 0.0, **kwargs)
        except (ValueError, TypeError, KeyError, AttributeError, ImportError) as e:
            raise CheckpointError(f"{where}: cannot rebuild the SB3 policy: {e}") from None
        assign_tensors(sb3_policy, ckpt.tensors, ckpt.folder / MODEL_FILE)
        sb3_policy.set_training_mode(False)
        try:
            return cls(sb3_policy, algo=cfg["algo"], policy_alias=cfg["policy"])
        except ValueError as e:
            raise CheckpointError(f"{where}: {e}") from None

    def __repr__(self) -> str:
        return f"SB3Policy({self.algo}, {self.policy_alias})"
