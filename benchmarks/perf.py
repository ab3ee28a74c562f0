"""Speed of every env ID on one core: env steps/s with the RGB observation (128 x 128) beside the
physics-only rate of the same model, measured side by side in one run.

    python -m benchmarks.perf [--steps 300] [--ids ...]

"physics" = the same control step (20 substeps of mj_step, random actions) without rendering or
observation assembly; "env" = the full env.step() with its RGB observation. Mesa's llvmpipe is pinned to
one thread (LP_NUM_THREADS=1) so the figures are one-core figures.
"""

from __future__ import annotations

import os

os.environ.setdefault("LP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import time  # noqa: E402

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import muse_envs  # noqa: E402


def measure(env_id: str, steps: int, seed: int = 0) -> dict[str, float]:
    env = gym.make(env_id)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, 18)).astype(np.float32)
    # env steps/s, full observation
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = u.step(a)
        if term:
            u.reset(seed=seed)
    env_rate = steps / (time.perf_counter() - t0)
    # physics only, same model and the same kind of actions
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        u.wrist_target = u.hand.integrate_wrist(u.wrist_target, a[:6])
        u.hand.set_ctrl(u.data, u.wrist_target, u.hand.finger_targets(a[6:]))
        mujoco.mj_step(u.model, u.data, nstep=u.n_substeps)
    phys_rate = steps / (time.perf_counter() - t0)
    # render only
    t0 = time.perf_counter()
    for _ in range(steps):
        u.render_rgb()
    render_ms = (time.perf_counter() - t0) / steps * 1e3
    env.close()
    return {"env_steps_per_s": env_rate, "physics_steps_per_s": phys_rate, "render_ms": render_ms}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--ids", nargs="*", default=list(muse_envs.ENV_IDS))
    a = p.parse_args(argv)
    rows = [(i, measure(i, a.steps)) for i in tqdm(a.ids, desc="perf")]
    print(f"{'env id':34s} {'env steps/s':>12s} {'physics steps/s':>16s} {'ratio':>6s} {'render ms':>10s}")
    for env_id, r in rows:
        print(f"{env_id:34s} {r['env_steps_per_s']:12.0f} {r['physics_steps_per_s']:16.0f} "
              f"{r['env_steps_per_s'] / r['physics_steps_per_s']:6.2f} {r['render_ms']:10.2f}")


if __name__ == "__main__":
    main()
