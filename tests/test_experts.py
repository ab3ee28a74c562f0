"""Expert rollouts as physics checks: a 0.35 kg can held through lift and carry by friction alone."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from muse_envs.experts.scripted import ScriptedExpert, rollout


def test_expert_lifts_and_carries_a_full_can():
    env = gym.make("MuseEnvs/PickPlace-v0", subtask="can", n_candidates=2)
    u = env.unwrapped
    ex = ScriptedExpert(env)
    obs, info = env.reset(seed=0)
    ex.reset()
    body = u.scene.instance_body["can_0"]
    z_max, held_steps = 0.0, 0
    for _ in range(260):
        obs, r, term, trunc, info = env.step(ex.act(obs))
        z = u.data.xpos[body][2]
        z_max = max(z_max, z)
        if z > 0.1 and "can_0" in u.hand_contacts():
            held_steps += 1
        if term or trunc:
            break
    assert u.scene.slots["can_0"].mass == 0.35
    assert z_max > 0.15  # lifted 15 cm
    assert held_steps >= 15  # and carried for >= 0.75 s
    assert info["task_success"]
    env.close()


@pytest.mark.parametrize("item,seed", [("tape", 0), ("shovel", 1)])
def test_expert_takes_a_low_item_out_of_a_box_without_moving_the_box(item, seed):
    """The in-box pinch: the item ends in the basket, the open box stays where it stood (no wall caught
    between the fingers, no box dragged), and its lid stays open (no lid swept shut by a turning hand)."""
    env = gym.make("MuseEnvs/RadarThenPick-v0", subtask=item)
    u = env.unwrapped
    ex = ScriptedExpert(env)
    obs, info = env.reset(seed=seed)
    ex.reset()
    box = u.episode.stages[0].targets[0]
    b = u.scene.instance_body[box]
    start = u.data.xpos[b].copy()
    lid_open_at = None
    for t in range(env.spec.max_episode_steps):
        obs, r, term, trunc, info = env.step(ex.act(obs))
        lid = float(u.data.qpos[u._lid_qpos[box]])
        if lid_open_at is None and lid > 1.8:
            lid_open_at = t
        if lid_open_at is not None:
            assert lid > 1.5, f"lid swept shut at step {t}"
        assert np.linalg.norm(u.data.xpos[b] - start) < 0.02, f"box moved at step {t}"
        if term or trunc:
            break
    assert info["task_success"]
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id,threshold", [("MuseEnvs/ThermalPickPlace-v0", 0.95),
                                              ("MuseEnvs/AcousticSearch-v0", 0.95),
                                              ("MuseEnvs/RadarBoxOpen-v0", 0.95),
                                              ("MuseEnvs/PickPlace-v0", 0.95),
                                              ("MuseEnvs/RadarThenPick-v0", 0.90),
                                              ("MuseEnvs/RadarThenThermal-v0", 0.90)])
def test_expert_success_rate(env_id, threshold):
    env = gym.make(env_id)
    ex = ScriptedExpert(env)
    wins = [rollout(env, ex, s)["task_success"] for s in range(50)]
    assert np.mean(wins) >= threshold


# The unseen tasks' experts (issue 19), 20 seeds each: measured over seeds 0-49 at mug 46/50, thermos 50/50,
# bag 47/50, napkin 50/50, shoe box 49/50, cartons with new contents 49/50; the variety source task over
# 20 variant sets (benchmarks/collect.py kept 332 of 396 episodes at DART noise 0.2).
@pytest.mark.slow
@pytest.mark.parametrize("env_id,threshold", [("MuseEnvs/UnseenThermalMug-v0", 0.8),
                                              ("MuseEnvs/UnseenThermalThermos-v0", 0.85),
                                              ("MuseEnvs/UnseenAcousticBag-v0", 0.8),
                                              ("MuseEnvs/UnseenAcousticNapkin-v0", 0.85),
                                              ("MuseEnvs/UnseenRadarShoebox-v0", 0.85),
                                              ("MuseEnvs/UnseenRadarContents-v0", 0.85)])
def test_unseen_task_expert_success_rate(env_id, threshold):
    env = gym.make(env_id, image_size=32)
    ex = ScriptedExpert(env)
    wins = [rollout(env, ex, s)["task_success"] for s in range(20)]
    env.close()
    assert np.mean(wins) >= threshold, wins


@pytest.mark.slow
def test_variety_expert_success_rate_over_variant_sets():
    wins = []
    for k in range(0, 132, 7):  # 19 sets spread over the catalog, one seed each
        env = gym.make("MuseEnvs/PickPlaceVariety-v0", variant_set=k, image_size=32)
        wins.append(rollout(env, ScriptedExpert(env), k)["task_success"])
        env.close()
    assert np.mean(wins) >= 0.7, wins


def test_noisy_expert_still_finishes_and_differs():
    """Action noise (demo diversity) changes the trajectory but the expert still completes the task: a
    waypoint counts as reached within the jitter the noise causes."""
    env = gym.make("MuseEnvs/ThermalPickPlace-v0")
    u = env.unwrapped
    trajs, infos = [], []
    for noise in (0.0, 0.1):
        ex = ScriptedExpert(env, noise=noise, seed=0)
        obs, _ = env.reset(seed=2)
        ex.reset()
        wrist = []
        for _ in range(env.spec.max_episode_steps):
            obs, r, term, trunc, info = env.step(ex.act(obs))
            wrist.append(u.hand.wrist_qpos(u.data)[:3].copy())
            if term or trunc:
                break
        trajs.append(np.array(wrist))
        infos.append(info)
    assert all(i["task_success"] for i in infos)
    n = min(len(t) for t in trajs)
    assert np.abs(trajs[0][:n] - trajs[1][:n]).max() > 0.005  # the noisy demo is a different trajectory
    env.close()


def test_round_object_grasp_yaw_follows_the_scene_continuously():
    """The squeeze yaw of a can or bottle is the feasible one nearest the hand's current yaw: moving every
    other object 2 mm changes it by a few degrees at most (the old best-of-four-yaws rule jumped by 90-180
    deg between such layouts), and a yaw that is clear already is kept."""
    env = gym.make("MuseEnvs/ThermalPickPlace-v0")
    u = env.unwrapped
    ex = ScriptedExpert(env)
    rng = np.random.default_rng(0)
    kept = 0
    for seed in range(50):  # the old rule jumped on seeds 37 (180 deg) and 48 (90 deg)
        env.reset(seed=seed)
        target = u.episode.stages[0].targets[0]
        yaw = ex._clear_yaw(target, ex._grasp_centre(target))
        kept += yaw == u.wrist_target[3]
        for o in u.episode.placements:
            if o != target:
                u.data.qpos[u._free_qpos[o]:u._free_qpos[o] + 2] += rng.normal(0, 0.002 / np.sqrt(2), 2)
        mujoco.mj_forward(u.model, u.data)
        assert abs(ex._clear_yaw(target, ex._grasp_centre(target)) - yaw) < 0.1, seed
    assert kept >= 10  # where the current yaw is clear, the hand does not turn at all
    env.close()
