"""Unseen tasks (issue 19): recombinations of a modality with targets, containers and phrasings never in
training. Nothing from them enters any training file: every class sets ``split = "unseen"``, which the
tokenizer corpus (``policies.musevla.policy.default_corpus``) and the default collection IDs
(``benchmarks.collect``) skip.

Two per modality, each with its own objects (``muse_envs.objects``, the catalog's tail) and an instruction
form no training task uses:
  thermal   UnseenThermalMug      mugs (glazed ceramic), "steaming" / "chilled" / "neither hot nor cold"
            UnseenThermalThermos  vacuum flasks (painted steel shell: a small skin signal, see objects.py)
  acoustic  UnseenAcousticBag     cloth bags lying flat over phones, the paper's example instruction
            UnseenAcousticNapkin  napkins over kitchen timers whose piezo buzzer beeps (one 3.2 kHz tone)
  mmwave    UnseenRadarShoebox    shoe boxes (28 x 17 x 10 cm, lying wide) holding a tape roll or a trowel, or nothing
            UnseenRadarContents   the cartons holding items never hidden in training (apple, block, sponge)
The scripted expert (``muse_envs.experts.scripted``) plans them by stage kind and object grasp hint, and the
scoring is the shared per-stage :class:`~muse_envs.tasks.base.Scorer`.
"""

from __future__ import annotations

import numpy as np

from muse_envs.objects import CATALOG, TIMER_SIZE
from muse_envs.tasks.base import Episode, HiddenState, Placement, SoundSource, Stage, Task
from muse_envs.tasks.families import (N_MAX, AcousticSearch, RadarBoxOpen, ThermalPickPlace, _distractor_slots,
                                      _place_distractors)
from muse_envs.tasks.layout import sample_basket, sample_positions

# Every noun and synonym of the objects only the unseen tasks use; the procedural variety catalog excludes
# exactly these, so no variant shares a name with an unseen-task object.
UNSEEN_NOUNS: tuple[str, ...] = (
    "mug", "mugs", "coffee mug", "coffee mugs", "thermos", "thermoses", "flask", "flasks", "vacuum flask",
    "vacuum flasks", "cloth bag", "cloth bags", "bag", "bags", "pouch", "pouches", "tote", "totes", "tote bag",
    "tote bags", "canvas bag", "canvas bags", "napkin", "napkins", "serviette", "serviettes", "cloth napkin",
    "cloth napkins", "kitchen timer", "kitchen timers", "timer", "timers", "egg timer", "egg timers",
    "digital timer", "digital timers", "shoe box", "shoe boxes", "shoebox", "shoeboxes",
)


class _UnseenThermal(ThermalPickPlace):
    """Thermal pick-and-place of ``drink`` (a catalog drink no training task uses), the temperature class
    stated by the ``words`` of each sub-task's instruction."""

    split = "unseen"
    drink = ""
    instructions: dict[str, str] = {}
    subtasks = ("hot", "cold", "room")

    def slots(self) -> dict[str, str]:
        s = {f"{self.drink}_{i}": self.drink for i in range(N_MAX)}
        s.update(_distractor_slots())
        return s

    def sample(self, rng: np.random.Generator) -> Episode:
        # The training family's sampler on "<class>_<drink>" (its sub-task names), then this task's words.
        tclass = self._pick_subtask(rng)
        self._episode_subtask, saved = f"{tclass}_{self.drink}", self._episode_subtask
        try:
            ep = super().sample(rng)
        finally:
            self._episode_subtask = saved
        ep.task, ep.subtask, ep.instruction = self.name, tclass, self.instructions[tclass]
        return ep

    def _pick_subtask(self, rng: np.random.Generator) -> str:
        sub = self._episode_subtask if self._episode_subtask is not None else self.subtask
        if sub is not None and "_" in sub:  # the family's own "<class>_<drink>" during super().sample
            return sub
        return sub if sub is not None else str(rng.choice(self.subtasks))


class UnseenThermalMug(_UnseenThermal):
    """Put the mug of the stated temperature (steaming / chilled / neither) into the basket."""

    name = "UnseenThermalMug"
    drink = "mug"
    instructions = {"hot": "Put the steaming mug in the basket.",
                    "cold": "Put the chilled mug in the basket.",
                    "room": "Put the mug that is neither hot nor cold in the basket."}


class UnseenThermalThermos(_UnseenThermal):
    """Move the vacuum flask holding a drink of the stated temperature to the basket."""

    name = "UnseenThermalThermos"
    drink = "thermos"
    instructions = {"hot": "Move the thermos whose drink is steaming to the basket.",
                    "cold": "Move the thermos whose drink is iced to the basket.",
                    "room": "Move the thermos whose drink is at room temperature to the basket."}


class _UnseenAcoustic(AcousticSearch):
    """Acoustic search: ``cover`` (a covering no training task uses) over each of 2-3 ``source`` objects,
    one of which sounds; pick up the covering over it and place it into the basket."""

    split = "unseen"
    cover = ""  # catalog name of the covering
    cover_prefix = ""  # its instance names
    source = ""  # catalog name of the sound sources
    source_prefix = ""
    cover_z = 0.0  # the covering's resting height: the top of what it lies on
    instruction = ""

    def slots(self) -> dict[str, str]:
        s = {f"{self.cover_prefix}_{i}": self.cover for i in range(N_MAX)}
        s.update({f"{self.source_prefix}_{i}": self.source for i in range(N_MAX)})
        s.update(_distractor_slots())
        return s

    def sound(self, rng: np.random.Generator, instance: str) -> SoundSource:
        raise NotImplementedError

    def sample(self, rng: np.random.Generator) -> Episode:
        n = self._count(rng)
        r = 0.5 * CATALOG[self.cover].size[0] * 0.9
        # Candidates >= 22 cm apart, as AcousticSearch: the 6+1 array's lobe is wide.
        pts = sample_positions(rng, [0.07] * n, min_gap=0.04, min_centre=[0.22] * n, x_range=(-0.26, 0.26),
                               y_range=(0.02, 0.27))
        sounding = int(rng.integers(n))
        placements: dict[str, Placement] = {}
        hidden = HiddenState(room_temp_c=float(rng.uniform(20.0, 25.0)))
        covers = []
        for i, p in enumerate(pts):
            yaw = float(rng.uniform(-0.5, 0.5))  # long axis roughly across the view
            src, cov = f"{self.source_prefix}_{i}", f"{self.cover_prefix}_{i}"
            placements[src] = Placement((float(p[0]), float(p[1]), 0.0), yaw)
            placements[cov] = Placement((float(p[0]), float(p[1]), self.cover_z), yaw)
            hidden.covering_over[cov] = src
            covers.append(cov)
        hidden.sound_sources.append(self.sound(rng, f"{self.source_prefix}_{sounding}"))
        dp, dnames = _place_distractors(rng, self, list(pts), [r] * n)
        placements.update(dp)
        for inst in placements:
            hidden.temperature_c[inst] = hidden.room_temp_c
        return Episode(self.name, self.cover_prefix, self.instruction, placements,
                       [Stage("pick_place", "acoustic", covers, [covers[sounding]])], hidden,
                       distractors=dnames, basket_xy=sample_basket(rng))


class UnseenAcousticBag(_UnseenAcoustic):
    """The paper's example: a flat cloth bag over each phone; pick up the one over the ringing phone."""

    name = "UnseenAcousticBag"
    subtasks = ("bag",)
    cover, cover_prefix, source, source_prefix = "cloth bag", "bag", "phone", "phone"
    cover_z = 0.0085  # the phone's 8 mm top, as AcousticSearch's coverings
    instruction = "Pick up the cloth bag with the ringing item inside and place it into the basket."

    def sound(self, rng: np.random.Generator, instance: str) -> SoundSource:
        period = float(rng.uniform(3.0, 5.0))  # as AcousticSearch's ringtone (spec: pulsed every 3-5 s)
        return SoundSource(instance, period_s=period, on_s=min(2.0, period - 1.0),
                           level_db=float(rng.uniform(76.0, 84.0)))


class UnseenAcousticNapkin(_UnseenAcoustic):
    """A folded napkin over each kitchen timer; one timer's alarm beeps: lift the napkin hiding it."""

    name = "UnseenAcousticNapkin"
    subtasks = ("napkin",)
    cover, cover_prefix, source, source_prefix = "napkin", "napkin", "kitchen timer", "timer"
    cover_z = TIMER_SIZE[2] + 0.0005
    instruction = "Lift the napkin that hides the beeping timer and drop it in the basket."

    def sound(self, rng: np.random.Generator, instance: str) -> SoundSource:
        # A kitchen timer's alarm: buzzer datasheets quote 80-90 dB SPL at 10 cm, i.e. 60-70 dB at 1 m; it
        # beeps in bursts, about half of each ~1 s cycle on.
        period = float(rng.uniform(0.8, 1.2))
        return SoundSource(instance, kind="beep", period_s=period, on_s=0.5 * period,
                           level_db=float(rng.uniform(60.0, 70.0)))


class UnseenRadarShoebox(RadarBoxOpen):
    """Open the shoe box that holds something (or the one that holds nothing) among 2-3 closed shoe boxes.
    A standing can (12.2 cm) does not fit a 10 cm shoe box: the hidden items are the tape roll and the
    trowel."""

    name = "UnseenRadarShoebox"
    split = "unseen"
    box_object, box_prefix = "shoe box", "shoebox"
    # Lying wide (objects.SHOEBOX_OUTER): 17 cm deep, 10 cm high. Its tab (3.4 cm lower than the carton's)
    # is hooked below the basket's rim, so the hand's approach, 5 cm in front of the tab, must clear the
    # basket's back wall (y = +0.007 m) instead of passing over it: tab middle at centre - 0.1 m >= 0.08 m. At
    # centre y 0.12-0.16 the fingers met basket_back / basket_right in every failure looked at (26/40
    # opened). The lid's arc (0.2 m about a hinge at centre + 0.085) still ends inside the wrist's reach
    # (y <= 0.40). Centres 31 cm apart (28 cm boxes, 3 cm gaps for the fingers): three span x +-0.45 m.
    box_row_y = (0.18, 0.22)
    box_pitch = 0.31
    box_long_axis = "x"
    items = ("tape", "shovel")
    instructions = {"occupied": "Open the shoe box that has something inside.",
                    "empty": "Open the shoe box that has nothing inside."}

    def slots(self) -> dict[str, str]:
        s = {f"{self.box_prefix}_{i}": self.box_object for i in range(N_MAX)}
        s.update({f"{it}_h{i}": it for it in self.items for i in range(N_MAX)})
        return s

    def sample(self, rng: np.random.Generator) -> Episode:
        sub = self._pick_subtask(rng)
        n = self._count(rng)
        special = int(rng.integers(n))
        occupied = [special] if sub == "occupied" else [i for i in range(n) if i != special]
        items = [str(rng.choice(self.items)) for _ in occupied]
        placements, hidden, boxes = self._boxes(rng, n, occupied, items)
        for inst in placements:
            hidden.temperature_c[inst] = hidden.room_temp_c
        return Episode(self.name, sub, self.instructions[sub], placements,
                       [Stage("open_box", "mmwave", boxes, [boxes[special]])], hidden, basket_xy=sample_basket(rng))


class UnseenRadarContents(UnseenRadarShoebox):
    """The training cartons, holding items no training task hides (apple, toy block, sponge), asked for with
    new words."""

    name = "UnseenRadarContents"
    box_object, box_prefix = "box", "box"
    box_row_y, box_pitch, box_long_axis = RadarBoxOpen.box_row_y, RadarBoxOpen.box_pitch, RadarBoxOpen.box_long_axis
    items = ("apple", "block", "sponge")
    instructions = {"occupied": "Lift the lid of the box that is not empty.",
                    "empty": "Lift the lid of the box with nothing in it."}


UNSEEN_TASKS: dict = {t.name: t for t in (UnseenThermalMug, UnseenThermalThermos, UnseenAcousticBag,
                                          UnseenAcousticNapkin, UnseenRadarShoebox, UnseenRadarContents)}
