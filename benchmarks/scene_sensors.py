"""Sensor physics measured in the real task scenes (the figures behind tests/sensors/test_scene_physics.py).

    python -m benchmarks.scene_sensors [--seeds 50] [--gate-top-cut-cm 0]

Prints, per base task, on how many seeds the target ranks right in its modality (mean heatmap inside each
candidate's mask: hot/occupied strongest, cold/empty weakest, room in between), and the mmWave contrast of
the occupied box over the best empty one per hidden item (median, 10th percentile, right box count), and
each radar object's total echo level against the reference can (all its geoms' scatterers, mean over
views): what the per-area reflectivity model makes of the hand, a box and the hidden items.

``--gate-top-cut-cm C`` lowers the top of the radar map's gated slab (``scene_sensors.WORKSPACE_Z_M``, table
top to box top) by C cm, so each pixel keeps only the range bins under the lids (the spec's "range bins
chosen just under the lids"): an experiment on the map's processing, not the env's default.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402

import mujoco  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import gymnasium as gym  # noqa: E402

from muse_envs.sensors.evaluation import MODALITY, box_contrast, count_right  # noqa: E402
from muse_envs.sensors.geometry import sample_geom_surface  # noqa: E402
from muse_envs.sensors.materials import material  # noqa: E402
from muse_envs.sensors.radar import REF_AREA_M2  # noqa: E402
from muse_envs.sensors import scene_sensors  # noqa: E402
from muse_envs.sensors.scene_sensors import OBJECT_SPACING_M  # noqa: E402


def echo_levels_db() -> dict[str, float]:
    """Total diffuse echo power of each object's colliding geoms re the reference can (dB): sum over
    scatterers of |amplitude|^2, divided by 4 (a convex surface shows a quarter of its area on average)."""
    env = gym.make("MuseEnvs/RadarThenPick-v0")
    u = env.unwrapped
    u.reset(seed=0)
    m = u.model
    hand = set(u.hand.geom_ids.tolist())
    groups = {"hand": [g for g in hand if m.geom_contype[g] or m.geom_conaffinity[g]]}
    for inst in ("can_h0", "tape_h0", "shovel_h0", "box_0"):
        groups[inst] = [g for g in u.scene.instance_geoms[inst]
                        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH and (u._contype0[g] or u._conaff0[g])]
    out = {}
    for name, geoms in groups.items():
        power = 0.0
        for g in geoms:
            _, _, area = sample_geom_surface(int(m.geom_type[g]), m.geom_size[g], OBJECT_SPACING_M)
            power += 10 ** (material(u.scene.geom_material[g]).radar_rel_db / 10) * area.sum() / REF_AREA_M2 / 4
        out[name] = 10 * np.log10(power)
    env.close()
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--gate-top-cut-cm", type=float, default=0.0,
                   help="lower the radar's gated slab top (box top) by this many cm")
    a = p.parse_args(argv)
    lo, hi = scene_sensors.WORKSPACE_Z_M
    if not 0 <= a.gate_top_cut_cm < 100 * (hi - lo):
        p.error(f"--gate-top-cut-cm must be in [0, {100 * (hi - lo):.0f}) cm")
    if a.gate_top_cut_cm:
        scene_sensors.WORKSPACE_Z_M = (lo, hi - a.gate_top_cut_cm / 100)  # read when the imagers are built
        print(f"radar gate slab: {lo:.3f}-{hi - a.gate_top_cut_cm / 100:.3f} m (top cut {a.gate_top_cut_cm} cm)")
    seeds = range(a.seeds)
    ranks = {env_id: count_right(env_id, seeds) for env_id in tqdm(MODALITY, desc="ranking")}
    contrasts = {item: box_contrast(item, seeds) for item in tqdm(("can", "shovel", "tape"), desc="radar")}
    for env_id, n in ranks.items():
        print(f"{env_id:32s} {MODALITY[env_id]:8s} target ranks right on {n}/{a.seeds} seeds")
    for item, c in contrasts.items():
        print(f"mmwave occupied-minus-best-empty box, {item:6s}: median {np.median(c):5.1f} dB, "
              f"p10 {np.percentile(c, 10):5.1f} dB, right box {(c > 0).sum()}/{len(c)}")
    print("radar echo level re the reference can: " +
          ", ".join(f"{k} {v:.1f} dB" for k, v in echo_levels_db().items()))


if __name__ == "__main__":
    main()
