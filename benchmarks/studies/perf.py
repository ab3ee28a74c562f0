"""How fast does every env ID step on one core, against what it cannot beat? Env steps/s with the RGB
observation (128 x 128) beside the physics-only rate of the same model and the physics + frame floor,
measured side by side in one run.

    python -m benchmarks.studies.perf [--steps 300] [--ids ...] [--sensors] [--vector]

"physics" = the same control step (20 substeps of mj_step, random actions) without rendering or
observation assembly; "env" = the full env.step() with its RGB observation. "render ms" is the env's RGB
frame alone (a buffer of the frame's size, ``muse_envs.rendering``), in blocks alternated with a renderer
on the model's default 640 x 480 buffer ("640x480-buffer ms"), which must draw the same pixels.
"floor steps/s" = the same control step followed by the frame, nothing else: what an env step cannot
beat; "env/floor" is the env step's time over that floor (the target is <= 1.3). The columns are timed in
interleaved blocks, so load drifting on a shared machine hits them alike. Mesa's llvmpipe rasterises in the calling thread
(LP_NUM_THREADS=0, muse_envs's default; benchmarks/studies/render_threads.py compares the settings).

numpy is imported FIRST, before muse_envs and without OPENBLAS_NUM_THREADS, as most user scripts do: the
figures must not depend on import order (muse_envs limits BLAS to one thread around the sensor maths with
threadpoolctl; with numpy first, the old environment-variable default did not apply and ``sensors="all"``
ran 5-6x slower on this 2-core machine).

``--sensors`` adds, per ID: env steps/s of the RGB-only env and of one with ``sensors="all"``, stepped in
alternated blocks over the same random actions, their ratio (the target: all/RGB >= 0.5), and ms per
``tools.read`` of each sensor at its default resolution (a fresh render each time: one read after every
random-action step, so the radar's per-object caches and the thermal camera's incremental segmentation
see a moving hand). Beside them: the mmWave read's median (its mean is dominated by the reads after a
box moved, whose image paths are recomputed), the three reads' sum ("reads ms") and the RGB-only step's
time ("budget ms"): all/RGB >= 0.5 holds when the three reads together cost at most one RGB-only step.
The load average at the start and the end is printed last. ``--vector`` adds env steps/s of one env against
``gymnasium.vector.AsyncVectorEnv`` with 2 workers at its defaults (shared memory), counting the steps of
both. The machine is shared: compare the columns of one run (or runs alternated back to back), not
figures from different runs.
"""

from __future__ import annotations

import numpy as np  # noqa: I001 - first on purpose (module docstring)

import argparse  # noqa: E402
import contextlib  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
from tqdm import tqdm  # noqa: E402

from benchmarks.harness import check_ids  # noqa: E402

import muse_envs  # noqa: E402


def _steps_per_s(u, actions: np.ndarray, seed: int) -> float:
    """Env steps/s of ``u.step`` over ``actions`` (resetting with ``seed`` when an episode ends)."""
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, _, _ = u.step(a)
        if term:
            u.reset(seed=seed)
    return len(actions) / (time.perf_counter() - t0)


def _physics_step(u, a: np.ndarray) -> None:
    """The env's control step without observation, scoring or sensors: targets, then 20 mj_step."""
    u.wrist_target = u.hand.integrate_wrist(u.wrist_target, a[:6])
    u.hand.set_ctrl(u.data, u.wrist_target, u.hand.finger_targets(a[6:]))
    mujoco.mj_step(u.model, u.data, nstep=u.n_substeps)


def measure(env_id: str, steps: int, seed: int = 0, blocks: int = 4) -> dict[str, float]:
    """RGB-only env steps/s, and in interleaved blocks (so that the load drifting on a shared machine
    hits every column alike): physics only, physics + frame (the floor), the frame alone in its own
    buffer and on the 640 x 480 buffer (same pixels required)."""
    env = gym.make(env_id)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    n = max(1, steps // blocks)
    actions = rng.uniform(-1, 1, (n, 18)).astype(np.float32)
    env.reset(seed=seed)
    h, w = u.cfg.image_size
    default = mujoco.Renderer(u.model, h, w)
    u.render_rgb()
    default.update_scene(u.data, "head_rgb")
    default.render()
    t = {"env": 0.0, "physics": 0.0, "floor": 0.0, "render": 0.0, "render_default": 0.0}
    for _ in range(blocks):
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, _, _ = u.step(a)
            if term:
                u.reset(seed=seed)
        t1 = time.perf_counter()
        for a in actions:
            _physics_step(u, a)
        t2 = time.perf_counter()
        for a in actions:
            _physics_step(u, a)
            u.render_rgb()
        t3 = time.perf_counter()
        for _ in actions:
            img = u.render_rgb()
        t4 = time.perf_counter()
        for _ in actions:
            default.update_scene(u.data, "head_rgb")
            ref = default.render()
        t5 = time.perf_counter()
        for k, (x, y) in zip(t, ((t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5))):
            t[k] += y - x
        if not np.array_equal(img, ref):
            raise AssertionError(f"{env_id}: the frame-sized buffer renders a different image")
    default.close()
    env.close()
    total = n * blocks
    return {"env_steps_per_s": total / t["env"], "physics_steps_per_s": total / t["physics"],
            "render_ms": t["render"] / total * 1e3, "render_default_ms": t["render_default"] / total * 1e3,
            "floor_steps_per_s": total / t["floor"], "env_over_floor": t["env"] / t["floor"]}


SENSORS = ("thermal", "acoustic", "mmwave")


def alternated_step_seconds(env_id: str, actions: np.ndarray, seed: int, blocks: int,
                            around_all=contextlib.nullcontext) -> dict[str, float]:
    """Seconds per env step of an RGB-only env ("rgb") and a ``sensors="all"`` one ("all") of ``env_id`` over
    the same ``actions``, stepped in ``blocks`` alternated blocks so that load drifting on a shared machine
    hits both alike (the first step, first reads and compiled kernels outside the timing). ``around_all``:
    a context-manager factory entered round each block of the all-sensor env (``sensor_costs``' timers)."""
    envs = {key: gym.make(env_id, sensors=sensors) for key, sensors in (("rgb", "none"), ("all", "all"))}
    for e in envs.values():
        ue = e.unwrapped
        ue.reset(seed=seed)
        ue.step(actions[0])
        ue.reset(seed=seed)
    steps = len(actions)
    n = max(1, steps // blocks)
    t = {key: 0.0 for key in envs}
    for b in range(blocks):
        block = actions[(b * n) % steps:][:n]
        for key, e in envs.items():
            with around_all() if key == "all" else contextlib.nullcontext():
                t[key] += len(block) / _steps_per_s(e.unwrapped, block, seed)
    for e in envs.values():
        e.close()
    return {key: t[key] / (n * blocks) for key in envs}


def measure_sensors(env_id: str, steps: int, seed: int = 0, blocks: int = 4) -> dict[str, float]:
    """ms per read of each sensor, and env steps/s with all sensors vs RGB only (same actions, same run):
    the two envs step in alternated blocks, so load drifting on a shared machine hits both alike."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, 18)).astype(np.float32)
    out: dict[str, float] = {}
    env = gym.make(env_id)  # RGB only: tools exist but nothing is read
    u = env.unwrapped
    for s in SENSORS:
        u.reset(seed=seed)
        u.tools.read(s)  # build the sensor (renderer, caches) outside the timing
        times = np.empty(steps)
        for i, a in enumerate(actions):
            _, _, term, _, _ = u.step(a)
            if term:
                u.reset(seed=seed)
            t0 = time.perf_counter()
            u.tools.read(s)
            times[i] = time.perf_counter() - t0
        out[f"{s}_ms"] = times.mean() * 1e3
        out[f"{s}_median_ms"] = float(np.median(times)) * 1e3
    env.close()
    for key, sec in alternated_step_seconds(env_id, actions, seed, blocks).items():
        out[f"{key}_steps_per_s"] = 1.0 / sec
    out["all_over_rgb"] = out["all_steps_per_s"] / out["rgb_steps_per_s"]
    # all/RGB >= 0.5 holds when the sensors together cost at most one RGB-only step: that step's time is
    # their budget, set beside the sum of the three reads.
    out["reads_ms"] = sum(out[f"{s}_ms"] for s in SENSORS)
    out["budget_ms"] = 1e3 / out["rgb_steps_per_s"]
    return out


def _make_rgb_env(env_id: str):
    return lambda: gym.make(env_id)


def measure_vector(env_id: str, steps: int, seed: int = 0, workers: int = 2) -> dict[str, float]:
    """Env steps/s of one env against AsyncVectorEnv with ``workers`` processes (defaults: shared memory),
    RGB only, random actions; the vector figure counts the steps of every worker."""
    rng = np.random.default_rng(seed)
    env = gym.make(env_id)
    env.reset(seed=seed)
    one = _steps_per_s(env.unwrapped, rng.uniform(-1, 1, (steps, 18)).astype(np.float32), seed)
    env.close()
    vec = gym.vector.AsyncVectorEnv([_make_rgb_env(env_id)] * workers)
    vec.reset(seed=seed)
    actions = rng.uniform(-1, 1, (steps, workers, 18)).astype(np.float32)
    vec.step(actions[0])
    t0 = time.perf_counter()
    for a in actions:
        vec.step(a)
    rate = steps * workers / (time.perf_counter() - t0)
    vec.close()
    return {"one_env_steps_per_s": one, "async_steps_per_s": rate, "speedup": rate / one}


def check_ids_and_steps(p: argparse.ArgumentParser, ids: list[str], steps: int, min_steps: int) -> None:
    """Usage error (exit 2, one line) for an unknown env ID or too few ``--steps``."""
    check_ids(p, ids)
    if steps < min_steps:
        p.error(f"--steps must be >= {min_steps}, got {steps}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench perf", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--ids", nargs="*", default=list(muse_envs.ENV_IDS))
    p.add_argument("--sensors", action="store_true", help="also time the sensor reads and all-sensor env steps")
    p.add_argument("--vector", action="store_true", help="also time AsyncVectorEnv with 2 workers against one env")
    a = p.parse_args(argv)
    check_ids_and_steps(p, a.ids, a.steps, 1)
    load0 = os.getloadavg()
    rows = [(i, measure(i, a.steps)) for i in tqdm(a.ids, desc="perf")]
    print(f"{'env id':34s} {'env steps/s':>12s} {'physics steps/s':>16s} {'render ms':>10s} "
          f"{'640x480-buffer ms':>18s} {'floor steps/s':>14s} {'env/floor':>10s}")
    for env_id, r in rows:
        print(f"{env_id:34s} {r['env_steps_per_s']:12.0f} {r['physics_steps_per_s']:16.0f} "
              f"{r['render_ms']:10.2f} {r['render_default_ms']:18.2f} {r['floor_steps_per_s']:14.0f} "
              f"{r['env_over_floor']:10.2f}")

    if a.sensors:
        srows = [(i, measure_sensors(i, a.steps)) for i in tqdm(a.ids, desc="sensors")]
        print(f"\n{'env id':34s} {'RGB steps/s':>12s} {'all-sensor steps/s':>19s} {'all/RGB':>8s} "
              f"{'thermal ms':>10s} {'acoustic ms':>11s} {'mmwave ms':>10s} {'mmwave median ms':>17s} "
              f"{'reads ms':>9s} {'budget ms':>10s}")
        for env_id, r in srows:
            print(f"{env_id:34s} {r['rgb_steps_per_s']:12.0f} {r['all_steps_per_s']:19.0f} {r['all_over_rgb']:8.2f} "
                  f"{r['thermal_ms']:10.2f} {r['acoustic_ms']:11.2f} {r['mmwave_ms']:10.2f} "
                  f"{r['mmwave_median_ms']:17.2f} {r['reads_ms']:9.2f} {r['budget_ms']:10.2f}")
        print("reads ms: the three reads' sum; budget ms: one RGB-only step, what the sensors may cost together "
              "for all/RGB >= 0.5")

    if a.vector:
        vrows = [(i, measure_vector(i, a.steps)) for i in tqdm(a.ids, desc="vector")]
        print(f"\n{'env id':34s} {'1 env steps/s':>14s} {'2 async workers steps/s':>24s} {'speed-up':>9s}")
        for env_id, r in vrows:
            print(f"{env_id:34s} {r['one_env_steps_per_s']:14.0f} {r['async_steps_per_s']:24.0f} "
                  f"{r['speedup']:9.2f}")


    print(f"\nload average (1 min) {load0[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end "
          f"({os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
