"""The paper's scoring: on fixed event sequences (pure logic), then the lift commit on real physics."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from muse_envs.experts.scripted import RELAXED, ScriptedExpert
from muse_envs.robot.hand import MAX_DPOS, MAX_DROT
from muse_envs.tasks.base import LID_OPEN_ANGLE, LIFT_COMMIT_DZ, Episode, HiddenState, Scorer, Stage, lowest_z


def _ep(stages):
    return Episode("T", "s", "instr", {}, stages, HiddenState())


def test_correct_pick_place():
    s = Scorer(_ep([Stage("pick_place", "thermal", ["a", "b"], ["a"])]))
    s.update(set(), {}, set())
    assert s.info()["sensing_success"] is False and s.results[0].committed is None
    s.update({"a"}, {}, set())
    assert s.info()["sensing_success"] and not s.info()["manipulation_success"]
    s.update(set(), {}, {"a"})
    i = s.info()
    assert i["task_success"] and i["manipulation_success"] and i["score"] == 1.0 and s.finished


def test_wrong_object_committed_first_is_a_sensing_failure_even_if_placed():
    s = Scorer(_ep([Stage("pick_place", "thermal", ["a", "b"], ["a"])]))
    s.update({"b"}, {}, set())
    s.update({"a"}, {}, set())  # the later lift of the right object does not change the commitment
    s.update(set(), {}, {"b"})
    i = s.info()
    assert not i["sensing_success"] and i["manipulation_success"] and not i["task_success"]
    assert i["score"] == 0.5 and i["stage_results"][0]["committed"] == "b"


def test_right_object_lifted_but_not_placed():
    s = Scorer(_ep([Stage("pick_place", "acoustic", ["a", "b"], ["b"])]))
    s.update({"b"}, {}, set())
    s.update(set(), {}, set())
    i = s.info()
    assert i["sensing_success"] and not i["manipulation_success"] and i["score"] == 0.5 and not s.finished


def test_box_then_pick_two_stages():
    s = Scorer(_ep([Stage("open_box", "mmwave", ["b0", "b1"], ["b1"]),
                    Stage("pick_place", "rgb", ["item"], ["item"])]))
    s.update(set(), {"b0": 0.0, "b1": 0.3}, set())
    assert s.results[0].committed == "b1" and not s.results[0].manipulation
    s.update(set(), {"b0": 0.0, "b1": LID_OPEN_ANGLE + 0.1}, set())
    assert s.results[0].manipulation and s.stage == 1
    # the opened lid stays open: it is not a new commitment for the pick stage
    s.update(set(), {"b0": 0.0, "b1": 1.5}, set())
    assert s.results[1].committed is None
    s.update({"item"}, {"b1": 1.5}, set())
    s.update(set(), {"b1": 1.5}, {"item"})
    assert s.info()["task_success"] and s.info()["stage"] == 1


def test_opening_the_wrong_box():
    s = Scorer(_ep([Stage("open_box", "mmwave", ["b0", "b1"], ["b1"])]))
    s.update(set(), {"b0": 1.3, "b1": 0.0}, set())
    i = s.info()
    assert not i["sensing_success"] and i["manipulation_success"] and not i["task_success"]


# --- the lift commit on physics (tasks.base.hand_lifts) -------------------------------------------------------
def test_lowest_z_is_exact_for_every_geom_type():
    """Against MuJoCo's own distance to a plane beneath: box, cylinder, capsule, sphere, ellipsoid, mesh."""
    xml = """<mujoco><asset><mesh name="m" vertex="0 0 0 0.05 0 0 0 0.03 0 0 0 0.07 0.02 0.02 0.02"/></asset>
    <worldbody><geom type="plane" size="1 1 0.1" pos="0 0 -1"/><body><freejoint/>
    <geom type="box" size="0.03 0.05 0.02"/><geom type="cylinder" size="0.033 0.061" pos="0.2 0 0"/>
    <geom type="capsule" size="0.015 0.045" pos="0.4 0 0"/><geom type="sphere" size="0.037" pos="0.6 0 0"/>
    <geom type="ellipsoid" size="0.03 0.05 0.02" pos="0.8 0 0"/><geom type="mesh" mesh="m" pos="1 0 0"/>
    </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.normal(size=4)
        d.qpos[3:7] = q / np.linalg.norm(q)
        mujoco.mj_kinematics(m, d)
        for g in range(1, m.ngeom):
            dist = mujoco.mj_geomDistance(m, d, 0, g, 5.0, np.zeros(6))
            assert abs(lowest_z(m, d, [g]) + 1.0 - dist) < 1e-6, m.geom_type[g]


def _drive(env, expert, wrist, fingers, steps, obj):
    """Step the wrist target toward ``wrist`` (fingers held); per step (hand touches obj, obj origin z, info)."""
    u = env.unwrapped
    out = []
    for _ in range(steps):
        delta = np.clip((wrist - u.wrist_target) / np.array([MAX_DPOS] * 3 + [MAX_DROT] * 3), -1, 1)
        _, _, _, _, info = env.step(np.concatenate([delta, u.hand.finger_actions(fingers)]))
        out.append((obj in u.hand_contacts(), float(u.data.xpos[u.scene.instance_body[obj]][2]), info))
    return out


def test_a_toppled_can_is_not_committed_though_the_old_origin_rule_said_so():
    """The hand pushes a standing can over, then presses on it lying. Lying, its origin is 3.3 cm up (the old
    rule -- touching and origin 3 cm over its rest -- committed to it); its lowest point is still on the table."""
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", subtask="hot_can", n_candidates=2)
    u = env.unwrapped
    ex = ScriptedExpert(env)
    env.reset(seed=0)
    can = u.episode.stages[0].candidates[0]
    b = u.scene.instance_body[can]
    rest_origin = float(u.data.xpos[b][2])
    rot, sites = np.zeros(3), ["index_tip", "middle_tip"]
    start = u.data.xpos[b] + np.array([-0.07, 0.0, 0.10])  # fingertips beside the can, 10 cm up
    hist = _drive(env, ex, ex._wrist_for(start + [0, 0, 0.1], rot, RELAXED, sites), RELAXED, 30, can)
    hist += _drive(env, ex, ex._wrist_for(start, rot, RELAXED, sites), RELAXED, 25, can)
    hist += _drive(env, ex, ex._wrist_for(start + [0.12, 0, 0], rot, RELAXED, sites), RELAXED, 30, can)
    R = u.data.xmat[b].reshape(3, 3)
    assert abs(R[2, 2]) < 0.1  # lying on its side
    top = u.data.xpos[b] + R[:, 2] * 0.061 + [0, 0, 0.033]  # the lying can's top, over its middle
    hist += _drive(env, ex, ex._wrist_for(top + [0, 0, 0.08], rot, RELAXED, sites), RELAXED, 25, can)
    hist += _drive(env, ex, ex._wrist_for(top - [0, 0, 0.01], rot, RELAXED, sites), RELAXED, 25, can)
    old_rule = [t and z > rest_origin + LIFT_COMMIT_DZ for t, z, _ in hist]
    assert sum(old_rule) >= 5  # the hand presses on the lying can: the old rule would have committed
    assert hist[-1][0] and abs(u.data.xmat[b][8]) < 0.1
    assert all(info["stage_results"][0]["committed"] is None for _, _, info in hist)
    low = u._lowest_points()[can]
    assert abs(low - u.rest_z[can]) < 0.005  # still on the table
    env.close()


@pytest.mark.parametrize("env_id,subtask", [("MuseEnvs/ThermalPickPlace-v0", "hot_can"),
                                            ("MuseEnvs/AcousticSearch-v0", "towel"),
                                            ("MuseEnvs/PickPlace-v0", "clothes")])
def test_a_lifted_object_is_committed(env_id, subtask):
    """The expert's lift commits to a can and to a covering (by its folded centre) once its lowest point is
    3 cm off its support with the hand on it; not before."""
    env = gym.make(env_id, subtask=subtask)
    u = env.unwrapped
    ex = ScriptedExpert(env)
    obs, _ = env.reset(seed=0)
    ex.reset()
    target = u.episode.stages[0].targets[0]
    for _ in range(env.spec.max_episode_steps):
        before = u._lowest_points()[target] - u.rest_z[target]
        obs, _, _, _, info = env.step(ex.act(obs))
        committed = info["stage_results"][0]["committed"]
        if committed is not None:
            break
        assert before < LIFT_COMMIT_DZ + 0.05  # no lift went unnoticed
    assert committed == target and info["sensing_success"]
    assert u._lowest_points()[target] - u.rest_z[target] > LIFT_COMMIT_DZ and target in u.hand_contacts()
    if subtask == "hot_can":  # upright: lifted, not toppled (a covering hangs from its pinched edge)
        assert abs(u.data.xmat[u.scene.instance_body[target]][8]) > 0.9
    env.close()
