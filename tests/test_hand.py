"""The hand model against specs/xhand.md (joint names, axes, ranges, origins) and its grasp physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from muse_envs.assets import asset_path
from muse_envs.robot.hand import FINGER_JOINTS, Hand

# (parent-frame origin xyz, axis, range) per joint, from shared/specs/xhand.md.
SPEC = {
    "thumb_joint0": ((0.0228, -0.0095, 0.0305), (0, 0, -1), (0, 1.83)),
    "thumb_joint1": ((0.0286, 0.0083, 0.0018), (0, -1, 0), (-1.05, 1.57)),
    "thumb_joint2": ((0.0553, 0, 0), (0, -1, 0), (-0.175, 1.83)),
    "index_joint0": ((0.0265, -0.0065, 0.0899), (0, 1, 0), (-0.175, 0.175)),
    "index_joint1": ((0, 0, 0.0178), (1, 0, 0), (0, 1.92)),
    "index_joint2": ((0, 0, 0.0558), (1, 0, 0), (0, 1.92)),
    "middle_joint0": ((0.004, -0.0065, 0.1082), (1, 0, 0), (0, 1.92)),
    "middle_joint1": ((0, 0, 0.0558), (1, 0, 0), (0, 1.92)),
    "ring_joint0": ((-0.016, -0.0065, 0.1052), (1, 0, 0), (0, 1.92)),
    "ring_joint1": ((0, 0, 0.0558), (1, 0, 0), (0, 1.92)),
    "pinky_joint0": ((-0.036, -0.0065, 0.1022), (1, 0, 0), (0, 1.92)),
    "pinky_joint1": ((0, 0, 0.0558), (1, 0, 0), (0, 1.92)),
}


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(asset_path("xhand_right.xml")))


def test_twelve_actuated_finger_joints_match_spec(model):
    assert set(FINGER_JOINTS) == set(SPEC) and len(FINGER_JOINTS) == 12
    for name, (origin, axis, rng) in SPEC.items():
        j = model.joint(name)
        body = j.bodyid[0]
        assert np.allclose(model.body_pos[body], origin, atol=1e-6), name
        assert np.allclose(model.jnt_axis[j.id], axis), name
        assert np.allclose(model.jnt_range[j.id], rng), name
        act = model.actuator("act_" + name)
        assert act.trntype == mujoco.mjtTrn.mjTRN_JOINT and act.trnid[0] == j.id
        assert np.allclose(act.ctrlrange, rng), name  # position servo over the joint range
        assert act.forcerange[1] > 0  # force limited


def test_palm_orientation_at_home(model):
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    R = d.xmat[model.body("palm").id].reshape(3, 3)
    assert np.allclose(R[:, 2], [0, 1, 0], atol=1e-5)  # fingers forward
    assert np.allclose(-R[:, 1], [0, 0, -1], atol=1e-5)  # palm faces down


def test_collision_geoms_are_primitives(model):
    prim = {int(t) for t in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER,
            mujoco.mjtGeom.mjGEOM_SPHERE)}
    for g in range(model.ngeom):
        assert int(model.geom_type[g]) in prim, model.geom(g).name


def test_action_scaling_roundtrip():
    from muse_envs.scene.builder import SceneConfig, build_scene
    scene = build_scene({"c": "can"}, SceneConfig())
    hand = Hand(scene.model)
    a = np.linspace(-1, 1, 12)
    q = hand.finger_targets(a)
    assert np.allclose(q[[0]], 0.0) and np.allclose(q[-1], 1.92)
    assert np.allclose(hand.finger_actions(q), a)
