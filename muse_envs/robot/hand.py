"""The hand + wrist as the policy sees it: joint tables, action scaling, proprioception.

Action (18,) in [-1, 1] (DESIGN.md contract):
  [0:3]   wrist delta position, scaled by MAX_DPOS (m per control step) along world x, y, z
  [3:6]   wrist delta rotation, scaled by MAX_DROT (rad per control step) on the yaw, pitch, roll joints
  [6:18]  finger joint targets, -1 -> lower joint limit, +1 -> upper joint limit, in FINGER_JOINTS order

The wrist deltas integrate a *target* pose (clipped to the joint ranges) that position servos track, the
usual delta end-effector interface of a real arm; the finger targets are absolute.
"""

from __future__ import annotations

import mujoco
import numpy as np

PREFIX = "xhand/"
WRIST_JOINTS = ("wrist_x", "wrist_y", "wrist_z", "wrist_yaw", "wrist_pitch", "wrist_roll")
FINGER_JOINTS = (
    "thumb_joint0", "thumb_joint1", "thumb_joint2",
    "index_joint0", "index_joint1", "index_joint2",
    "middle_joint0", "middle_joint1",
    "ring_joint0", "ring_joint1",
    "pinky_joint0", "pinky_joint1",
)
ACTION_DIM = 18
# 2 cm and 0.12 rad per 50 ms step: 0.4 m/s and 2.4 rad/s, a brisk but ordinary arm speed.
MAX_DPOS = 0.02
MAX_DROT = 0.12
# Wrist joint values at reset: hand parked high on the right, out of the head camera's view of the
# workspace (a hand hanging between camera and table would hide every object at the first frame).
HOME_WRIST = np.array([0.42, -0.05, 0.12, 0.0, 0.0, 0.0])
PROPRIO_DIM = 36
# Bounds of the proprio observation (values are clipped to them). Positions: the joint ranges widened by
# the few cm / hundredths of a rad that soft limits let a joint overshoot. Velocities: far above anything
# the servos produce (1,000 random-action steps peak at 0.2 m/s, 1.5 rad/s on the wrist and 30 rad/s on a
# finger hitting its limit), so the clip only bounds a blow-up, never a real reading.
PROPRIO_POS_SLACK = 0.05
PROPRIO_MAX_SLIDE_VEL = 5.0  # m/s
PROPRIO_MAX_HINGE_VEL = 200.0  # rad/s


class Hand:
    """Index tables into a compiled scene for the wrist and finger joints and their actuators."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        names = WRIST_JOINTS + FINGER_JOINTS
        self.joint_ids = np.array([model.joint(PREFIX + n).id for n in names])
        self.qpos_adr = model.jnt_qposadr[self.joint_ids]
        self.qvel_adr = model.jnt_dofadr[self.joint_ids]
        self.act_ids = np.array([model.actuator(PREFIX + "act_" + n).id for n in names])
        self.ranges = model.jnt_range[self.joint_ids].copy()  # (18, 2)
        self.finger_lo = self.ranges[6:, 0]
        self.finger_hi = self.ranges[6:, 1]
        self.body_ids = np.array([b for b in range(model.nbody) if model.body(b).name.startswith(PREFIX)])
        self.geom_ids = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in set(self.body_ids)])
        self.palm_site = model.site(PREFIX + "palm_site").id
        self.grasp_site = model.site(PREFIX + "grasp_site").id
        self.tip_sites = np.array([model.site(PREFIX + f"{f}_tip").id
                                   for f in ("thumb", "index", "middle", "ring", "pinky")])
        self._proprio_bounds = self.proprio_bounds()

    # --- actions -------------------------------------------------------------------------------------
    def finger_targets(self, a: np.ndarray) -> np.ndarray:
        """Map finger actions in [-1, 1] to joint targets (rad)."""
        return self.finger_lo + (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * (self.finger_hi - self.finger_lo)

    def finger_actions(self, q: np.ndarray) -> np.ndarray:
        """Inverse of finger_targets: joint targets (rad) -> actions in [-1, 1]."""
        return np.clip(2.0 * (q - self.finger_lo) / (self.finger_hi - self.finger_lo) - 1.0, -1.0, 1.0)

    def integrate_wrist(self, target: np.ndarray, a: np.ndarray) -> np.ndarray:
        """New wrist target from the current one and a wrist action (6,) in [-1, 1]."""
        scale = np.array([MAX_DPOS] * 3 + [MAX_DROT] * 3)
        new = target + np.clip(a, -1.0, 1.0) * scale
        return np.clip(new, self.ranges[:6, 0], self.ranges[:6, 1])

    def set_ctrl(self, data: mujoco.MjData, wrist_target: np.ndarray, finger_target: np.ndarray) -> None:
        data.ctrl[self.act_ids[:6]] = wrist_target
        data.ctrl[self.act_ids[6:]] = finger_target

    # --- state ---------------------------------------------------------------------------------------
    def reset(self, data: mujoco.MjData, wrist: np.ndarray = HOME_WRIST) -> None:
        data.qpos[self.qpos_adr[:6]] = wrist
        data.qpos[self.qpos_adr[6:]] = self.finger_lo.clip(0.0, None)
        data.qvel[self.qvel_adr] = 0.0

    def wrist_qpos(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_adr[:6]].copy()

    def finger_qpos(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_adr[6:]].copy()

    def proprio_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of :meth:`proprio`, float32 (36,)."""
        vel = np.full(18, PROPRIO_MAX_HINGE_VEL)
        vel[:3] = PROPRIO_MAX_SLIDE_VEL  # the three wrist slides
        low = np.concatenate([self.ranges[:, 0] - PROPRIO_POS_SLACK, -vel]).astype(np.float32)
        high = np.concatenate([self.ranges[:, 1] + PROPRIO_POS_SLACK, vel]).astype(np.float32)
        return low, high

    def proprio(self, data: mujoco.MjData) -> np.ndarray:
        """(36,) float32: wrist joint positions (6), finger joint positions (12), then their velocities,
        clipped to :meth:`proprio_bounds`."""
        x = np.concatenate([data.qpos[self.qpos_adr], data.qvel[self.qvel_adr]])
        return np.clip(x, *self._proprio_bounds).astype(np.float32)
