"""A minimal, working template for a new checkpointable policy: copy this file and change the network.

What a policy needs, all shown below in about a hundred lines:

1. A config dataclass (``TemplateConfig``): every field JSON-serialisable, with a default and a comment
   saying what it is; ``__post_init__`` rejects bad values with the value it got. The config alone must
   rebuild the architecture: it is what ``config.json`` stores.
2. A ``torch.nn.Module`` (``TemplateNet``) that maps the observation to an action in [-1, 1] (tanh).
3. A :class:`policies.base.TrainablePolicy` subclass (``TemplatePolicy``) with
   ``name`` (its registry name), ``reset``, ``act`` (observation dict -> (18,) float32, never reading
   ``info`` or ``env.unwrapped``), ``config_dict``, ``tensors`` and ``from_checkpoint``; ``save`` is
   inherited. Use ``checkpoint.config_from_dict`` and ``checkpoint.assign_tensors`` in
   ``from_checkpoint``: they turn a mismatched checkpoint into a ``CheckpointError`` naming the file.

To add your policy ``mypolicy``:

1. Copy this file to ``policies/mypolicy.py`` (or a package ``policies/mypolicy/``), rename the classes
   and set ``name: ClassVar[str] = "mypolicy"``.
2. Register it: a line ``"mypolicy": "policies.mypolicy:MyPolicy"`` in ``policies.REGISTRY``
   (``policies/__init__.py``), or at run time ``policies.register("mypolicy", "pkg.mod:MyPolicy")`` for
   code outside this repository. The string is imported on first use, so ``import policies`` stays light.
3. Then ``policies.make("mypolicy", hidden=128)`` builds one, ``policy.save(folder)`` writes a checkpoint
   and ``policies.load(folder)`` reads it back; copy ``tests/policies/test_template.py`` to keep yours
   working (a rollout in a real env and an exact save/load round trip).

This policy itself is untrained (random weights from ``seed``): a tiny MLP over the proprioception and an
average-pooled RGB thumbnail. It is here to be copied and kept working by its test, not to score.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from policies.base import ACTION_DIM, Policy, TrainablePolicy, check_action
from policies.checkpoint import Checkpoint, assign_tensors, config_from_dict

PROPRIO_DIM = 36  # wrist (6) + finger (12) joint positions, then their velocities


@dataclass
class TemplateConfig:
    """Architecture of :class:`TemplateNet` (everything ``config.json`` needs to rebuild it)."""

    thumb: int = 8  # the RGB frame is average-pooled to thumb x thumb x 3 (any frame size works)
    hidden: int = 64  # width of the two hidden layers
    seed: int = 0  # initial weights (an untrained template still acts reproducibly)

    def __post_init__(self) -> None:
        for key in ("thumb", "hidden"):
            value = getattr(self, key)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"TemplateConfig.{key} must be a positive int, got {value!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"TemplateConfig.seed must be an int, got {self.seed!r}")


class TemplateNet(nn.Module):
    """proprio (B, 36) and rgb (B, 3, H, W) in [0, 1] -> action (B, 18) in [-1, 1]."""

    def __init__(self, cfg: TemplateConfig) -> None:
        super().__init__()
        self.thumb = cfg.thumb
        n_in = PROPRIO_DIM + 3 * cfg.thumb * cfg.thumb
        self.mlp = nn.Sequential(nn.Linear(n_in, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, cfg.hidden),
                                 nn.ReLU(), nn.Linear(cfg.hidden, ACTION_DIM))

    def forward(self, proprio: torch.Tensor, rgb: torch.Tensor) -> torch.Tensor:
        thumb = F.adaptive_avg_pool2d(rgb, self.thumb).flatten(1)  # (B, 3 * thumb * thumb)
        return torch.tanh(self.mlp(torch.cat([proprio, thumb], dim=1)))


class TemplatePolicy(TrainablePolicy):
    """The template policy: ``make("template", thumb=8, hidden=64, seed=0)``."""

    name: ClassVar[str] = "template"

    def __init__(self, **config: Any) -> None:
        self.config = TemplateConfig(**config)
        # Seeded initialisation from a private generator: the global torch RNG is left as it was.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.config.seed)
            self.net = TemplateNet(self.config)
        self.net.eval()
        self._acts = 0

    def reset(self, instruction: str, tools: Any = None) -> None:
        # A learned policy would encode the instruction here; this one ignores it (and the tools).
        self._acts = 0

    @torch.no_grad()
    def act(self, obs: dict) -> np.ndarray:
        proprio = torch.as_tensor(np.asarray(obs["proprio"], dtype=np.float32)).unsqueeze(0)  # (1, 36)
        rgb = torch.as_tensor(np.ascontiguousarray(obs["rgb"])).permute(2, 0, 1).unsqueeze(0)  # (1, 3, H, W)
        action = self.net(proprio, rgb.float() / 255.0)[0].numpy().astype(np.float32)
        self._acts += 1
        return check_action(action, self)

    @property
    def stats(self) -> dict[str, Any]:
        return {"acts": self._acts}

    # --- checkpoint --------------------------------------------------------------------------------
    def config_dict(self) -> dict[str, Any]:
        return asdict(self.config)

    def tensors(self) -> dict[str, torch.Tensor]:
        return dict(self.net.state_dict())

    @classmethod
    def from_checkpoint(cls, ckpt: Checkpoint) -> Policy:
        cfg = config_from_dict(TemplateConfig, ckpt.config, ckpt.folder / "config.json")
        policy = cls(**asdict(cfg))
        assign_tensors(policy.net, ckpt.tensors, ckpt.folder / "model.safetensors")
        return policy
