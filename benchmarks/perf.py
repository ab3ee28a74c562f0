"""Speed of every env ID on one core: env steps/s with the RGB observation (128 x 128) beside the
physics-only rate of the same model, measured side by side in one run.

    python -m benchmarks.perf [--steps 300] [--ids ...]

"physics" = the same control step (20 substeps of mj_step, random actions) without rendering or
observation assembly; "env" = the full env.step() with its RGB observation. "render ms" is the env's RGB
frame alone (a buffer of the frame's size, ``muse_envs.rendering``), alternated frame by frame with a
renderer on the model's default 640 x 480 buffer ("640x480-buffer ms"), which must draw the same pixels.
Mesa's llvmpipe rasterises in the calling thread (LP_NUM_THREADS=0, also muse_envs's default;
benchmarks/render_threads.py compares the settings) so the figures are one-core figures.

``--sensors`` adds, per ID: ms per ``tools.read`` of each sensor at its default resolution (a fresh render
each time: one read after every random-action step, so the radar's per-object caches and the thermal
camera's incremental segmentation see a moving hand), and env steps/s with ``sensors="all"`` beside the
RGB-only env, in the same run. The machine is shared: compare the two columns of one run (or runs
alternated back to back), not figures from different runs. OpenBLAS is pinned to one
thread too (OPENBLAS_NUM_THREADS=1): the beamformers' small matrix products run 10-100x SLOWER with
OpenBLAS threads on a busy 2-core machine (measured: an acoustic beamform 0.8 ms on one thread, 125 ms
with two threads while the other core was busy).
"""

from __future__ import annotations

import os

os.environ.setdefault("LP_NUM_THREADS", "0")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import time  # noqa: E402

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import muse_envs  # noqa: E402


def _steps_per_s(u, actions: np.ndarray, seed: int) -> float:
    """Env steps/s of ``u.step`` over ``actions`` (resetting with ``seed`` when an episode ends)."""
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, _, _ = u.step(a)
        if term:
            u.reset(seed=seed)
    return len(actions) / (time.perf_counter() - t0)


def measure(env_id: str, steps: int, seed: int = 0) -> dict[str, float]:
    env = gym.make(env_id)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, 18)).astype(np.float32)
    env.reset(seed=seed)
    env_rate = _steps_per_s(u, actions, seed)  # full observation
    # physics only, same model and the same kind of actions
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        u.wrist_target = u.hand.integrate_wrist(u.wrist_target, a[:6])
        u.hand.set_ctrl(u.data, u.wrist_target, u.hand.finger_targets(a[6:]))
        mujoco.mj_step(u.model, u.data, nstep=u.n_substeps)
    phys_rate = steps / (time.perf_counter() - t0)
    # render only: the env's frame-sized buffer (muse_envs.rendering) alternated with a renderer on the
    # model's default 640 x 480 offscreen buffer, which must give the same pixels
    u.render_rgb()
    h, w = u.cfg.image_size
    default = mujoco.Renderer(u.model, h, w)
    sized_s = default_s = 0.0
    for _ in range(steps):
        t0 = time.perf_counter()
        img = u.render_rgb()
        t1 = time.perf_counter()
        default.update_scene(u.data, "head_rgb")
        ref = default.render()
        default_s += time.perf_counter() - t1
        sized_s += t1 - t0
    if not np.array_equal(img, ref):
        raise AssertionError(f"{env_id}: the frame-sized buffer renders a different image")
    default.close()
    env.close()
    return {"env_steps_per_s": env_rate, "physics_steps_per_s": phys_rate, "render_ms": sized_s / steps * 1e3,
            "render_default_ms": default_s / steps * 1e3}


SENSORS = ("thermal", "acoustic", "mmwave")


def measure_sensors(env_id: str, steps: int, seed: int = 0) -> dict[str, float]:
    """ms per read of each sensor, and env steps/s with all sensors vs RGB only (same actions, same run)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, 18)).astype(np.float32)
    out: dict[str, float] = {}
    env = gym.make(env_id)  # RGB only: tools exist but nothing is read
    u = env.unwrapped
    for s in SENSORS:
        u.reset(seed=seed)
        u.tools.read(s)  # build the sensor (renderer, caches) outside the timing
        total = 0.0
        for a in actions:
            _, _, term, _, _ = u.step(a)
            if term:
                u.reset(seed=seed)
            t0 = time.perf_counter()
            u.tools.read(s)
            total += time.perf_counter() - t0
        out[f"{s}_ms"] = total / steps * 1e3
    for key, sensors in (("rgb_steps_per_s", "none"), ("all_steps_per_s", "all")):
        e = gym.make(env_id, sensors=sensors)
        ue = e.unwrapped
        ue.reset(seed=seed)
        ue.step(actions[0])
        ue.reset(seed=seed)
        out[key] = _steps_per_s(ue, actions, seed)
        e.close()
    env.close()
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--ids", nargs="*", default=list(muse_envs.ENV_IDS))
    p.add_argument("--sensors", action="store_true", help="also time the sensor reads and all-sensor env steps")
    a = p.parse_args(argv)
    rows = [(i, measure(i, a.steps)) for i in tqdm(a.ids, desc="perf")]
    print(f"{'env id':34s} {'env steps/s':>12s} {'physics steps/s':>16s} {'ratio':>6s} {'render ms':>10s} "
          f"{'640x480-buffer ms':>18s}")
    for env_id, r in rows:
        print(f"{env_id:34s} {r['env_steps_per_s']:12.0f} {r['physics_steps_per_s']:16.0f} "
              f"{r['env_steps_per_s'] / r['physics_steps_per_s']:6.2f} {r['render_ms']:10.2f} "
              f"{r['render_default_ms']:18.2f}")

    if a.sensors:
        srows = [(i, measure_sensors(i, a.steps)) for i in tqdm(a.ids, desc="sensors")]
        print(f"\n{'env id':34s} {'thermal ms':>10s} {'acoustic ms':>11s} {'mmwave ms':>10s} "
              f"{'RGB steps/s':>12s} {'all-sensor steps/s':>19s}")
        for env_id, r in srows:
            print(f"{env_id:34s} {r['thermal_ms']:10.2f} {r['acoustic_ms']:11.2f} {r['mmwave_ms']:10.2f} "
                  f"{r['rgb_steps_per_s']:12.0f} {r['all_steps_per_s']:19.0f}")


if __name__ == "__main__":
    main()
