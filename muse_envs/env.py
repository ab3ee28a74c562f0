"""MuseEnv: the Gymnasium environment shared by every MuseEnvs task.

## Description
A 12-DoF dexterous hand (Robotera XHand model) on a 6-DoF position-controlled wrist works on a table
top. Each task family samples a scene whose decisive property is physical and invisible in RGB
(temperature, sound, what a closed box holds); a co-mounted rig carries an RGB camera, a thermal camera,
a 6+1 microphone array and a 60 GHz radar.

## Action Space
``Box(-1, 1, (18,), float32)``: wrist delta position (3, x 2 cm/step), wrist delta rotation (3: yaw,
pitch, roll; x 0.12 rad/step), 12 finger targets scaled to the joint ranges (see ``robot/hand.py``).
Out-of-range values are clipped; a wrong shape, NaN or inf raises ``ValueError`` and leaves the state as
it was.

## Observation Space
| key          | space                                 | meaning                                             |
|--------------|---------------------------------------|-----------------------------------------------------|
| rgb          | Box(0, 255, (H, W, 3), uint8)         | head RGB camera (RealSense colour, 42.5 deg fovy)   |
| proprio      | Box((36,), float32), finite bounds    | wrist + finger joint positions, then velocities     |
| instruction  | InstructionText(max_length=200): a Text | the natural-language instruction (a str)          |
| thermal      | Box(-50, 200, (H, W), float32)        | deg C on the RGB grid (only with sensors)           |
| acoustic     | Box(-100, 200, (H, W), float32)       | dB SPL on the RGB grid (only with sensors)          |
| mmwave       | Box(-300, 100, (H, W), float32)       | dB on the RGB grid (only with sensors)              |

## Success
``info`` carries the paper's terms, computed by ``tasks.base.Scorer`` from the physical state:
``sensing_success``, ``manipulation_success``, ``task_success``, ``score``, ``stage``, ``stage_results``,
plus ``target_names`` and ``candidate_names`` (MuJoCo body names). Reward is sparse: 1 on the step the
task succeeds. The episode terminates when the last stage's manipulation is completed (right object or
not); it is truncated by the registered step limit.

## Randomizations
Per seed: sub-task, number of candidates (2-3), which candidate is the target, positions and yaw,
distractors (0-2), colours (independent of the hidden state), room temperature, drink temperatures,
ring period and level, basket position.

## Arguments
``task`` (a Task or its registered name), ``sensors`` ("none", "all" or a subset of
("thermal", "acoustic", "mmwave")), ``image_size`` (int or (H, W)), ``render_mode`` ("rgb_array"),
``render_camera`` (one of the model's cameras: "overview" (default), "head_rgb", "thermal_cam"),
``shadows`` (a bool, default False), plus task kwargs (``subtask``, ``n_candidates``, ``n_distractors``;
``python -m muse_envs.docs`` lists them per ID). A bad value, or an argument not among these, raises
``ValueError`` naming the argument, the value and what is allowed.

``reset(seed=..., options=...)`` takes ``options`` None or a dict with the keys of ``RESET_OPTIONS``:
``"subtask"``, a sub-task of this task to sample for this episode only (None: the env's own ``subtask``
setting; the next reset without it goes back to that); the episode is the one an env made with that
``subtask`` samples from the same seed. Any other key raises ``ValueError`` naming it.

## State
``get_state()`` / ``set_state(state)`` clone everything the next steps depend on (physics, the model
fields a reset edits, episode, scorer, targets, RNGs, sensor state) and the constructor arguments it
depends on (``set_state`` refuses a state of an env made with others, naming them); ``copy.deepcopy`` and
``pickle`` work through them. For an env from ``gym.make`` use ``muse_envs.get_state(env)`` /
``muse_envs.set_state(env, state)`` (``muse_envs.cloning``): they carry the wrappers' state too
(``TimeLimit``'s step count, ``OrderEnforcing``'s reset flag, ...).

## Version History
- v0: initial release.
"""

from __future__ import annotations

import contextlib
import copy
import string
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from muse_envs.objects import COLOURS
from muse_envs.rendering import check_gl_backend, sized_renderer
from muse_envs.spaces import InstructionText
from muse_envs.robot.hand import ACTION_DIM, HOME_WRIST, PROPRIO_DIM, Hand
from muse_envs.scene.builder import BASKET_HEIGHT, BASKET_INNER_HALF, SceneConfig, build_scene
from muse_envs.tasks.base import Episode, Scorer, Task, hand_lifts, lowest_z

SENSOR_NAMES = ("thermal", "acoustic", "mmwave")
INSTRUCTION_CHARSET = string.ascii_letters + string.digits + " .,-'!?"
SETTLE_STEPS = 200  # 0.4 s of physics at reset: drapes the coverings' flaps and rests everything
STATE_VERSION = 2  # MuseEnv.get_state()'s layout (2: the constructor arguments, "args")
# Model fields an episode edits at reset (basket pose, colours, parked objects' collisions and gravity):
# part of the state, since the model is shared by every episode of the env.
EPISODE_MODEL_FIELDS = ("body_pos", "geom_rgba", "geom_contype", "geom_conaffinity", "body_gravcomp")


IMAGE_SIZE_RANGE = (16, 1024)  # px per side of the RGB observation (SceneConfig checks it too)
ENV_ARGS = ("sensors", "image_size", "render_mode", "render_camera", "shadows")  # besides task and its kwargs
RESET_OPTIONS = ("subtask",)  # the keys reset(options=...) takes
CAMERAS = ("overview", "head_rgb", "thermal_cam")  # the scene's cameras (render_camera= checks the model's own)
# The constructor arguments a state depends on (set_state refuses a state of an env made with others);
# render_mode and render_camera only choose what render() draws, so a clone may differ in them.
STATE_ARGS = ("task", "sensors", "image_size", "shadows", "subtask", "n_candidates", "n_distractors")


def task_kwargs_of(task_cls: type[Task]) -> tuple[str, ...]:
    """The keyword arguments a task class takes (``n_distractors`` only where its scenes have distractors)."""
    import inspect

    names = [p for p in inspect.signature(task_cls.__init__).parameters if p != "self"]
    return tuple(p for p in names if p != "n_distractors" or task_cls.uses_distractors)


def parse_sensors(sensors: str | tuple | list | None) -> tuple[str, ...]:
    """Normalise the ``sensors`` argument to a tuple of sensor names, with a clear error."""
    allowed = f"'none', 'all', one of {SENSOR_NAMES} or a list/tuple of them"
    if sensors is None or sensors == "none":
        return ()
    if sensors == "all":
        return SENSOR_NAMES
    if isinstance(sensors, str):
        sensors = (sensors,)
    if not isinstance(sensors, (tuple, list)):
        raise ValueError(f"sensors={sensors!r} ({type(sensors).__name__}) is not allowed; give {allowed}")
    out = []
    for s in sensors:
        if s not in SENSOR_NAMES:
            raise ValueError(f"unknown sensor {s!r} in sensors={sensors!r}; give {allowed}")
        if s not in out:
            out.append(s)
    return tuple(out)


def parse_image_size(image_size: Any) -> tuple[int, int]:
    """``image_size`` (an int, or (H, W) ints, each 16..1024) as (H, W), with a clear error."""
    lo, hi = IMAGE_SIZE_RANGE
    sides = (image_size, image_size) if not isinstance(image_size, (tuple, list)) else tuple(image_size)
    ok = len(sides) == 2 and all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
                                 and lo <= v <= hi for v in sides)
    if not ok:
        raise ValueError(f"image_size={image_size!r} is not allowed; give an int or (height, width) of ints, "
                         f"each {lo}..{hi} px")
    return int(sides[0]), int(sides[1])


# MjData counters of island sleeping that its pickling (mujoco 4.0.1) drops (they come back as if every body
# were awake, and mj_step then fails with "contact between sleeping bodies").
SLEEP_COUNTERS = ("nbody_awake", "nparent_awake", "ntree_awake", "nv_awake")


def _data_scalars(data: mujoco.MjData) -> dict[str, int]:
    return {f: int(getattr(data, f)) for f in SLEEP_COUNTERS}


def _picklable(obj: Any) -> bool:
    import pickle

    try:
        pickle.dumps(obj)
    except Exception:  # noqa: BLE001 - any failure means "cannot be pickled"
        return False
    return True


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


class MuseEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, task: Task | str, sensors: str | tuple | list | None = "none",
                 image_size: int | tuple[int, int] = 128, render_mode: str | None = None,
                 render_camera: str = "overview", shadows: bool = False, **task_kwargs: Any):
        # What rebuilds this env in another process (pickle / deepcopy go through get_state, see __getstate__).
        self._init_args = {"task": task, "sensors": sensors, "image_size": image_size, "render_mode": render_mode,
                           "render_camera": render_camera, "shadows": shadows, **task_kwargs}
        if isinstance(task, str):
            from muse_envs.tasks.registry import TASKS
            if task not in TASKS:
                raise ValueError(f"unknown task: task={task!r} is not allowed; choose one of {sorted(TASKS)}")
            allowed = task_kwargs_of(TASKS[task])
            unknown = {k: v for k, v in task_kwargs.items() if k not in allowed and k != "n_distractors"}
            if unknown:  # n_distractors: the Task says why its scenes have none
                k, v = next(iter(unknown.items()))
                raise ValueError(f"unknown argument {k}={v!r} for task {task!r}: it is not allowed; the env "
                                 f"takes {list(ENV_ARGS)} and this task {list(allowed)} "
                                 "(python -m muse_envs.docs lists them per ID)")
            task = TASKS[task](**task_kwargs)
        elif task_kwargs:
            raise ValueError(f"task kwargs {sorted(task_kwargs)} given with a Task instance; give them to the Task")
        check_gl_backend()  # fail here, with what to do, rather than at the first frame
        if not isinstance(render_camera, str):
            raise ValueError(f"render_camera={render_camera!r} is not allowed; give a camera name (str)")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not allowed; give None or 'rgb_array'")
        if not isinstance(shadows, (bool, np.bool_)):
            raise ValueError(f"shadows={shadows!r} ({type(shadows).__name__}) is not allowed; give True or False")
        self.task = task
        self.sensors = parse_sensors(sensors)
        self.cfg = SceneConfig(image_size=parse_image_size(image_size), shadows=bool(shadows))
        self.scene = build_scene(task.slots(), self.cfg)
        self.model = self.scene.model
        cameras = [self.model.camera(i).name for i in range(self.model.ncam)]
        if render_camera not in cameras:
            raise ValueError(f"render_camera={render_camera!r} is not allowed; choose one of the model's cameras "
                             f"{cameras}")
        self.data = mujoco.MjData(self.model)
        self.hand = Hand(self.model)
        self.n_substeps = int(round(self.cfg.control_dt / self.cfg.timestep))
        self.render_mode = render_mode
        self.render_camera = render_camera
        self._renderer: mujoco.Renderer | None = None
        self._view_renderer: mujoco.Renderer | None = None
        self._hand_geoms = np.zeros(self.model.ngeom, dtype=bool)
        self._hand_geoms[self.hand.geom_ids] = True
        self._geom_inst_index = np.full(self.model.ngeom, -1, dtype=int)
        self._inst_names = list(self.scene.slots)
        for k, name in enumerate(self._inst_names):
            self._geom_inst_index[self.scene.instance_geoms[name]] = k
        self._free_qpos = {n: int(self.model.jnt_qposadr[self.model.joint(f"{n}_free").id])
                           for n in self._inst_names}
        self._free_dof = {n: int(self.model.jnt_dofadr[self.model.joint(f"{n}_free").id])
                          for n in self._inst_names}
        self._lid_qpos = {n: int(self.model.jnt_qposadr[self.model.joint(f"{n}_lid_hinge").id])
                          for n, s in self.scene.slots.items() if s.category == "box"}
        self._colour_geoms = self._find_colour_geoms()
        # Collision flags of every object geom as built; parked objects get theirs zeroed at reset.
        self._contype0 = self.model.geom_contype.copy()
        self._conaff0 = self.model.geom_conaffinity.copy()
        self.basket_body = self.model.body("basket").id
        H, W = self.cfg.image_size
        obs_spaces: dict[str, spaces.Space] = {
            "rgb": spaces.Box(0, 255, (H, W, 3), np.uint8),
            "proprio": spaces.Box(*self.hand.proprio_bounds(), (PROPRIO_DIM,), np.float32),
            "instruction": InstructionText(max_length=200, charset=INSTRUCTION_CHARSET),
        }
        bounds = {"thermal": (-50.0, 200.0), "acoustic": (-100.0, 200.0), "mmwave": (-300.0, 100.0)}
        for s in self.sensors:
            obs_spaces[s] = spaces.Box(bounds[s][0], bounds[s][1], (H, W), np.float32)
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        self.episode: Episode | None = None
        self.scorer: Scorer | None = None
        self.colours: dict[str, str] = {}
        self.rest_z: dict[str, float] = {}
        self.wrist_target = HOME_WRIST.copy()
        self.finger_target = self.hand.finger_targets(-np.ones(12))
        self.elapsed_steps = 0
        self.tools = None  # the SensorTools, built just below
        self._init_sensor_layer()

    # ------------------------------------------------------------------------------------------------
    def _init_sensor_layer(self) -> None:
        # Imported here: the sensor layer imports the scene/perception modules, which import nothing of the
        # env, but keeping it out of module import keeps `import muse_envs.env` light.
        from muse_envs.sensors.tools import SensorTools, blas_single_thread

        self.tools = SensorTools(self)
        self._blas_single_thread = blas_single_thread

    def _find_colour_geoms(self) -> dict[str, np.ndarray]:
        out = {}
        for name, spec in self.scene.slots.items():
            base = np.array(COLOURS[spec.colours[0]])
            gs = [g for g in self.scene.instance_geoms[name] if np.allclose(self.model.geom_rgba[g], base)]
            out[name] = np.asarray(gs, dtype=int)
        return out

    # ------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        subtask = self._reset_options(options)["subtask"]  # raises before anything changes
        super().reset(seed=seed)
        rng = self.np_random
        m, d = self.model, self.data
        ep = self.task.sample_subtask(rng, subtask)
        self.episode = ep
        # Model edits (basket pose) come before mj_resetData: with island sleeping on, the poses of static
        # bodies are computed at reset, not at every forward pass.
        m.body_pos[self.basket_body] = [ep.basket_xy[0], ep.basket_xy[1], 0.0]
        mujoco.mj_resetData(m, d)
        self.colours = {}
        for name in self._inst_names:
            a = self._free_qpos[name]
            if name in ep.placements:
                pl = ep.placements[name]
                d.qpos[a:a + 3] = pl.pos
                d.qpos[a + 2] += 0.001
                d.qpos[a + 3:a + 7] = _yaw_quat(pl.yaw)
                spec = self.scene.slots[name]
                word = str(rng.choice(spec.colours))
                self.colours[name] = word
                m.geom_rgba[self._colour_geoms[name]] = COLOURS[word]
            self._set_parked(name, name not in ep.placements)
            if name not in ep.placements:
                d.qpos[a:a + 3] = self.scene.park_positions[name]
                d.qpos[a + 3:a + 7] = [1, 0, 0, 0]
        self.hand.reset(d)
        self.wrist_target = HOME_WRIST.copy()
        self.finger_target = self.hand.finger_targets(-np.ones(12))
        self.hand.set_ctrl(d, self.wrist_target, self.finger_target)
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=SETTLE_STEPS)
        self.rest_z = self._lowest_points()  # where each object's lowest point rests (the lift commit's zero)
        self.scorer = Scorer(ep)
        self.elapsed_steps = 0
        if self.tools is not None:
            self.tools.reset()
        return self._obs(), self._info()

    def _reset_options(self, options: dict | None) -> dict[str, Any]:
        """``reset``'s ``options`` checked: every key of ``RESET_OPTIONS`` (None where not given)."""
        if options is None:
            options = {}
        if not isinstance(options, dict):
            raise ValueError(f"reset: options={options!r} is not allowed; give None or a dict with keys from "
                             f"{list(RESET_OPTIONS)}")
        unknown = sorted(set(options) - set(RESET_OPTIONS), key=str)
        if unknown:
            raise ValueError(f"reset: unknown options {unknown} in options={options!r}; allowed keys are "
                             f"{list(RESET_OPTIONS)}")
        sub = options.get("subtask")
        if sub is not None and (not isinstance(sub, str) or sub not in self.task.subtasks):
            raise ValueError(f"reset: options['subtask']={sub!r} is not allowed for {self.task.name}; choose one "
                             f"of {list(self.task.subtasks)} (or None: the env's own subtask)")
        return {k: options.get(k) for k in RESET_OPTIONS}

    def _set_parked(self, name: str, parked: bool) -> None:
        """Parked objects float without contacts (gravity compensated), so they cost no contact solving."""
        m = self.model
        gs = self.scene.instance_geoms[name]
        m.geom_contype[gs] = 0 if parked else self._contype0[gs]
        m.geom_conaffinity[gs] = 0 if parked else self._conaff0[gs]
        bodies = [b for b in range(m.nbody) if self._body_root(b) == self.scene.instance_body[name]]
        m.body_gravcomp[bodies] = 1.0 if parked else 0.0
        # Parked objects are invisible too: every renderer would otherwise pay for their vertices.
        m.geom_rgba[gs, 3] = 0.0 if parked else 1.0

    def _body_root(self, b: int) -> int:
        while self.model.body_parentid[b] != 0:
            b = int(self.model.body_parentid[b])
        return b

    def _check_action(self, action) -> np.ndarray:
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":
            raise ValueError(f"Action dtype {raw.dtype} is not allowed: expected real numbers (float or int), "
                             f"found {action!r}")
        a = raw.astype(np.float64, copy=False)
        if a.shape != (ACTION_DIM,):
            raise ValueError(f"Action shape mismatch: expected ({ACTION_DIM},), found {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a)).tolist()
            raise ValueError(f"Action contains NaN or inf at indices {bad}: {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def step(self, action):
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        a = self._check_action(action)  # raises before anything changes
        touching = self._advance_physics(a)
        if self.tools is not None:
            self.tools.advance(self.cfg.control_dt, touching)
        was = self.scorer.task_success
        self._score(touching)
        info = self._info()
        reward = float(info["task_success"] and not was)
        terminated = bool(self.scorer.finished)
        return self._obs(), reward, terminated, False, info

    def _advance_physics(self, a: np.ndarray) -> set[str]:
        """One control step of the controller and the physics for a checked action; the instances the hand
        touches after it (once per step: the heat model and the scorer both use it)."""
        m, d = self.model, self.data
        self.wrist_target = self.hand.integrate_wrist(self.wrist_target, a[:6])
        self.finger_target = self.hand.finger_targets(a[6:])
        self.hand.set_ctrl(d, self.wrist_target, self.finger_target)
        mujoco.mj_step(m, d, nstep=self.n_substeps)
        self.elapsed_steps += 1
        return self.hand_contacts()

    @contextlib.contextmanager
    def lookahead(self):
        """Step a copy of the world ahead and come back: ``with env.lookahead() as sim: info = sim.step(a)``.

        Inside, ``sim.step(action)`` runs what :meth:`step` runs of the controller, the physics and the scoring
        (the same code) and returns the info; no sensor reads, no observation, no frame, and the sensors'
        clocks and hidden temperatures stand still (nothing in the scoring reads them). On exit everything
        ``step`` may have changed is restored (the state :meth:`get_state` holds but the sensor tools', which
        the lookahead never touches), so the env continues bit-identically, as if it had never looked. This
        is how the scripted expert's clean plan from a state is labelled (``ScriptedExpert.plan_chunk``): a
        physics step costs about a millisecond, an all-sensor observation several."""
        if self.episode is None:
            raise RuntimeError("lookahead() before reset(): there is no episode to look ahead in")
        # The episode object stays: the sensor tools hold references into it (the hidden temperatures), and
        # nothing the lookahead runs changes it (the scorer reads it; only tools.advance evolves it).
        saved = self._core_state(episode=False)
        try:
            yield _Lookahead(self)
        finally:
            self._restore_core(saved)

    # --- scoring from physical state -----------------------------------------------------------------
    def hand_contacts(self) -> set[str]:
        """Instances the hand touches now."""
        d = self.data
        n = d.ncon
        if n == 0:
            return set()
        g1 = d.contact.geom1[:n]
        g2 = d.contact.geom2[:n]
        h1, h2 = self._hand_geoms[g1], self._hand_geoms[g2]
        other = np.where(h1, g2, g1)[h1 ^ h2]
        idx = self._geom_inst_index[other]
        return {self._inst_names[k] for k in np.unique(idx[idx >= 0])}

    def _lowest_points(self, names=None) -> dict[str, float]:
        """World height of the lowest point of each placed object's rigid part (or of ``names`` only): the
        collision geoms of its root body (``tasks.base.lowest_z``; why, beside ``LIFT_COMMIT_DZ``)."""
        m, out = self.model, {}
        for n in (self.episode.placements if names is None else names):
            gs = self.scene.instance_geoms[n]
            collides = (self._contype0[gs] | self._conaff0[gs]) > 0
            rigid = gs[(m.geom_bodyid[gs] == self.scene.instance_body[n]) & collides]
            out[n] = lowest_z(m, self.data, rigid)
        return out

    def _score(self, touching: set[str]) -> None:
        d = self.data
        lifted, in_basket = set(), set()
        bx, by = self.episode.basket_xy
        margin = 0.005
        # Only a touched object can be lifted (hand_lifts): its lowest point is all the rule needs, and the
        # per-geom loop then costs nothing on the steps the hand touches nothing.
        low = self._lowest_points(sorted(touching & set(self.episode.placements)))
        for n in self.episode.placements:
            b = self.scene.instance_body[n]
            p = d.xpos[b]
            if n in low and hand_lifts(True, low[n], self.rest_z[n]):
                lifted.add(n)
            if (abs(p[0] - bx) < BASKET_INNER_HALF - margin and abs(p[1] - by) < BASKET_INNER_HALF - margin
                    and p[2] < BASKET_HEIGHT + 0.02 and n not in touching):
                v = d.qvel[self._free_dof[n]:self._free_dof[n] + 3]
                if np.linalg.norm(v) < 0.05:
                    in_basket.add(n)
        lids = {b: float(d.qpos[a]) for b, a in self._lid_qpos.items() if b in self.episode.placements}
        self.scorer.update(lifted, lids, in_basket)

    def _info(self) -> dict:
        info = self.scorer.info()
        stage = self.episode.stages[info["stage"]]
        info["target_names"] = list(stage.targets)
        info["candidate_names"] = list(stage.candidates)
        info["instruction"] = self.episode.instruction
        info["subtask"] = self.episode.subtask
        return info

    # --- state cloning -------------------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """A copy of everything the next steps depend on; :meth:`set_state` on this env (or on another
        made with the same ID and arguments) continues bit-identically: same observations, rewards, info
        and sensor reads.

        Holds: MuJoCo's whole ``MjData`` (state and the derived quantities the next observation is drawn
        from), the model fields an episode edits at reset (``EPISODE_MODEL_FIELDS``), the episode (with
        its hidden state: temperatures evolve), scorer, wrist / finger targets, step count, colours,
        resting heights, the env's ``np_random``, the sensor tools' state (``SensorTools.get_state``) and
        the constructor arguments the rest depends on (``args``: :meth:`state_args`).
        Plain Python / numpy / MjData values: ``copy.deepcopy`` and ``pickle`` work on it.
        """
        if self.episode is None:
            raise RuntimeError("get_state() before reset(): there is no episode to copy")
        return self._core_state() | {"tools": None if self.tools is None else self.tools.get_state()}

    def _core_state(self, episode: bool = True) -> dict[str, Any]:
        """:meth:`get_state` but the sensor tools' part; ``episode=False`` leaves the episode out too (what
        :meth:`lookahead` saves and restores)."""
        m = self.model
        out = {
            "version": STATE_VERSION,
            "task": self.task.name,
            "args": self.state_args(),
            "data": copy.copy(self.data),
            "data_scalars": _data_scalars(self.data),  # SLEEP_COUNTERS: so that a pickled state restores
            "model": {f: getattr(m, f).copy() for f in EPISODE_MODEL_FIELDS},
            "episode": copy.deepcopy(self.episode) if episode else None,
            "scorer": copy.deepcopy({"results": self.scorer.results, "stage": self.scorer.stage,
                                     "done_objects": self.scorer.done_objects}),
            "wrist_target": self.wrist_target.copy(),
            "finger_target": self.finger_target.copy(),
            "elapsed_steps": self.elapsed_steps,
            "colours": dict(self.colours),
            "rest_z": dict(self.rest_z),
            "np_random": copy.deepcopy(self.np_random.bit_generator.state),
        }
        if not episode:
            del out["episode"]
        return out

    def state_args(self) -> dict[str, Any]:
        """The constructor arguments a state depends on (``STATE_ARGS``), normalised: ``sensors="all"`` and
        ``("thermal", "acoustic", "mmwave")`` are the same, so are ``image_size=64`` and ``(64, 64)``."""
        return {"task": self.task.name, "sensors": tuple(self.sensors), "image_size": tuple(self.cfg.image_size),
                "shadows": bool(self.cfg.shadows), "subtask": self.task.subtask,
                "n_candidates": self.task.n_candidates, "n_distractors": self.task.n_distractors}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`get_state` result (the state itself is not modified: restore it again at will).
        Works on an env never reset. Refuses, naming them, a state of an env made with other arguments
        (``STATE_ARGS``: task, sensors, image_size, shadows, subtask, n_candidates, n_distractors). The
        wrappers' state (``TimeLimit``'s step count, ...) is not here: ``muse_envs.set_state(env, state)``."""
        if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
            raise ValueError("set_state: not a MuseEnv.get_state() result of this version "
                             f"(version {state.get('version') if isinstance(state, dict) else None!r}, "
                             f"expected {STATE_VERSION})")
        mine = self.state_args()
        differ = {k: (v, mine.get(k)) for k, v in state["args"].items() if v != mine.get(k)}
        if differ:
            said = "; ".join(f"{k}: the state's {a!r}, this env's {b!r}" for k, (a, b) in differ.items())
            raise ValueError(f"set_state: the state is of an env made with other arguments ({said}); make this "
                             f"env with the state's (only render_mode and render_camera may differ)")
        if state["task"] != self.task.name or state["data"].qpos.shape != self.data.qpos.shape:
            raise ValueError(f"set_state: the state is of a {state['task']!r} env with nq="
                             f"{state['data'].qpos.shape[0]}; this env is {self.task.name!r} with nq={self.model.nq}")
        self._restore_core(state)
        if self.tools is not None and state["tools"] is not None:
            self.tools.set_state(state["tools"])

    def _restore_core(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`_core_state` saved (checked by the caller)."""
        m = self.model
        for f, v in state["model"].items():
            getattr(m, f)[:] = v
        mujoco.mj_copyData(self.data, m, state["data"])
        for f, v in state["data_scalars"].items():
            setattr(self.data, f, v)
        if "episode" in state:
            self.episode = copy.deepcopy(state["episode"])
        self.scorer = Scorer(self.episode)
        sc = copy.deepcopy(state["scorer"])
        self.scorer.results, self.scorer.stage, self.scorer.done_objects = sc["results"], sc["stage"], \
            sc["done_objects"]
        self.wrist_target = state["wrist_target"].copy()
        self.finger_target = state["finger_target"].copy()
        self.elapsed_steps = int(state["elapsed_steps"])
        self.colours = dict(state["colours"])
        self.rest_z = dict(state["rest_z"])
        self.np_random.bit_generator.state = copy.deepcopy(state["np_random"])

    def __getstate__(self) -> dict[str, Any]:
        """pickle / deepcopy: the constructor arguments and :meth:`get_state` (GL contexts cannot be copied;
        the copy builds its own renderers)."""
        if not _picklable(self._init_args):
            raise TypeError("MuseEnv cannot be pickled: its constructor arguments cannot (a custom Task or "
                            "segmenter?). Clone it with env.unwrapped.get_state() / set_state(state) on an env "
                            "made the same way.")
        return {"init_args": self._init_args,
                "state": None if self.episode is None else self.get_state(),
                "spec": self.spec, "np_random_seed": self._np_random_seed}

    def __setstate__(self, saved: dict[str, Any]) -> None:
        self.__init__(**saved["init_args"])
        self.spec = saved["spec"]
        if saved["state"] is not None:
            self.reset(seed=0)  # an episode to overwrite (and a seeded np_random)
            self.set_state(saved["state"])
            self._np_random_seed = saved["np_random_seed"]

    # --- observations --------------------------------------------------------------------------------
    def render_rgb(self, camera: str = "head_rgb") -> np.ndarray:
        """The head camera frame at the observation size, (H, W, 3) uint8."""
        if self._renderer is None:
            H, W = self.cfg.image_size
            self._renderer = sized_renderer(self.model, H, W)
        self._renderer.update_scene(self.data, camera)
        return self._renderer.render()

    def _obs(self) -> dict:
        obs = {
            "rgb": self.render_rgb(),
            "proprio": self.hand.proprio(self.data),
            "instruction": self.episode.instruction,
        }
        if self.sensors:
            with self._blas_single_thread:  # once for all the sensors (each read would enter it too)
                for s in self.sensors:
                    obs[s] = self.tools.read(s, count=False)
        return obs

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._view_renderer is None:
            self._view_renderer = mujoco.Renderer(self.model, 480, 640)
        self._view_renderer.update_scene(self.data, self.render_camera)
        return self._view_renderer.render()

    def close(self):
        for r in (self._renderer, self._view_renderer):
            if r is not None:
                r.close()
        self._renderer = self._view_renderer = None
        if self.tools is not None:
            self.tools.close()


class _Lookahead:
    """The handle :meth:`MuseEnv.lookahead` yields: ``step(action) -> info`` on the env being looked ahead in."""

    def __init__(self, env: MuseEnv):
        self._env = env

    def step(self, action) -> dict:
        env = self._env
        touching = env._advance_physics(env._check_action(action))
        env._score(touching)
        return env._info()
