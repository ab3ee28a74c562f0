"""Privileged scripted experts: the project's teleoperation.

The expert reads the hidden state (which drink is hot, which phone rings, which box is occupied) and the
true object poses, then drives the hand through the same 18-D action interface a policy uses, as a queue
of waypoints: each waypoint is a wrist target (x, y, z, yaw, pitch, roll), finger joint targets, and a
number of control steps. Wrist actions move the target toward the waypoint at the interface's speed
limit; finger actions are absolute.

Two primitives cover every task:
  * ``pick_place``: a top-down pinch (palm down, thumb opposing the fingers), lift, carry over the basket,
    release. The squeeze axis is turned onto the object's narrow side.
    Items in an open box are picked from candidate poses (squeeze direction, finger pitch, point along a
    handle) checked against the walls with MuJoCo's collision detection on a private copy of the state;
    low ones with a three-finger pinch that is eased up and carried slowly.
  * ``open_box``: fingers pointing down with the palm toward the box, curled under the lid's front tab,
    then the hook point follows the lid's circular arc about its hinge.

Between stages the hand rises where it is, crosses at a height where its lowest point (from the exact
extents of its geoms) clears every object on the table, and only then descends.

``noise`` adds Gaussian action noise (and small waypoint jitter) for demo diversity.
"""

from __future__ import annotations

import copy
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
EASE_SLOW = 0.004  # m per step (8 cm/s) off the floor for in-box fingertip pinches
CARRY_SLOW = 0.008  # m per step (16 cm/s) for the lift and carry that follow
ROUND = ("can", "bottle", "tape", "apple")  # yaw-symmetric objects: any squeeze direction works
# Low items on a box floor (tape roll, trowel) are taken with a three-finger pinch (thumb, index, middle;
# ring and little finger tucked in) chosen among candidate poses by a collision check against the walls.
# Finger pitches, in order of preference: around 0.5-0.7 the fingertips and the thumb tip close at about
# one height (at 0.9 the fingertips sit 5 cm under the thumb: over a 4.8 cm tape roll's top).
IN_BOX_PITCHES = (0.6, 0.7, 0.5, 0.4, 0.8, 0.3, 0.2)
# The tips meet below the item's middle (fractions of its height): a tip above a round handle's equator
# wedges it down and rides over it when the hand lifts.
PINCH_HEIGHT = 0.35
PINCH_TIP_MAX = 0.55
IN_BOX_PINCH_CLEAR = 0.015  # m: thumb and fingertips this far off each side of the item before closing
# Closed to a spread this far under the item's width: the finger servos then press with a bounded force
# (closed to a fist, the tips squeezed tape rolls up and out from between them).
IN_BOX_SQUEEZE = 0.03
# m along an elongated item's axis, in order of preference: the trowel's centre of mass lies at its neck,
# 5.5 cm from the handle's centre; a pinch 3 cm toward it keeps the index fingertip on the handle's end (on
# the thin neck it slips), a pinch at the handle's centre lets the blade pivot it out from between the tips.
IN_BOX_ALONG = (0.03, 0.02, 0.035, 0.01, 0.0, -0.01, -0.02)
SHOVEL_HANDLE_X = -0.05  # the trowel's handle centre in its body frame (objects._build_shovel)
TUCKED = slice(8, 12)  # ring and little finger joints in FINGER_JOINTS order
PINCH_SITES = ["thumb_tip", "thumb_tip", "index_tip", "middle_tip"]  # the thumb-fingers midpoint
CLEARANCE = 0.004  # m: a candidate in-box grasp pose keeps the hand this far from the walls
FLOOR_CLEAR = 0.004  # m: the open hand's lowest point above a box floor at an in-box grasp pose
DESCENT_STEP = 0.025  # m between the poses checked on the descent onto an in-box grasp
# A waypoint is reached once the wrist angles are this close too (a hand still turning sweeps through
# whatever is beside it). Where the wrist target is there but the hand is not, it moves on once the hand
# has stopped (a contact holds it: blocked): wrist slower than these, fingers too. Every rule that moves the
# plan on reads the state (poses, velocities, contacts), never a clock: off the expert's own path (a
# policy's rollout, labelled for DAgger) a time-out would advance it to "close" or "carry" wherever the
# hand was (issue 28 item 2).
ROT_TOL = 0.05
STILL_LIN = 0.01  # m/s: the wrist has stopped (half a millimetre per control step)
STILL_ANG = 0.05  # rad/s
FINGER_STILL = 0.2  # rad/s: the fingers have stopped (closed on the object, or at their targets)
FINGER_TOL = 0.15  # rad: fingers at their targets
# rad/s: under action noise, the fingers' mean velocity towards their targets below which they have closed
# (measured on PickPlace seed 100005: 2.3-2.5 while closing, -0.2 to 0.2 once blocked, at noise 0.1 and 0.2)
FINGER_PROGRESS = 0.5
# The plan is re-made from the scene as it is when the target moved this far since it was planned, while the
# hand is still on its way to it (a bumped object: the grasp pose follows it) ...
REPLAN_MOVE = 0.02  # m
REPLAN_TURN = 0.2  # rad (objects whose squeeze axis turns with them)
# ... or when a waypoint that carries the object finds it not held (two parts of the hand touching it), or the
# lid fallen back this far behind the arc the hook was taking it along.
ARC_LAG = 0.35  # rad
IN_BOX_OPEN = OPEN.copy()
IN_BOX_OPEN[1:3] = (0.05, 0.0)
IN_BOX_RAISE = -0.015  # measured: +0.02 -> 0/8, -0.015 -> 4/8 RadarThenThermal successes
RELAXED = np.array([0.6, 0.0, 0.0, 0.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
SAFE_Z = 0.26  # wrist height (world) for transfers: clears boxes (14 cm) with a held object below
TRANSIT_MARGIN = 0.03  # the hand's lowest point passes this far above the tallest object it might sweep over
# Labels that are one function of the scene: where a grasp may take several hand yaws, the expert takes the
# one nearest the hand's current yaw (wrist target) that is good enough, not the best of a few discrete
# options, so nearly the same scene and hand state give nearly the same label (an argmax over four yaws
# flipped labels by 90-180 deg between near-identical layouts: a four-mode regression target).
# Squeeze axes (symmetric under a half turn) take the equivalent yaw nearest the current one, not a fold into
# [-pi/2, pi/2] (the in-box trowel lies at pi/2 + box yaw: the fold flipped its hand yaw by pi with the box
# yaw's sign). Choices still binary, left as they are: the lid opening's hand yaw pi + box yaw wraps at the
# wrist's +-3.1 rad limit (the hand turns a half turn one way or the other by the box yaw's sign, |yaw| <=
# 0.12); the lid retreat slides toward the table's middle by the sign of the box's x; in a box, where no
# candidate grasp is collision-free, the least-penetrating one (these follow a fixed preference order).
# m: a round object's squeeze yaw is feasible where thumb and fingertips clear the walls and objects by this
# (measured, ThermalPickPlace seeds 0-49: 0.04 -> 49/50, seed 27's can pushed over; 0.05 -> 50/50)
CLEAR_MIN = 0.05
YAW_STEP = np.deg2rad(1.0)  # the yaws searched outward from the current one


@dataclass
class Waypoint:
    wrist: np.ndarray  # (6,) wrist joint target: x, y, z (relative to the wrist base), yaw, pitch, roll
    fingers: np.ndarray  # (12,) rad
    steps: int  # control steps to spend on this waypoint (at least)
    tol: float = 0.004  # position tolerance (m) before moving on once steps have passed
    speed: float | None = None  # m per control step for the wrist target (None: the interface's limit)
    # What the state must be for this waypoint's label to hold (``ScriptedExpert._consistent``): "approach"
    # (on the way to the target: re-planned if it moved), "hold" (carrying it: re-planned if it is not held),
    # "arc" (taking the lid along its arc to ``angle``: re-planned if the lid fell back), "free" (no condition).
    phase: str = "free"
    angle: float = 0.0  # "arc": the lid's planned angle at this waypoint (rad)


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _squeeze_yaw(a: float, ref: float = 0.0, lo: float = -np.pi, hi: float = np.pi) -> float:
    """A squeeze axis is the same turned by pi: of its yaws a + k pi within the wrist's range [lo, hi], the
    one nearest the current yaw ``ref`` (least wrist turning; continuous in ``a`` except where two are
    equally near, a squeeze axis at right angles to the hand's)."""
    ks = np.arange(-4, 5)
    cands = [a + k * np.pi for k in ks if lo <= a + k * np.pi <= hi]
    return float(min(cands, key=lambda y: abs(y - ref)))


class ScriptedExpert:
    """A privileged expert for any MuseEnvs task (reads ``env.unwrapped``)."""

    def __init__(self, env, noise: float = 0.0, seed: int | None = None):
        self.env = env.unwrapped
        self.noise = float(noise)
        self.rng = np.random.default_rng(seed)
        self._fk = mujoco.MjData(self.env.model)
        self._cd = mujoco.MjData(self.env.model)  # collision checks of candidate grasp poses
        self._hand_set = set(self.env.hand.geom_ids.tolist())
        # geom -> the hand part it belongs to (0 palm / wrist, 1-5 thumb, index, mid, ring, pinky): ``_holding``
        m = self.env.model
        self._is_hand = np.zeros(m.ngeom, bool)
        self._is_hand[self.env.hand.geom_ids] = True
        self._part_of = np.zeros(m.ngeom, np.int8)
        for g in self.env.hand.geom_ids:
            name = m.body(m.geom_bodyid[g]).name
            self._part_of[g] = next((k for k, f in enumerate(("thumb", "index", "mid", "ring", "pinky"), 1)
                                     if f in name), 0)
        self.queue: list[Waypoint] = []
        self._step_in_wp = 0
        self._stage_planned = -1
        self._plan_done = False
        self._plan_ref: tuple[str, np.ndarray, float] | None = None  # target, its position and yaw when planned
        self.replans = 0  # plans re-made because the state no longer fit them (the target moved, not held)
        self.label_phase = ""  # the phase of the waypoint the last act() steered to
        # (18,) float32: the last action before the injected noise (the DART label of that state); None
        # before the first act().
        self.last_clean_action: np.ndarray | None = None

    # --- forward kinematics helpers (privileged, on a private MjData) --------------------------------
    def _pose_hand(self, rot: np.ndarray, fingers: np.ndarray) -> np.ndarray:
        """Kinematics of the hand alone at a wrist rotation/shape on the private MjData; the wrist's position."""
        env, d = self.env, self._fk
        d.qpos[:] = 0
        d.qpos[env.hand.qpos_adr[3:6]] = rot
        d.qpos[env.hand.qpos_adr[6:]] = fingers
        mujoco.mj_kinematics(env.model, d)
        return d.xpos[env.model.body("xhand/wrist").id]

    def _offset(self, rot: np.ndarray, fingers: np.ndarray, sites: list[str]) -> np.ndarray:
        """World vector from the wrist joint origin to the mean of ``sites`` for a wrist rotation/shape."""
        w = self._pose_hand(rot, fingers)
        pts = [self._fk.site_xpos[self.env.model.site("xhand/" + s).id] for s in sites]
        return np.mean(pts, axis=0) - w

    def _hand_bottom(self, rot: np.ndarray, fingers: np.ndarray) -> float:
        """Height of the hand's lowest point below the wrist joint origin (m, > 0) for a rotation and shape,
        from the exact extents of its geoms (a steep hand reaches 24 cm below the wrist, a flat one 13 cm)."""
        env, d, m = self.env, self._fk, self.env.model
        w = self._pose_hand(rot, fingers)[2]
        low = np.inf
        for g in env.hand.geom_ids:
            R, sz, t, z = d.geom_xmat[g].reshape(3, 3), m.geom_size[g], m.geom_type[g], d.geom_xpos[g][2]
            if t == mujoco.mjtGeom.mjGEOM_BOX:
                z -= np.abs(R[2]) @ sz
            elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
                z -= abs(R[2, 2]) * sz[1] + sz[0]
            elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
                z -= abs(R[2, 2]) * sz[1] + sz[0] * np.hypot(R[2, 0], R[2, 1])
            elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
                z -= sz[0]
            else:
                z -= m.geom_rbound[g]
            low = min(low, float(z))
        return w - low

    def _transit_z(self, rot: np.ndarray, fingers: np.ndarray, exclude: str | None = None) -> float:
        """Wrist joint z (relative to the wrist base) at which the hand, so posed, passes over every
        object on the table (boxes with closed walls, standing drinks, the basket) but ``exclude``."""
        env = self.env
        tops = [BASKET_HEIGHT]
        for inst in env.episode.placements:
            if inst != exclude:
                spec = env.scene.slots[inst]
                tops.append(env.data.xpos[env.scene.instance_body[inst]][2] +
                            (BOX_OUTER[2] if spec.category == "box" else spec.size[2]))
        return max(tops) + TRANSIT_MARGIN + self._hand_bottom(rot, fingers) - WRIST_BASE[2]

    def _wrist_for(self, point: np.ndarray, rot: np.ndarray, fingers: np.ndarray, sites: list[str]) -> np.ndarray:
        """Wrist joint target that puts the hand point (mean of sites) at world ``point``."""
        off = self._offset(rot, fingers, sites)
        return np.concatenate([point - off - np.asarray(WRIST_BASE), rot])

    # --- planning ------------------------------------------------------------------------------------
    def reset(self) -> None:
        self.last_clean_action = None
        self.queue = []
        self._step_in_wp = 0
        self._stage_planned = -1
        self._plan_done = False
        self._plan_ref = None
        self.replans = 0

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

    def _yaw_now(self) -> tuple[float, float, float]:
        """The hand's current yaw (its wrist target) and the wrist yaw joint's range."""
        lo, hi = (float(v) for v in self.env.hand.ranges[3])
        return float(np.clip(self.env.wrist_target[3], lo, hi)), lo, hi

    def _clear_yaw(self, inst: str, centre: np.ndarray) -> float:
        """Hand yaw for a round object (any squeeze direction holds it): the yaw nearest the hand's current
        one whose thumb (behind the object) and fingertips (beyond it) clear the basket walls and the other
        objects by CLEAR_MIN, searched outward in YAW_STEP steps (of two equally near, the clearer); where
        none does, the clearest yaw. The label then follows the scene continuously, instead of jumping
        between four discrete yaws as their clearance ranking changes."""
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

        def score(yaw: float) -> float:
            fwd = np.array([-np.sin(yaw), np.cos(yaw)])
            return min(clearance(centre[:2] - fwd * 0.08), clearance(centre[:2] + fwd * 0.07))

        ref, lo, hi = self._yaw_now()
        best, best_score = ref, -np.inf
        for k in range(int(np.ceil((hi - lo) / YAW_STEP)) + 1):
            scored = [(score(y), y) for y in {ref + k * YAW_STEP, ref - k * YAW_STEP} if lo <= y <= hi]
            if not scored:
                break
            top = max(scored)
            if top[0] >= CLEAR_MIN:
                return float(top[1])
            if top[0] > best_score:
                best_score, best = top
        return float(best)

    def _hand_penetration(self, wrist: np.ndarray, fingers: np.ndarray, ignore: set[int]) -> float:
        """How deep (m, summed over contacts) the hand, posed at ``wrist`` with ``fingers`` in the current
        scene, would sit inside anything but the geoms in ``ignore``, counting a CLEARANCE skin."""
        env, m, d = self.env, self.env.model, self._cd
        d.qpos[:] = env.data.qpos
        d.qpos[env.hand.qpos_adr[:6]] = wrist
        d.qpos[env.hand.qpos_adr[6:]] = fingers
        hand = env.hand.geom_ids
        margin0 = m.geom_margin[hand].copy()
        try:
            m.geom_margin[hand] = CLEARANCE
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
        finally:
            m.geom_margin[hand] = margin0
        hs = self._hand_set
        pen = 0.0
        for c in d.contact[:d.ncon]:
            a, b = (c.geom1 in hs), (c.geom2 in hs)
            if a != b and (c.geom2 if a else c.geom1) not in ignore:
                pen += max(0.0, CLEARANCE - c.dist)
        return pen

    def _grasp(self, inst: str, hand_yaw: float, pitch: float, in_box: bool, along: float = 0.0) -> dict:
        """Wrist poses and finger shapes of one pick of ``inst`` with the squeeze axis at ``hand_yaw``."""
        env = self.env
        spec = env.scene.slots[inst]
        hint = spec.grasp
        p = self._body_pose(inst)[0]
        centre = self._grasp_centre(inst, along)
        low = hint.height < 0.05
        fwd = np.array([-np.sin(hand_yaw), np.cos(hand_yaw), 0.0])  # squeeze direction, thumb -> fingers
        rot = np.array([hand_yaw, pitch, 0.0])
        if low and in_box:
            # Low items on a box floor: a pinch centred on the item, the fingers opened only as far as the item
            # needs (there are a few cm to the walls), thumb and fingertips meeting at mid-height.
            shape = self._preshape(rot, hint.width + 2 * IN_BOX_PINCH_CLEAR)
            open_shape = shape
            sites = PINCH_SITES
            grasp_pt = centre.copy()
            grasp_pt[2] = p[2] + PINCH_HEIGHT * spec.size[2]
            # Closed to a spread IN_BOX_SQUEEZE under the item's width: the servos then press with a bounded
            # force; closing to a fist squeezed rolls up and out from between the tips.
            closed = self._preshape(rot, max(hint.width - IN_BOX_SQUEEZE, 0.0))
        elif low:
            # Low objects: the long thumb is set first beside the object's near side, its tip just above
            # the support, and the fingers curl over the far side pushing the object against it.
            open_shape = OPEN_LOW
            sites = ["thumb_tip"]
            gap = hint.pinch_gap if hint.pinch_gap is not None else LOW_GAP
            dz = hint.pinch_dz if hint.pinch_dz is not None else LOW_DZ
            grasp_pt = centre - fwd * (hint.width / 2 + gap)
            grasp_pt[2] = p[2] + dz  # the body origin is at the object's base
            closed = CLOSED_LOW
            shape = OPEN_LOW
        else:
            # In a box the thumb opens less (IN_BOX_OPEN): swung fully back it would land on the box wall.
            open_shape = IN_BOX_OPEN if in_box else OPEN
            sites = ["thumb_tip", "middle_tip", "index_tip"]
            # In a box the pinch height shifts by IN_BOX_RAISE (a little lower: a higher pinch lets the can slip).
            raise_z = IN_BOX_RAISE if in_box else 0.0
            grasp_pt = centre + np.array([0.0, 0.0, hint.height + raise_z])
            shape = 0.55 * open_shape + 0.45 * CLOSED
            closed = CLOSED
        w_grasp = self._wrist_for(grasp_pt, rot, shape, sites)
        if in_box:
            # A steep hand's fingertips reach lower than its thumb: the lowest point of the open hand stays
            # FLOOR_CLEAR above the box floor (the thumb then meets the item higher up its side).
            floor_z = p[2] + FLOOR_CLEAR + self._hand_bottom(rot, open_shape) - WRIST_BASE[2]
            w_grasp[2] = max(w_grasp[2], floor_z)
        # Low items in a box close all the way to their squeeze shape (``closed`` above).
        frac = 1.0 if (low and in_box) else hint.close
        close = open_shape + frac * (closed - open_shape)
        base = w_grasp[:3] + np.asarray(WRIST_BASE)
        tips = [base[2] + self._offset(rot, shape, [site])[2] - p[2] for site in ("thumb_tip", "index_tip")]
        return {"w_grasp": w_grasp, "open": open_shape, "close": close, "rot": rot, "centre": centre,
                "tip_height": max(tips)}

    def _spread(self, rot: np.ndarray, fingers: np.ndarray) -> float:
        """Thumb tip to the index/middle fingertips' midpoint along the squeeze direction (m)."""
        t = self._offset(rot, fingers, ["thumb_tip"])
        f = self._offset(rot, fingers, ["index_tip", "middle_tip"])
        return float((f - t)[:2] @ np.array([-np.sin(rot[0]), np.cos(rot[0])]))

    def _preshape(self, rot: np.ndarray, spread: float) -> np.ndarray:
        """The most closed three-finger pinch shape (thumb, index and middle from OPEN_LOW toward
        CLOSED_LOW; ring and little finger tucked in, out of the way of the walls) whose thumb-finger
        spread is at least ``spread``."""
        f = OPEN_LOW.copy()
        for a in np.linspace(0.8, 0.0, 17):
            f = OPEN_LOW + a * (CLOSED_LOW - OPEN_LOW)
            f[TUCKED] = CLOSED[TUCKED]
            if self._spread(rot, f) >= spread:
                return f
        return f

    def _grasp_centre(self, inst: str, along: float = 0.0) -> np.ndarray:
        """The point to pinch, ``along`` m from the default along the object's local x axis."""
        p, yaw_obj = self._body_pose(inst)
        local = np.array([along, 0.0, 0.0])
        if self.env.scene.slots[inst].name == "shovel":
            local[0] += SHOVEL_HANDLE_X  # the handle's centre
        c, s = np.cos(yaw_obj), np.sin(yaw_obj)
        return p + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1], 0.0])

    def _grasp_cost(self, g: dict, inst: str, floor: set[int], item: set[int]) -> float:
        """Penetration of the open hand into the box walls or the item along the final descent, and of the
        hand, open and closed at the grasp pose, into the walls (the pose itself keeps it off the floor).
        ``floor``: the table and box floor geoms; ``item``: the item's geoms."""
        # On the way down from the crossing height (an open lid stands up to 33 cm high behind its box) the
        # open hand touches nothing; at the bottom it may touch the item.
        top = self._above_z(g, inst) - g["w_grasp"][2]
        cost = 0.0
        for dz in np.arange(0.0, top + 1e-9, DESCENT_STEP):
            w = g["w_grasp"].copy()
            w[2] += dz
            cost += self._hand_penetration(w, g["open"], floor | item if dz == 0 else floor)
        return cost + self._hand_penetration(g["w_grasp"], g["close"], floor | item)

    def _above_z(self, g: dict, inst: str) -> float:
        """Wrist z of the waypoint above a grasp: 12 cm over it, and high enough to cross the table."""
        return max(g["w_grasp"][2] + 0.12, SAFE_Z - WRIST_BASE[2], self._transit_z(g["rot"], g["open"], inst))

    def _watch(self, inst: str) -> None:
        """The object the plan is made for (a subclass may aim elsewhere than the stage's target), as it is
        now: what ``_consistent`` compares the scene with."""
        p, yaw = self._body_pose(inst)
        self._plan_ref = (inst, p, yaw)

    def _plan_pick_place(self, inst: str) -> list[Waypoint]:
        self._watch(inst)
        env = self.env
        spec = env.scene.slots[inst]
        hint = spec.grasp
        yaw_obj = self._body_pose(inst)[1]
        centre = self._grasp_centre(inst)
        box = next((b for b, items in env.episode.hidden.box_contents.items() if inst in items), None)
        low = hint.height < 0.05
        # Squeeze axis (world y at hand yaw 0) onto the object's narrow local axis; round objects: the
        # squeeze direction with the most clearance.
        if spec.name in ROUND:
            hand_yaw = self._clear_yaw(inst, centre)
        else:
            hand_yaw = _squeeze_yaw(yaw_obj if hint.width_axis == "y" else yaw_obj + np.pi / 2, *self._yaw_now())
        pitch = 0.0 if not low else LOW_PITCH
        if box is None:
            g = self._grasp(inst, hand_yaw, pitch, False)
        else:
            # In a box the hand has a few cm beside the item: of the squeeze directions the item allows and a
            # few finger pitches (steep ones keep palm and wrist above the walls), take the first in order of
            # preference whose hand stays clear of the walls on the way down and when closed.
            box_yaw = self._body_pose(box)[1]
            if spec.name in ROUND:
                across = _squeeze_yaw(box_yaw + np.pi / 2, *self._yaw_now())  # standing: across the short side first
                yaws = [box_yaw + k * np.pi / 4 for k in range(8)] if low else \
                    [across, across + np.pi, box_yaw, box_yaw + np.pi]
            else:
                yaws = [hand_yaw, hand_yaw + np.pi]
            pitches = IN_BOX_PITCHES if low else (0.0,)
            # Elongated items may be pinched anywhere along their handle (the trowel's is 9 cm long).
            alongs = IN_BOX_ALONG if spec.name not in ROUND else (0.0,)
            m = env.model
            floor = {m.geom("table").id, m.geom(f"{box}_bottom").id}
            item = set(env.scene.instance_geoms[inst].tolist())
            best, best_cost = None, np.inf
            for pt in pitches:
                for al in alongs:
                    for yw in yaws:
                        g = self._grasp(inst, _wrap(yw), pt, True, al)
                        if low and g["tip_height"] > PINCH_TIP_MAX * spec.size[2]:
                            continue  # a tip would ride over the item's top instead of pressing its side
                        cost = self._grasp_cost(g, inst, floor, item)
                        if cost < best_cost - 1e-4:
                            best, best_cost = g, cost
                if best_cost < 1e-4:
                    break
            g = best
            centre = g["centre"]
        rot, open_shape, close = g["rot"], g["open"], g["close"]
        w_grasp = g["w_grasp"].copy()
        w_grasp[:3] += self.rng.normal(0, 0.004 * (self.noise > 0), 3)
        # Rise and turn where the hand is (turning over a box, the fingers sweep its open lid shut), cross at
        # a height where the posed hand clears every object but the target (a steep hand over a 14 cm box wall
        # needs its wrist 40 cm up), then descend onto it.
        w_up = env.wrist_target.copy()
        w_up[2] = max(w_up[2], self._transit_z(w_up[3:], RELAXED, inst), self._transit_z(rot, RELAXED, inst))
        w_up[3:] = rot
        w_above = w_grasp.copy()
        w_above[2] = self._above_z(g, inst)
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
        # Low items in a box hang from a fingertip pinch that lets them pivot: they are lifted and carried
        # slowly (a jerk swings the trowel's blade out of the pinch).
        slow = low and box is not None
        v_ease, v_move = (EASE_SLOW, CARRY_SLOW) if slow else (None, None)
        return [
            Waypoint(w_up, RELAXED, 1, phase="approach"),
            Waypoint(w_above, open_shape, 14, phase="approach"),
            Waypoint(w_grasp, open_shape, 10, phase="approach"),
            Waypoint(w_grasp, close, 10),
            Waypoint(w_ease, close, EASE_STEPS, speed=v_ease, phase="hold"),
            Waypoint(w_lift, close, 12, speed=v_move, phase="hold"),
            Waypoint(w_over, close, 16, speed=v_move, phase="hold"),
            Waypoint(w_drop, close, 6, speed=v_move, phase="hold"),
            Waypoint(w_drop, open_shape, 8),
            Waypoint(w_over, RELAXED, 8),
        ]

    def _plan_open_box(self, box: str) -> list[Waypoint]:
        self._watch(box)
        p, yaw = self._body_pose(box)
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        size = self.env.scene.slots[box].size  # the carton's is BOX_OUTER; a shoe box has its own
        hx, hy, hz = size[0] / 2, size[1] / 2, size[2]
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
        wps = [Waypoint(w_front_hi, RELAXED, 14, phase="approach"), Waypoint(w_front, HOOK, 10, phase="approach"),
               Waypoint(w_under, HOOK, 8, phase="approach")]
        # The hook point stays under the tab in the lid's frame while the lid swings about its hinge.
        for ang in np.linspace(0.1, LID_ARC_END, 10):
            wps.append(Waypoint(self._wrist_for(under_tab(float(ang)), rot, HOOK, sites), HOOK, 3, tol=0.01,
                                phase="arc", angle=float(ang)))
        # Leave the open lid without touching it: the hand ends behind the hinge, so it first slides
        # sideways past the lid's edge, then comes forward over the front of the box.
        last = wps[-1].wrist.copy()
        side = last.copy()
        toward_centre = 1.0 if p[0] < 0 else -1.0  # slide toward the table's middle, where there is room
        side[:3] += R @ np.array([toward_centre * (2 * hx + 0.01), 0.0, 0.04])
        front = side.copy()
        front[:3] += R @ np.array([0.0, -0.3, 0.0])
        front[2] = max(front[2], SAFE_Z - WRIST_BASE[2] + 0.05)
        wps += [Waypoint(last, RELAXED, 4), Waypoint(side, RELAXED, 8), Waypoint(front, RELAXED, 10)]
        return wps

    # --- acting --------------------------------------------------------------------------------------
    def _holding(self, inst: str) -> bool:
        """The hand holds ``inst``: two of its parts touch it (the thumb, a finger, another finger or the
        palm; in a box the fingers close a can against each other with the thumb clear of the wall). A hand
        closed on nothing touches it nowhere, a hand pushing it with one finger in one place."""
        d = self.env.data
        n = d.ncon
        if n == 0:
            return False
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        mine = self.env.scene.instance_geoms[inst]
        hand = np.concatenate([g1[np.isin(g2, mine)], g2[np.isin(g1, mine)]])
        parts = self._part_of[hand[self._is_hand[hand]]]
        return len(np.unique(parts)) >= 2

    def _consistent(self) -> bool:
        """Whether the plan's current waypoint still fits the state (see ``Waypoint.phase``)."""
        env, wp = self.env, self.queue[0]
        if self._plan_ref is None or wp.phase == "free":
            return True
        inst, p0, yaw0 = self._plan_ref
        if wp.phase == "approach":
            p, yaw = self._body_pose(inst)
            turns = env.scene.slots[inst].name not in ROUND
            return (np.linalg.norm(p - p0) <= REPLAN_MOVE and
                    (not turns or abs(_wrap(yaw - yaw0)) <= REPLAN_TURN))
        if wp.phase == "hold":
            return self._holding(inst)
        if wp.phase == "arc":
            return float(env.data.qpos[env._lid_qpos[inst]]) >= wp.angle - ARC_LAG
        return True

    def act(self, obs: dict | None = None) -> np.ndarray:
        env = self.env
        # A plan runs to its end even when the stage completes midway (the lid must be swung fully open and
        # released before the hand leaves it); then the next stage is planned, or the same stage again if
        # the attempt failed (a retry). A plan the state no longer fits is made again from the scene as it is.
        if self._stage_planned == -1 or self._plan_done:
            self._plan_stage()
            self._plan_done = False
        elif not self._consistent():
            self._plan_stage()
            self.replans += 1
        wp = self.queue[0]
        self.label_phase = wp.phase  # the phase of the waypoint this action steers to (Waypoint.phase)
        scale = np.array([MAX_DPOS] * 3 + [MAX_DROT] * 3)
        delta = (wp.wrist - env.wrist_target) / scale
        if wp.speed is not None:
            n = np.linalg.norm(delta[:3]) * MAX_DPOS / wp.speed
            if n > 1:
                delta[:3] /= n
        a = np.concatenate([np.clip(delta, -1, 1), env.hand.finger_actions(wp.fingers)])
        self._step_in_wp += 1
        q = env.hand.wrist_qpos(env.data)
        # The wrist target travels at the interface's speed limit (a half turn of yaw takes 26 steps); once
        # it is there, the hand comes within tolerance or stops against a contact (blocked). With action
        # noise the target jitters about the waypoint by a few noise-sized steps.
        off = np.abs(np.clip(wp.wrist, *env.hand.ranges[:6].T) - env.wrist_target)
        slack = 3.0 * self.noise
        target_there = off[:3].max() <= 1e-6 + slack * MAX_DPOS and off[3:].max() <= 1e-6 + slack * MAX_DROT
        reached = target_there and np.linalg.norm(q[:3] - wp.wrist[:3]) < wp.tol + slack * MAX_DPOS and \
            np.abs(q[3:] - wp.wrist[3:]).max() < ROT_TOL + slack * MAX_DROT
        v = env.data.qvel[env.hand.qvel_adr]
        blocked = target_there and np.linalg.norm(v[:3]) < STILL_LIN and np.abs(v[3:6]).max() < STILL_ANG
        qf = env.hand.finger_qpos(env.data)
        fingers_done = np.abs(qf - wp.fingers).max() < FINGER_TOL or np.abs(v[6:]).max() < FINGER_STILL
        if not fingers_done and self.noise > 0:
            # Under action noise the fingers never fall still (a hand at noise 0.1 closed on a bottle, short of
            # its targets by the bottle, jitters at 1-3 rad/s): they have closed when they no longer move
            # towards their targets on average. Without noise closed fingers stop, and this never decides.
            fingers_done = float(np.mean(v[6:] * np.sign(wp.fingers - qf))) < FINGER_PROGRESS
        if self._step_in_wp >= wp.steps and (reached or blocked) and fingers_done:
            if len(self.queue) > 1:
                self.queue.pop(0)
            else:
                self._plan_done = True
            self._step_in_wp = 0
        self.last_clean_action = np.clip(a, -1.0, 1.0).astype(np.float32)
        if self.noise > 0:
            a = a + self.rng.normal(0.0, self.noise, a.shape)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    # --- the clean plan from a state (chunk labels) --------------------------------------------------------
    def _snapshot(self) -> dict:
        return {"queue": list(self.queue), "step": self._step_in_wp, "stage": self._stage_planned,
                "done": self._plan_done, "ref": self._plan_ref, "replans": self.replans,
                "last": self.last_clean_action, "rng": copy.deepcopy(self.rng.bit_generator.state)}

    def _restore(self, snap: dict) -> None:
        self.queue = list(snap["queue"])
        self._step_in_wp, self._stage_planned, self._plan_done = snap["step"], snap["stage"], snap["done"]
        self._plan_ref, self.replans, self.last_clean_action = snap["ref"], snap["replans"], snap["last"]
        self.rng.bit_generator.state = copy.deepcopy(snap["rng"])

    def plan_chunk(self, chunk: int) -> np.ndarray:
        """(chunk, 18) float32: the targets this expert would command over the next ``chunk`` steps from the
        env's present state, without noise: the commanded wrist pose after each step (the env's own
        integration of the clean action) and the finger targets in action units ([-1, 1]). Its row 0 is
        what :meth:`act` returns clean at this state.

        The env and this expert step ahead on a copy (``MuseEnv.lookahead``) and come back: neither changes.
        These are the chunk labels of a recorded step (issue 28 item 1): what the expert would do from that
        state, where the commanded path ``wrist_target[t + k]`` would carry the injected noise (demos) or the
        policy's own motion (DAgger)."""
        if chunk < 1:
            raise ValueError(f"plan_chunk: chunk must be >= 1, got {chunk}")
        env = self.env
        saved = self._snapshot()
        out = np.empty((chunk, 18), np.float32)
        try:
            with env.lookahead() as sim:
                for k in range(chunk):
                    self.act()
                    a = self.last_clean_action
                    sim.step(a)
                    out[k, :6] = env.wrist_target
                    out[k, 6:] = a[6:]
        finally:
            self._restore(saved)
        return out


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
