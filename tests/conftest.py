from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: see muse_envs/__init__.py

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import muse_envs  # noqa: E402,F401
from policies.base import Policy  # noqa: E402

ENV_IDS = list(muse_envs.ENV_IDS)


class HoldStill(Policy):
    """Never moves the wrist; fingers at the middle of their range."""

    name = "hold-still"

    def reset(self, instruction, tools=None):
        pass

    def act(self, obs):
        return np.zeros(18, dtype=np.float32)


def module_env(env_id: str, **kwargs):
    """A module-scoped ``env`` fixture of one env (``env = module_env(ID, ...)`` in a test module)."""

    @pytest.fixture(scope="module")
    def env():
        e = gym.make(env_id, **kwargs)
        yield e
        e.close()

    return env


@pytest.fixture(scope="session")
def env_cache():
    """One env per ID for the whole session: building a scene costs ~1 s."""
    envs: dict[str, gym.Env] = {}

    def get(env_id: str) -> gym.Env:
        if env_id not in envs:
            envs[env_id] = gym.make(env_id)
        return envs[env_id]

    yield get
    for e in envs.values():
        e.close()


@pytest.fixture(scope="session")
def thermal_demos(tmp_path_factory):
    """Two ThermalPickPlace demos at 32 px with DART noise 0.2 and 4-step expert plans (read-only: shared by
    every module that trains or batches on a tiny file; the plans leave the observations unchanged)."""
    from benchmarks.collect import collect

    path = tmp_path_factory.mktemp("thermal_demos") / "demos.h5"
    collect(["MuseEnvs/ThermalPickPlace-v0"], 2, path, image_size=32, noise=0.2, progress=False, plan_chunk=4)
    return path
