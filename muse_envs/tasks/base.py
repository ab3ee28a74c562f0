"""Task hooks, episode description, hidden physical state, and the paper's scoring.

A task is a short list of hooks (ManiSkill/dm_control style):
  ``slots()``            the objects its scenes may contain (instance -> catalog name), fixed per env;
  ``sample(rng)``        an :class:`Episode`: placements, instruction, stages, candidates, targets and the
                         hidden physical state the sensors read (temperatures, sound sources, box contents);
scoring is separate from reward and shared by all tasks (:class:`Scorer`), following DESIGN.md:
  - sensing success: the first object the hand commits to (lifts, or whose lid it opens) is a target;
  - manipulation success: the manipulation is completed on the object it committed to;
  - task success: every stage sensed right and manipulated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

# Scoring thresholds (metres / radians), documented once here.
# The lift commit (``hand_lifts``): an object is committed to when the hand touches it (a contact between a
# hand geom and any geom of the object) while the LOWEST POINT of its rigid part is LIFT_COMMIT_DZ above
# where that lowest point rested after the reset settle. Rigid part: the collision geoms of the object's
# free-jointed root body (``lowest_z``, exact for boxes, cylinders, capsules, spheres, ellipsoids and
# meshes): the whole of a can, bottle, tape roll, trowel, block, sponge, apple, phone; a box's five walls
# (its hinged lid commits by angle, LID_COMMIT_ANGLE); a covering's folded centre, the part the hand
# pinches. Coverings are multi-body, not flexible: the centre is rigid, its flaps and sleeves are plates on
# their own hinges (objects._add_flap) that drape to the table at rest, trail the centre when it is lifted
# (1.4 cm below it on a towel held up) and can be flipped up alone, which is not lifting the covering.
# Why the lowest point, not the body origin: a can or bottle pushed over has its origin (at its base
# centre) 3.3 cm higher lying than standing, which passed the old origin test (3 of 8 Thermal "commits" of
# a shipped policy were topples); lying, tipping or sliding, its lowest point stays on the table. Only a
# lift takes it off its support: a topple is never a commitment.
LIFT_COMMIT_DZ = 0.03
LID_COMMIT_ANGLE = 0.25  # a lid raised ~15 deg counts as the hand committing to that box
LID_OPEN_ANGLE = 1.2  # ~70 deg: the lid is open (the contents are reachable from above)


def lowest_z(model, data, geoms) -> float:
    """World height (m) of the lowest point of ``geoms`` (ids of MuJoCo geoms) at ``data``'s geom poses:
    exact for boxes, cylinders, capsules, spheres, ellipsoids and meshes (their vertices: a mesh collides
    as its convex hull); any other type (planes, height fields: no object has one) by its bounding sphere."""
    import mujoco

    T = mujoco.mjtGeom
    low = np.inf
    for g in np.asarray(geoms, dtype=int):
        R = data.geom_xmat[g].reshape(3, 3)
        z, sz, t = float(data.geom_xpos[g][2]), model.geom_size[g], int(model.geom_type[g])
        rz = R[2]  # world z component of the geom's local x, y, z axes
        if t == T.mjGEOM_BOX:
            z -= float(np.abs(rz) @ sz)
        elif t == T.mjGEOM_CYLINDER:  # half-height along local z; the rim's lowest point
            z -= abs(rz[2]) * sz[1] + sz[0] * float(np.hypot(rz[0], rz[1]))
        elif t == T.mjGEOM_CAPSULE:
            z -= abs(rz[2]) * sz[1] + sz[0]
        elif t == T.mjGEOM_SPHERE:
            z -= sz[0]
        elif t == T.mjGEOM_ELLIPSOID:
            z -= float(np.sqrt(np.sum((rz * sz) ** 2)))
        elif t == T.mjGEOM_MESH:
            a, n = model.mesh_vertadr[model.geom_dataid[g]], model.mesh_vertnum[model.geom_dataid[g]]
            z += float(np.min(model.mesh_vert[a:a + n] @ rz))
        else:
            z -= model.geom_rbound[g]
        low = min(low, z)
    return float(low)


def hand_lifts(touching: bool, low_z: float, rest_low_z: float) -> bool:
    """The lift commit rule (see LIFT_COMMIT_DZ): the hand touches the object and the lowest point of its
    rigid part is more than LIFT_COMMIT_DZ above that lowest point at rest."""
    return bool(touching) and low_z > rest_low_z + LIFT_COMMIT_DZ


@dataclass
class SoundSource:
    """A sound source in the scene: a ringing phone (or a distractor source) bound to a body."""

    instance: str
    kind: str = "ringtone"  # the acoustic renderer turns this into a spectrum
    level_db: float = 80.0  # dB SPL at 1 m while ringing
    period_s: float = 4.0  # pulsed every 3-5 s (spec)
    on_s: float = 2.0
    start_s: float = 0.0  # the call arrives when the episode starts


@dataclass
class HiddenState:
    """What the non-visual sensors measure and RGB cannot show."""

    room_temp_c: float = 22.0
    temperature_c: dict[str, float] = field(default_factory=dict)  # instance -> surface temperature
    liquid_temp_c: dict[str, float] = field(default_factory=dict)  # drinks: liquid temperature
    sound_sources: list[SoundSource] = field(default_factory=list)
    covering_over: dict[str, str] = field(default_factory=dict)  # covering instance -> covered instance
    box_contents: dict[str, list[str]] = field(default_factory=dict)  # box instance -> items inside
    temperature_class: dict[str, str] = field(default_factory=dict)  # drinks: "hot" / "cold" / "room"


@dataclass
class Placement:
    pos: tuple[float, float, float]
    yaw: float = 0.0


@dataclass
class Stage:
    """One sensing + manipulation step of an instruction."""

    name: str  # "pick_place" or "open_box"
    modality: str  # "thermal", "acoustic", "mmwave" or "rgb"
    candidates: list[str]  # instances the target is chosen among
    targets: list[str]  # instances that satisfy this stage


@dataclass
class Episode:
    task: str
    subtask: str
    instruction: str
    placements: dict[str, Placement]
    stages: list[Stage]
    hidden: HiddenState
    distractors: list[str] = field(default_factory=list)
    basket_xy: tuple[float, float] = (0.0, -0.15)

    @property
    def active(self) -> list[str]:
        return list(self.placements)


@dataclass
class StageResult:
    name: str
    modality: str
    committed: str | None = None
    sensing: bool = False
    manipulation: bool = False

    def as_dict(self) -> dict:
        return {"name": self.name, "modality": self.modality, "committed": self.committed,
                "sensing_success": self.sensing, "manipulation_success": self.manipulation}


class Scorer:
    """Tracks commitments and completions stage by stage from the physical state after each step."""

    def __init__(self, episode: Episode):
        self.episode = episode
        self.results = [StageResult(s.name, s.modality) for s in episode.stages]
        self.stage = 0
        self.done_objects: set[str] = set()  # objects already handled in earlier stages

    @property
    def finished(self) -> bool:
        return self.stage >= len(self.results)

    def update(self, lifted: set[str], lid_angle: dict[str, float], in_basket: set[str]) -> None:
        """Advance the scoring with this step's observations of the world.

        lifted: instances the hand lifts now (``hand_lifts``); lid_angle: box -> lid angle (rad);
        in_basket: instances resting in the basket, released.
        """
        while not self.finished:
            stage = self.episode.stages[self.stage]
            res = self.results[self.stage]
            if res.committed is None:
                events = [b for b, a in lid_angle.items() if a > LID_COMMIT_ANGLE and b not in self.done_objects]
                events += [o for o in sorted(lifted) if o not in self.done_objects]
                if not events:
                    return
                # Prefer an event of this stage's own kind when two happen in the same step.
                own = [e for e in events if (e in lid_angle) == (stage.name == "open_box")]
                res.committed = (own or events)[0]
                res.sensing = res.committed in stage.targets
            obj = res.committed
            if obj in lid_angle:
                complete = lid_angle[obj] >= LID_OPEN_ANGLE
            else:
                complete = obj in in_basket
            # A lid opened in a pick stage (or an object lifted in an open stage) completes nothing.
            if complete and ((obj in lid_angle) == (stage.name == "open_box")):
                res.manipulation = True
                self.done_objects.add(obj)
                self.stage += 1
                continue
            if complete:
                # The committed action finished but it was the wrong kind for this stage: the stage failed.
                self.done_objects.add(obj)
                self.stage += 1
                continue
            return

    @property
    def task_success(self) -> bool:
        return all(r.sensing and r.manipulation for r in self.results)

    def info(self) -> dict:
        sensing = all(r.sensing for r in self.results)
        manip = all(r.manipulation for r in self.results)
        task = all(r.sensing and r.manipulation for r in self.results)
        return {
            "sensing_success": bool(sensing),
            "manipulation_success": bool(manip),
            "task_success": bool(task),
            "score": 0.5 * float(sensing) + 0.5 * float(manip),
            "stage": min(self.stage, len(self.results) - 1),
            "stage_name": self.episode.stages[min(self.stage, len(self.results) - 1)].name,
            "stage_results": [r.as_dict() for r in self.results],
        }


N_CANDIDATES = (2, 3)  # allowed n_candidates (inclusive range)
N_DISTRACTORS = (0, 2)  # allowed n_distractors (inclusive range)


def _check_count(task: str, arg: str, value: object, bounds: tuple[int, int]) -> int | None:
    """``value`` if it is None or an int within ``bounds``; else a ValueError naming ``arg`` and the range."""
    if value is None:
        return None
    lo, hi = bounds
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ValueError(f"{task}: {arg}={value!r} is not allowed; give an int {lo}..{hi} "
                         "(or None: sampled per episode)")
    return int(value)


class Task:
    """Base class. Subclasses set the class attributes and implement ``slots`` and ``sample``."""

    name: str = ""
    # "train": a training task; "unseen": held out for the unseen-task study (muse_envs/tasks/unseen.py), never
    # in any training file, tokenizer corpus or default collection.
    split: ClassVar[str] = "train"
    modality: str = "rgb"
    subtasks: tuple[str, ...] = ()
    uses_distractors: bool = False  # whether its scenes take n_distractors extra objects
    # A task's own int kwargs beyond subtask / n_candidates / n_distractors: name -> allowed (lo, hi), for the
    # docs' ID table (muse_envs/docs.py) and the task's own check.
    int_kwarg_ranges: ClassVar[dict[str, tuple[int, int]]] = {}
    _episode_subtask: str | None = None  # set by sample_subtask() for the one sample() it makes

    def __init__(self, subtask: str | None = None, n_candidates: int | None = None,
                 n_distractors: int | None = None):
        if subtask is not None and subtask not in self.subtasks:
            raise ValueError(f"{self.name}: subtask={subtask!r} is not allowed; choose one of {self.subtasks} "
                             "(or None: sampled per episode)")
        self.subtask = subtask
        self.n_candidates = _check_count(self.name, "n_candidates", n_candidates, N_CANDIDATES)
        self.n_distractors = _check_count(self.name, "n_distractors", n_distractors, N_DISTRACTORS)
        if n_distractors is not None and not self.uses_distractors:
            raise ValueError(f"{self.name}: n_distractors={n_distractors!r} is not allowed: its scenes have no "
                             "distractors (python -m muse_envs.docs lists the kwargs of every ID)")

    def slots(self) -> dict[str, str]:
        raise NotImplementedError

    def sample(self, rng: np.random.Generator) -> Episode:
        raise NotImplementedError

    # helpers for subclasses -------------------------------------------------------------------------
    def sample_subtask(self, rng: np.random.Generator, subtask: str | None = None) -> Episode:
        """``sample(rng)`` with ``subtask`` for this one episode (None: the constructor's ``subtask``); the
        task's own ``subtask`` is left as it was. ``MuseEnv.reset(options={"subtask": ...})`` calls it. The
        episode is the one a task made with ``subtask=subtask`` samples from the same ``rng``."""
        if subtask is None:
            return self.sample(rng)
        if not isinstance(subtask, str) or subtask not in self.subtasks:
            raise ValueError(f"{self.name}: subtask={subtask!r} is not allowed; choose one of {self.subtasks} "
                             "(or None: the env's own setting)")
        self._episode_subtask = subtask
        try:
            return self.sample(rng)
        finally:
            self._episode_subtask = None

    def _pick_subtask(self, rng: np.random.Generator) -> str:
        sub = self._episode_subtask if self._episode_subtask is not None else self.subtask
        return sub if sub is not None else str(rng.choice(self.subtasks))

    def _count(self, rng: np.random.Generator) -> int:
        return self.n_candidates if self.n_candidates is not None else int(rng.integers(2, 4))

    def _n_distractors(self, rng: np.random.Generator) -> int:
        return self.n_distractors if self.n_distractors is not None else int(rng.integers(0, 3))

    def _pick_place_episode(self, rng: np.random.Generator, subtask: str, names: list[str], radii: list[float],
                            instruction: str) -> Episode:
        """An RGB pick-and-place episode of objects ``names`` (instances ``<name>_0``, the first the target,
        the others its distractors) at random non-overlapping spots and yaws, all at room temperature."""
        from muse_envs.tasks.layout import sample_basket, sample_positions

        pts = sample_positions(rng, radii, min_gap=0.03)
        placements = {f"{o}_0": Placement((float(p[0]), float(p[1]), 0.0), float(rng.uniform(-np.pi, np.pi)))
                      for o, p in zip(names, pts)}
        hidden = HiddenState(room_temp_c=float(rng.uniform(20.0, 25.0)))
        for inst in placements:
            hidden.temperature_c[inst] = hidden.room_temp_c
        insts = list(placements)
        return Episode(self.name, subtask, instruction, placements,
                       [Stage("pick_place", "rgb", insts, [insts[0]])], hidden,
                       distractors=insts[1:], basket_xy=sample_basket(rng))
