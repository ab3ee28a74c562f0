"""The privileged scripted expert behind the policy interface, and its "random aim" reference row.

``make("scripted", env=env)`` wraps :class:`muse_envs.experts.scripted.ScriptedExpert`, the project's
teleoperation stand-in: it reads ``env.unwrapped`` (true poses, which drink is hot, which box is full),
which no other policy may do, so it declares ``privileged = True`` and the benchmark reports it as a
reference, not a result.

``aim="random"`` is the row the benchmark needs for "perfect manipulation, no sensing": the same expert,
but at each stage it treats a candidate drawn uniformly from the stage's candidates (from the policy's own
seeded generator) as the target. Its sensing success then sits at chance (1/2 or 1/3 per stage), and its
task success is what a policy that manipulates perfectly but guesses would score. On chained tasks a wrong
first guess changes the scene the second stage sees (e.g. it opens an empty box); that is the guess's
consequence, kept on purpose.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from muse_envs.experts.scripted import ScriptedExpert, Waypoint
from policies.base import Policy, check_action

AIMS = ("target", "random")


class AimedExpert(ScriptedExpert):
    """A :class:`ScriptedExpert` that aims at a uniformly random candidate of each stage.

    The expert's ``_plan_stage`` reads the stage's true target and hands it to ``_plan_pick_place`` or
    ``_plan_open_box``; those two planners are overridden to swap in the drawn candidate, so nothing of the
    expert's own planning is copied here. The draw is made once per (episode, stage) and kept across the
    expert's retries of that stage (a retry re-plans the same object, as a committed robot would).
    """

    def __init__(self, env, noise: float = 0.0, seed: int | None = None,
                 aim_rng: np.random.Generator | None = None) -> None:
        super().__init__(env, noise=noise, seed=seed)
        self.aim_rng = aim_rng if aim_rng is not None else np.random.default_rng()
        self.aimed: dict[int, str] = {}  # stage index -> the candidate aimed at
        self._aim_episode = None

    def reset(self) -> None:
        super().reset()
        self.aimed = {}
        self._aim_episode = None

    def _aim(self) -> str:
        env = self.env
        if env.episode is not self._aim_episode:  # a new episode even if reset() was not called
            self.aimed, self._aim_episode = {}, env.episode
        k = env.scorer.stage
        if k not in self.aimed:
            candidates = sorted(env.episode.stages[k].candidates)  # sorted: the draw must not depend on dict order
            self.aimed[k] = candidates[int(self.aim_rng.integers(len(candidates)))]
        return self.aimed[k]

    def _plan_pick_place(self, inst: str) -> list[Waypoint]:
        return super()._plan_pick_place(self._aim())

    def _plan_open_box(self, box: str) -> list[Waypoint]:
        return super()._plan_open_box(self._aim())


class ScriptedPolicy(Policy):
    """The scripted expert as a :class:`Policy` (privileged: it reads ``env.unwrapped``).

    Arguments: ``env`` (the Gymnasium env the policy will act in, wrapped or not), ``noise`` (std of the
    Gaussian action noise the expert adds, for demo diversity), ``seed`` (its generators; the expert's
    noise uses ``seed`` itself, so ``aim="target"`` acts exactly as ``ScriptedExpert(env, noise, seed)``),
    ``aim`` ("target": the true target; "random": a uniformly drawn candidate per stage, see the module
    docstring).
    """

    name: ClassVar[str] = "scripted"
    privileged: ClassVar[bool] = True

    def __init__(self, env: Any = None, noise: float = 0.0, seed: int | None = None, aim: str = "target") -> None:
        if env is None or not hasattr(env, "unwrapped"):
            raise ValueError("the scripted policy reads the simulator: make it with "
                             "policies.make('scripted', env=env)")
        if aim not in AIMS:
            raise ValueError(f"aim must be one of {AIMS}, got {aim!r}")
        if not np.isfinite(noise) or noise < 0:
            raise ValueError(f"noise must be a finite std >= 0, got {noise!r}")
        self.env = env
        self.noise = float(noise)
        self.seed = seed
        self.aim = aim
        # The aim draws get their own stream, so the same seed gives the same noise with either aim.
        self._aim_rng = np.random.default_rng(None if seed is None else [int(seed), 0xA1])
        self.expert: ScriptedExpert | None = None
        self.tools = None
        self._episodes = 0
        self._steps = 0

    def _build(self) -> ScriptedExpert:
        if self.aim == "random":
            return AimedExpert(self.env, noise=self.noise, seed=self.seed, aim_rng=self._aim_rng)
        return ScriptedExpert(self.env, noise=self.noise, seed=self.seed)

    def reset(self, instruction: str, tools: Any = None) -> None:
        # Built on the first reset, not in __init__: making the policy stays cheap, and the expert's private
        # MjData copies come from the env's model as it is once the harness starts using it.
        if self.expert is None or self.expert.env is not self.env.unwrapped:
            self.expert = self._build()
        self.expert.reset()
        self.tools = tools
        self._episodes += 1
        self._steps = 0

    def reseed(self, seed: int) -> None:
        """New noise and aim streams from ``seed``; the expert is rebuilt with them at the next reset."""
        self.seed = int(seed)
        self._aim_rng = np.random.default_rng([self.seed, 0xA1])
        self.expert = None

    def act(self, obs: dict) -> np.ndarray:
        if self.expert is None:
            raise RuntimeError("ScriptedPolicy.act before reset: call policy.reset(obs['instruction'], tools) "
                               "after env.reset")
        self._steps += 1
        return check_action(self.expert.act(obs), self)

    @property
    def aimed(self) -> dict[int, str]:
        """Stage index -> the instance aimed at this episode (``aim="random"`` only; empty otherwise)."""
        return dict(getattr(self.expert, "aimed", {}))

    @property
    def stats(self) -> dict[str, Any]:
        # per episode only: a count over episodes would differ with which worker ran which trial
        return {"steps": self._steps}
