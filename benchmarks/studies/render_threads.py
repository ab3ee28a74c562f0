"""How many rasteriser threads should Mesa's llvmpipe use for our small frames? Env steps/s (RGB only and
with all three sensors), a 640 x 480 ``env.render()`` and the process's CPU time per wall second, for each
``LP_NUM_THREADS`` setting, each in a fresh process (Mesa reads it once, at the first GL context), the
settings alternated round by round so a noisy host hits them alike.

    python -m benchmarks.studies.render_threads [--rounds 3] [--steps 250] [--settings 0 1 default]

``0`` rasterises in the calling thread; ``1`` hands every frame to one worker thread and waits for it;
``default`` leaves it unset (Mesa starts one thread per CPU). ``muse_envs`` defaults it to 0 (see its
``__init__``); this is the measurement behind that choice.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from tqdm import tqdm

_CHILD = r"""
import json, os, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import gymnasium as gym, numpy as np
import muse_envs
steps, ids = int(sys.argv[1]), sys.argv[2:]
out = {}
for env_id in ids:
    for sensors in ("none", "all"):
        env = gym.make(env_id, sensors=sensors)
        u = env.unwrapped
        u.reset(seed=0)
        actions = np.random.default_rng(0).uniform(-1, 1, (steps + 20, 18)).astype(np.float32)
        for a in actions[:20]:
            u.step(a)
        t0, c0 = time.perf_counter(), time.process_time()
        for a in actions[20:]:
            if u.step(a)[2]:
                u.reset(seed=0)
        wall = time.perf_counter() - t0
        out[f"{env_id}|{sensors}"] = {"steps_per_s": steps / wall, "cpu_per_wall": (time.process_time() - c0) / wall}
        env.close()
env = gym.make(ids[0], render_mode="rgb_array")
env.reset(seed=0)
env.render()
t0 = time.perf_counter()
for _ in range(50):
    env.render()
out["render_640x480_ms"] = (time.perf_counter() - t0) / 50 * 1e3
env.close()
print(json.dumps(out))
"""


def run_child(setting: str, steps: int, ids: list[str]) -> dict:
    env = dict(os.environ)
    env.pop("LP_NUM_THREADS", None)
    if setting != "default":
        env["LP_NUM_THREADS"] = setting
    else:
        env["LP_NUM_THREADS"] = ""  # muse_envs's setdefault keeps an explicitly empty value: Mesa's default
    res = subprocess.run([sys.executable, "-c", _CHILD, str(steps), *ids], env=env, capture_output=True,
                         text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"LP_NUM_THREADS={setting}: child failed:\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    import muse_envs  # noqa: F401  (registers the IDs gym.make builds)
    from benchmarks.harness import check_ids

    p = argparse.ArgumentParser(prog="muse-bench render-threads", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--steps", type=int, default=250)
    p.add_argument("--settings", nargs="+", default=["0", "1", "default"],
                   help="LP_NUM_THREADS values: non-negative ints or 'default' (unset)")
    p.add_argument("--ids", nargs="+", default=["MuseEnvs/AcousticSearch-v0", "MuseEnvs/PickPlace-v0"])
    a = p.parse_args(argv)
    if a.rounds < 1 or a.steps < 1:
        p.error(f"--rounds and --steps must be >= 1, got {a.rounds} and {a.steps}")
    bad = [s for s in a.settings if s != "default" and not s.isdigit()]
    if bad:
        p.error(f"--settings: {bad} are not LP_NUM_THREADS values (non-negative ints or 'default')")
    check_ids(p, a.ids)
    runs: dict[str, list[dict]] = {s: [] for s in a.settings}
    for _ in tqdm(range(a.rounds), desc="rounds"):
        for s in a.settings:
            runs[s].append(run_child(s, a.steps, a.ids))
    keys = [f"{i}|{m}" for i in a.ids for m in ("none", "all")]
    print(f"{'LP_NUM_THREADS':15s}" + "".join(f"{k.split('/')[1].replace('-v0', '').replace('|', ' '):>26s}"
                                           for k in keys) + f"{'640x480 ms':>12s}{'cpu/wall':>10s}")
    for s, rs in runs.items():
        cells = []
        for k in keys:
            v = sorted(r[k]["steps_per_s"] for r in rs)
            cells.append(f"{v[len(v) // 2]:8.0f} ({v[0]:.0f}-{v[-1]:.0f})")
        render = sorted(r["render_640x480_ms"] for r in rs)[len(rs) // 2]
        cpu = max(r[k]["cpu_per_wall"] for r in rs for k in keys)
        print(f"{s:15s}" + "".join(f"{c:>26s}" for c in cells) + f"{render:12.2f}{cpu:10.2f}")
    print("steps/s: median (min-max) over rounds; cpu/wall: the largest over all runs (1.00 = one core busy)")


if __name__ == "__main__":
    main()
