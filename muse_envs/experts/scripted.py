"""Privileged scripted experts: the project's teleoperation.

The expert reads the hidden state (which drink is hot, which phone rings, which box is occupied) and the
true object poses, then drives the hand through the same 18-D action interface a policy uses, as a queue
of waypoints: each waypoint is a wrist target (x, y, z, yaw, pitch, roll), finger joint targets, and a
number of control steps. Wrist actions move the target toward the waypoint at the interface's speed
limit; finger actions are absolute.

Two primitives cover every task:
  * ``pick_place``: a top-down pinch (palm down, thumb opposing the fingers), lift, carry over the basket,
    release. The squeeze axis is turned onto the object's narrow side.
  * ``open_box``: fingers pointing down with the palm toward the box, curled under the lid's front tab,
    then the hook point follows the lid's circular arc about its hinge.

``noise`` adds Gaussian action noise (and small waypoint jitter) for demo diversity.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from muse_envs.objects import BOX_OUTER, LID_TAB
from muse_envs.robot.hand import MAX_DPOS, MAX_DROT
from muse_envs.scene.builder import BASKET_HEIGHT, BASKET_INNER_HALF, BASKET_WALL, WRIST_BASE

# Finger shapes (12 joint targets, rad) in FINGER_JOINTS order.
OPEN = np.array([1.83, -0.6, 0.0, 0.0, 0.25, 0.2, 0.25, 0.2, 0.25, 0.2, 0.25, 0.2])
CLOSED = np.array([1.83, 1.2, 1.2, 0.0, 1.7, 1.6, 1.7, 1.6, 1.7, 1.6, 1.7, 1.6])
HOOK = np.array([0.3, 0.0, 0.0, 0.0, 0.9, 1.4, 0.9, 1.4, 0.9, 1.4, 0.9, 1.4])
OPEN_LOW = np.array([1.83, 0.4, 0.3, 0.0, 0.25, 0.2, 0.25, 0.2, 0.25, 0.2, 0.25, 0.2])
CLOSED_LOW = np.array([1.83, 0.75, 0.6, 0.0, 1.75, 1.7, 1.75, 1.7, 1.75, 1.7, 1.75, 1.7])
LOW_PITCH = 0.7  # fingers tilted down: brings the fingertips level with the long thumb's tip
LOW_GAP = 0.015  # thumb tip this far from the object's near side before closing
LOW_DZ = 0.02  # thumb tip height above the support
LID_HOOK_DEPTH = 0.3  # measured over 20 RadarBoxOpen seeds: 0.3 -> 20/20, 0.5 -> 19/20, 0.7 -> 17/20; hook point at this fraction of the tab's overhang (0 = at the wall, 1 = tab edge)
LID_ARC_END = 1.9  # rad: well past vertical, so gravity holds the lid open against its hinge limit
LID_HOOK_BELOW = 0.008  # finger axis this far under the tab: touching (finger radius 8 mm), not digging in
EASE_DZ = 0.03
EASE_STEPS = 8
ROUND = ("can", "bottle", "tape", "apple")  # yaw-symmetric objects: any squeeze direction works
# Fingers pitch for low items on a box floor (steep, so palm and wrist clear the 14 cm walls). Measured on
# RadarThenPick seeds: trowel 2/8 at 1.1, 4/8 at 1.3, 3/8 at 1.45; tape rolls are lifted at 1.1 but slip.
IN_BOX_LOW_PITCH = 1.1
# Low round items (tape rolls) on a box floor: thumb 3 cm off, 1 cm up (grid over 6 seeds: 4/6 vs 2/6).
IN_BOX_ROUND_GAP = 0.03
IN_BOX_ROUND_DZ = 0.01
IN_BOX_LONG_PITCH = 1.3
IN_BOX_OPEN = OPEN.copy()
IN_BOX_OPEN[1:3] = (0.05, 0.0)
IN_BOX_RAISE = -0.015  # measured: +0.02 -> 0/8, -0.015 -> 4/8 RadarThenThermal successes
RELAXED = np.array([0.6, 0.0, 0.0, 0.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
SAFE_Z = 0.26  # wrist height (world) for transfers: clears boxes (14 cm) with a held object below


@dataclass
class Waypoint:
    wrist: np.ndarray  # (6,) wrist joint target: x, y, z (relative to the wrist base), yaw, pitch, roll
    fingers: np.ndarray  # (12,) rad
    steps: int  # control steps to spend on this waypoint (at least)
    tol: float = 0.004  # position tolerance (m) before moving on once steps have passed


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _squeeze_yaw(a: float) -> float:
    """A squeeze axis is the same turned by pi: fold its yaw into [-pi/2, pi/2] (least wrist turning)."""
    a = _wrap(a)
    if a > np.pi / 2:
        a -= np.pi
    if a < -np.pi / 2:
        a += np.pi
    return a


class ScriptedExpert:
    """A privileged expert for any MuseEnvs task (reads ``env.unwrapped``)."""

    def __init__(self, env, noise: float = 0.0, seed: int | None = None):
        self.env = env.unwrapped
        self.noise = float(noise)
        self.rng = np.random.default_rng(seed)
        self._fk = mujoco.MjData(self.env.model)
        self.queue: list[Waypoint] = []
        self._step_in_wp = 0
        self._stage_planned = -1
        self._plan_done = False

    # --- forward kinematics helpers (privileged, on a private MjData) --------------------------------
    def _offset(self, rot: np.ndarray, fingers: np.ndarray, sites: list[str]) -> np.ndarray:
        """World vector from the wrist joint origin to the mean of ``sites`` for a wrist rotation/shape."""
        env, d = self.env, self._fk
        d.qpos[:] = 0
        d.qpos[env.hand.qpos_adr[3:6]] = rot
        d.qpos[env.hand.qpos_adr[6:]] = fingers
        mujoco.mj_kinematics(env.model, d)
        w = d.xpos[env.model.body("xhand/wrist").id]
        pts = [d.site_xpos[env.model.site("xhand/" + s).id] for s in sites]
        return np.mean(pts, axis=0) - w

    def _wrist_for(self, point: np.ndarray, rot: np.ndarray, fingers: np.ndarray, sites: list[str]) -> np.ndarray:
        """Wrist joint target that puts the hand point (mean of sites) at world ``point``."""
        off = self._offset(rot, fingers, sites)
        return np.concatenate([point - off - np.asarray(WRIST_BASE), rot])

    # --- planning ------------------------------------------------------------------------------------
    def reset(self) -> None:
        self.queue = []
        self._step_in_wp = 0
        self._stage_planned = -1
        self._plan_done = False

    def _plan_stage(self) -> None:
        env = self.env
        ep = env.episode
        k = env.scorer.stage
        if k >= len(ep.stages):
            self.queue = [Waypoint(env.wrist_target.copy(), RELAXED, 10)]
            return
        stage = ep.stages[k]
        target = stage.targets[0]
        if stage.name == "open_box":
            self.queue = self._plan_open_box(target)
        else:
            self.queue = self._plan_pick_place(target)
        self._stage_planned = k
        self._step_in_wp = 0

    def _body_pose(self, inst: str) -> tuple[np.ndarray, float]:
        env = self.env
        b = env.scene.instance_body[inst]
        p = env.data.xpos[b].copy()
        R = env.data.xmat[b].reshape(3, 3)
        return p, float(np.arctan2(R[1, 0], R[0, 0]))

    def _clear_yaw(self, inst: str, centre: np.ndarray) -> float:
        """Hand yaw for a round object: of the four squeeze directions, the one whose thumb (behind the
        object) and fingertips (beyond it) stay farthest from the basket walls and the other objects."""
        env = self.env
        bx, by = env.episode.basket_xy
        half = BASKET_INNER_HALF + BASKET_WALL
        others = [env.data.xpos[env.scene.instance_body[o]][:2] for o in env.episode.placements if o != inst]
        radii = [0.5 * float(np.hypot(*env.scene.slots[o].size[:2])) for o in env.episode.placements if o != inst]

        def clearance(pt: np.ndarray) -> float:
            # Distance to the basket's wall band (inside or outside it), and to other objects' footprints.
            dx, dy = abs(pt[0] - bx), abs(pt[1] - by)
            outside = np.hypot(max(dx - half, 0.0), max(dy - half, 0.0))
            inside = half - max(dx, dy)
            d = outside if outside > 0 else abs(inside)
            for q, r in zip(others, radii):
                d = min(d, float(np.linalg.norm(pt - q)) - r)
            return d

        best, best_score = 0.0, -np.inf
        for yaw in (0.0, np.pi / 2, -np.pi / 2, np.pi):
            fwd = np.array([-np.sin(yaw), np.cos(yaw)])
            score = min(clearance(centre[:2] - fwd * 0.08), clearance(centre[:2] + fwd * 0.07))
            if score > best_score + 1e-3:  # prefer the earlier (default) yaw on ties
                best, best_score = yaw, score
        return float(best)

    def _plan_pick_place(self, inst: str) -> list[Waypoint]:
        env = self.env
        spec = env.scene.slots[inst]
        hint = spec.grasp
        p, yaw_obj = self._body_pose(inst)
        local = np.zeros(3)
        if spec.name == "shovel":
            local = np.array([-0.05, 0.0, 0.0])  # the handle's centre
        c, s = np.cos(yaw_obj), np.sin(yaw_obj)
        centre = p + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1], 0.0])
        # Squeeze axis (world y at hand yaw 0) onto the object's narrow local axis; round objects: the
        # squeeze direction with the most clearance.
        if spec.name in ROUND:
            hand_yaw = self._clear_yaw(inst, centre)
        else:
            hand_yaw = _squeeze_yaw(yaw_obj if hint.width_axis == "y" else yaw_obj + np.pi / 2)
        jit = self.rng.normal(0, 0.004 * (self.noise > 0), 3)
        box = next((b for b, items in env.episode.hidden.box_contents.items() if inst in items), None)
        low = hint.height < 0.05
        # In a box: low round items (tape) are squeezed along the box's long side, towards the hinge, with the
        # fingers pitched steeply so palm and wrist stay above the walls; standing items across its short
        # side, where thumb and fingers have room; elongated low items (the trowel) keep their own axis.
        if box is not None and spec.name in ROUND:
            box_yaw = self._body_pose(box)[1]
            hand_yaw = _wrap(box_yaw) if low else _squeeze_yaw(box_yaw + np.pi / 2)
        elif box is not None and not low:
            hand_yaw = _squeeze_yaw(self._body_pose(box)[1] + np.pi / 2)
        fwd = np.array([-np.sin(hand_yaw), np.cos(hand_yaw), 0.0])  # squeeze direction, thumb -> fingers
        if not low:
            pitch = 0.0
        elif box is None:
            pitch = LOW_PITCH
        else:
            pitch = IN_BOX_LOW_PITCH if spec.name in ROUND else IN_BOX_LONG_PITCH
        rot = np.array([hand_yaw, pitch, 0.0])
        if low:
            # Low objects: the long thumb is set first beside the object's near side, its tip just above
            # the support, and the fingers curl over the far side pushing the object against it.
            open_shape = shape = OPEN_LOW
            sites = ["thumb_tip"]
            support = p[2]  # the body origin is at the object's base
            gap = hint.pinch_gap if hint.pinch_gap is not None else LOW_GAP
            dz = hint.pinch_dz if hint.pinch_dz is not None else LOW_DZ
            if box is not None and spec.name in ROUND:
                gap, dz = IN_BOX_ROUND_GAP, IN_BOX_ROUND_DZ
            grasp_pt = centre - fwd * (hint.width / 2 + gap)
            grasp_pt[2] = support + dz
            grasp_pt += jit
            closed = CLOSED_LOW
        else:
            # In a box the thumb opens less (IN_BOX_OPEN): swung fully back it would land on the box wall.
            open_shape = IN_BOX_OPEN if box is not None else OPEN
            sites = ["thumb_tip", "middle_tip", "index_tip"]
            # In a box the pinch height shifts by IN_BOX_RAISE (a little lower: a higher pinch lets the can slip).
            raise_z = IN_BOX_RAISE if box is not None else 0.0
            grasp_pt = centre + np.array([0.0, 0.0, hint.height + raise_z]) + jit
            shape = 0.55 * open_shape + 0.45 * CLOSED
            closed = CLOSED
        w_grasp = self._wrist_for(grasp_pt, rot, shape, sites)
        w_above = w_grasp.copy()
        w_above[2] = max(w_grasp[2] + 0.12, SAFE_Z - WRIST_BASE[2])
        # Low items in a box are pinched at full closure: the steep hand holds them by the fingertips only.
        frac = 1.0 if (low and box is not None) else hint.close
        close = open_shape + frac * (closed - open_shape)
        # Ease the object off its support (3 cm, then a pause) before the fast lift: fingertip pinches
        # settle under load instead of slipping.
        w_ease = w_grasp.copy()
        w_ease[2] += EASE_DZ
        w_lift = w_grasp.copy()
        # Raise the object 22 cm: a held can then clears standing drinks (17.5 cm) and box walls (14 cm).
        w_lift[2] = min(w_grasp[2] + 0.22, 0.24)
        bx, by = env.episode.basket_xy
        w_drop = w_grasp.copy()
        w_drop[:2] += np.array([bx, by]) - centre[:2]
        w_drop[2] = w_grasp[2] + BASKET_HEIGHT + 0.03
        w_over = w_drop.copy()
        w_over[2] = w_lift[2]
        return [
            Waypoint(w_above, open_shape, 14),
            Waypoint(w_grasp, open_shape, 10),
            Waypoint(w_grasp, close, 10),
            Waypoint(w_ease, close, EASE_STEPS),
            Waypoint(w_lift, close, 12),
            Waypoint(w_over, close, 16),
            Waypoint(w_drop, close, 6),
            Waypoint(w_drop, open_shape, 8),
            Waypoint(w_over, RELAXED, 8),
        ]

    def _plan_open_box(self, box: str) -> list[Waypoint]:
        p, yaw = self._body_pose(box)
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        hx, hy, hz = BOX_OUTER[0] / 2, BOX_OUTER[1] / 2, BOX_OUTER[2]
        hinge = p + R @ np.array([0.0, hy, hz])
        d_tab = 2 * hy + LID_TAB * LID_HOOK_DEPTH  # hinge to the hook point under the lid's front tab

        def under_tab(angle: float, below: float = LID_HOOK_BELOW) -> np.ndarray:
            """World point ``below`` under the tab's middle when the lid is open by ``angle``."""
            y, z = -d_tab, -below
            ca, sa = np.cos(angle), np.sin(angle)
            return hinge + R @ np.array([0.0, y * ca + z * sa, -y * sa + z * ca])

        # Fingers point down, palm toward the box (+y of the box): yaw the hand by pi, pitch 90 deg.
        rot = np.array([_wrap(yaw + np.pi), 1.5, 0.0])
        sites = ["index_tip", "middle_tip", "ring_tip"]
        front = under_tab(0.0, 0.03) + R @ np.array([0.0, -0.05, 0.0])
        w_front_hi = self._wrist_for(front + np.array([0, 0, 0.1]), rot, RELAXED, sites)
        w_front = self._wrist_for(front, rot, HOOK, sites)
        w_under = self._wrist_for(under_tab(0.0, 0.02), rot, HOOK, sites)
        wps = [Waypoint(w_front_hi, RELAXED, 14), Waypoint(w_front, HOOK, 10), Waypoint(w_under, HOOK, 8)]
        # The hook point stays under the tab in the lid's frame while the lid swings about its hinge.
        for ang in np.linspace(0.1, LID_ARC_END, 10):
            wps.append(Waypoint(self._wrist_for(under_tab(float(ang)), rot, HOOK, sites), HOOK, 3, tol=0.01))
        # Leave the open lid without touching it: the hand ends behind the hinge, so it first slides
        # sideways past the lid's edge, then comes forward over the front of the box.
        last = wps[-1].wrist.copy()
        side = last.copy()
        toward_centre = 1.0 if p[0] < 0 else -1.0  # slide toward the table's middle, where there is room
        side[:3] += R @ np.array([toward_centre * 0.17, 0.0, 0.04])
        front = side.copy()
        front[:3] += R @ np.array([0.0, -0.3, 0.0])
        front[2] = max(front[2], SAFE_Z - WRIST_BASE[2] + 0.05)
        wps += [Waypoint(last, RELAXED, 4), Waypoint(side, RELAXED, 8), Waypoint(front, RELAXED, 10)]
        return wps

    # --- acting --------------------------------------------------------------------------------------
    def act(self, obs: dict | None = None) -> np.ndarray:
        env = self.env
        # A plan runs to its end even when the stage completes midway (the lid must be swung fully open and
        # released before the hand leaves it); then the next stage is planned, or the same stage again if
        # the attempt failed (a retry).
        if self._stage_planned == -1 or self._plan_done:
            self._plan_stage()
            self._plan_done = False
        wp = self.queue[0]
        scale = np.array([MAX_DPOS] * 3 + [MAX_DROT] * 3)
        delta = (wp.wrist - env.wrist_target) / scale
        a = np.concatenate([np.clip(delta, -1, 1), env.hand.finger_actions(wp.fingers)])
        self._step_in_wp += 1
        reached = np.linalg.norm(env.wrist_target[:3] - wp.wrist[:3]) < 1e-6 and \
            np.linalg.norm(env.hand.wrist_qpos(env.data)[:3] - wp.wrist[:3]) < wp.tol
        if self._step_in_wp >= wp.steps and (reached or self._step_in_wp >= wp.steps + 20):
            if len(self.queue) > 1:
                self.queue.pop(0)
            else:
                self._plan_done = True
            self._step_in_wp = 0
        if self.noise > 0:
            a = a + self.rng.normal(0.0, self.noise, a.shape)
        return np.clip(a, -1.0, 1.0).astype(np.float32)


def rollout(env, expert: ScriptedExpert, seed: int, max_steps: int | None = None, frames: list | None = None,
            camera: str | None = None) -> dict:
    """Run one expert episode; returns the final info. Optionally collects render frames."""
    obs, info = env.reset(seed=seed)
    expert.reset()
    spec = getattr(env, "spec", None)
    steps = max_steps or (spec.max_episode_steps if spec is not None and spec.max_episode_steps else 400)
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(expert.act(obs))
        if frames is not None:
            frames.append(env.unwrapped.render_rgb(camera) if camera else env.render())
        if term or trunc:
            break
    return info
