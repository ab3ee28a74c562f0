"""A uniformly random policy: the benchmark's floor, and the cheapest check that a harness runs end to end."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from policies.base import ACTION_DIM, Policy


class RandomPolicy(Policy):
    """Actions uniform in ``Box(-1, 1, (18,))`` from the policy's own generator.

    ``seed``: the same seed gives the same action sequence, whatever the env does (the draws never depend
    on observations). ``reset`` does not reseed, so successive episodes see different actions, as a fresh
    ``make("random", seed=s)`` run over the same episodes would reproduce."""

    name: ClassVar[str] = "random"

    def __init__(self, seed: int | None = None) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self._steps = 0

    def reset(self, instruction: str, tools: Any = None) -> None:
        self._steps = 0

    def reseed(self, seed: int) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def act(self, obs: dict) -> np.ndarray:
        self._steps += 1
        return self.rng.uniform(-1.0, 1.0, ACTION_DIM).astype(np.float32)

    @property
    def stats(self) -> dict[str, Any]:
        return {"steps": self._steps}
