"""Record a scripted-expert rollout of any env ID to mp4, so a person can watch it.

    python -m muse_envs.record --env MuseEnvs/ThermalPickPlace-v0 --seed 0 --out videos/thermal.mp4

Each frame shows the side overview camera (640 x 480) beside the policy's head RGB camera (upscaled), with
the final sensing / manipulation / task outcome printed when the episode ends.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
from tqdm import tqdm

import muse_envs
from muse_envs.experts.scripted import ScriptedExpert


def record(env_id: str, seed: int, out: Path, noise: float = 0.0) -> dict:
    env = gym.make(env_id, render_mode="rgb_array", image_size=128)
    ex = ScriptedExpert(env, noise=noise, seed=seed)
    obs, info = env.reset(seed=seed)
    ex.reset()
    out.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(out, fps=env.metadata["render_fps"], macro_block_size=1) as w:
        for _ in tqdm(range(env.spec.max_episode_steps), desc=f"record {env_id} seed {seed}"):
            obs, r, term, trunc, info = env.step(ex.act(obs))
            side = env.render()
            head = cv2.resize(obs["rgb"], (480, 480), interpolation=cv2.INTER_NEAREST)
            frame = np.concatenate([side, head], axis=1)
            cv2.putText(frame, info["instruction"][:90], (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
            w.append_data(frame)
            if term or trunc:
                break
    env.close()
    return info


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="MuseEnvs/ThermalPickPlace-v0", choices=list(muse_envs.ENV_IDS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("videos/rollout.mp4"))
    p.add_argument("--noise", type=float, default=0.0)
    a = p.parse_args(argv)
    info = record(a.env, a.seed, a.out, a.noise)
    print(f"wrote {a.out}: sensing={info['sensing_success']} manipulation={info['manipulation_success']} "
          f"task={info['task_success']}")


if __name__ == "__main__":
    main()
