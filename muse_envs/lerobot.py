"""The env's observation under LeRobot's keys, for LeRobot-style policies (and the export's datasets).

:class:`LeRobotObservation` renames and converts; it needs no ``lerobot`` package (that pins an older
torch) and keeps the env a plain Gymnasium env: ``check_env`` passes, and ``gym.make(env.spec)`` rebuilds
the wrapped env::

    import gymnasium as gym
    import muse_envs
    from muse_envs.lerobot import LeRobotObservation

    env = LeRobotObservation(gym.make("MuseEnvs/ThermalPickPlace-v0", sensors="all", image_size=64))
    obs, info = env.reset(seed=0)
    obs["observation.images.rgb"]   # (3, 64, 64) float32 in [0, 1]
    obs["task"]                     # the instruction (str)

| key                     | space                                   | from the env's observation               |
|-------------------------|-----------------------------------------|------------------------------------------|
| observation.state       | Box((36,), float32), the env's bounds   | proprio                                  |
| observation.images.rgb  | Box(0, 1, (3, H, W), float32)           | rgb / 255, channels first (default)      |
|                         | or Box(0, 255, (H, W, 3), uint8)        | rgb unchanged (``image="hwc_uint8"``)    |
| observation.<sensor>    | Box((H, W), float32)                    | each enabled sensor's heatmap, unchanged |
| task                    | the env's Text space                    | instruction                              |

Why the default image: a LeRobotDataset item (and so what a policy trained on one saw) holds a video frame
as (3, H, W) float32 in [0, 1], the layout its normalisation stats (``meta/stats.json``, shape (3, 1, 1))
apply to; ``"hwc_uint8"`` is the camera frame as LeRobot's own envs return it (its
``preprocess_observation`` then converts) and as the export encodes it. A policy takes a batch: add the
leading dimension (``torch.from_numpy(x)[None]``; ``task`` as a list of one str). The keys match
``muse-bench export --format lerobot`` (``benchmarks/export_lerobot.py``; its heatmaps with ``--heatmaps``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

STATE_KEY = "observation.state"
IMAGE_KEY = "observation.images.rgb"
TASK_KEY = "task"
IMAGE_FORMATS = ("chw_float32", "hwc_uint8")
SENSORS = ("thermal", "acoustic", "mmwave")


class LeRobotObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """A MuseEnvs observation under LeRobot's keys (module docstring).

    Args:
        env: a MuseEnvs env (a Dict observation with "rgb", "proprio", "instruction" and any sensors).
        image: ``"chw_float32"`` (default: (3, H, W) float32 in [0, 1], what a LeRobot policy takes) or
            ``"hwc_uint8"`` (the frame unchanged).
    """

    def __init__(self, env: gym.Env, image: str = "chw_float32") -> None:
        gym.utils.RecordConstructorArgs.__init__(self, image=image)  # env.spec can rebuild it (gym.make(env.spec))
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        need = ("rgb", "proprio", "instruction")
        if not isinstance(space, spaces.Dict) or any(k not in space.spaces for k in need):
            raise ValueError(f"LeRobotObservation needs a Dict observation space with {list(need)}; got {space}")
        if image not in IMAGE_FORMATS:
            raise ValueError(f"image={image!r} is not allowed; choose one of {IMAGE_FORMATS}")
        self.image = image
        self.sensors = tuple(s for s in SENSORS if s in space.spaces)
        H, W, C = space["rgb"].shape
        rgb = (spaces.Box(0.0, 1.0, (C, H, W), np.float32) if image == "chw_float32"
               else spaces.Box(0, 255, (H, W, C), np.uint8))
        subs: dict[str, spaces.Space] = {STATE_KEY: space["proprio"], IMAGE_KEY: rgb}
        for s in self.sensors:
            subs[f"observation.{s}"] = space[s]
        subs[TASK_KEY] = space["instruction"]
        self.observation_space = spaces.Dict(subs)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        rgb = observation["rgb"]
        if self.image == "chw_float32":
            rgb = np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32) / np.float32(255.0)
        out: dict[str, Any] = {STATE_KEY: np.asarray(observation["proprio"], dtype=np.float32), IMAGE_KEY: rgb}
        for s in self.sensors:
            out[f"observation.{s}"] = observation[s]
        out[TASK_KEY] = observation["instruction"]
        return out
