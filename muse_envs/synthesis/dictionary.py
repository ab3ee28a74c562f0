"""The sensor dictionary of the data synthesis pipeline (paper Sec. 3.4, "Data synthesis").

Each modality (thermal, acoustic, mmwave) maps to physical *states* (thermal: hot, warm, room, cold;
acoustic: sounding, silent; mmwave: occupied, empty) and each state to the everyday keywords that name it
("steaming", "piping hot", "that is going off", "with nothing inside", ...). The target of a synthesized
instruction is always the candidate in the keyword's state; a clone-shift negative gets a keyword of
another state of the same modality (:func:`wrong_states`).

Colours. Every keyword has a physical value (deg C for thermal; dB relative to the frame's peak for the
relative acoustic / mmWave ranges) and its base colour is what the real sensor's colorizer paints for
that value (``muse_envs.sensors.colormap``: the same LUTs, ranges and rounding), so a synthesized grounded
image looks like a real one:

- thermal, inferno over a fixed 0-60 deg C: hot 55 (the task's 50-60 C hot drinks), warm 40, lukewarm 34,
  tepid 32, room 22 (the tasks' 20-25 C rooms), cool 12, cold 6 (the 4-8 C cold drinks), icy 2, freezing 1.
- acoustic, plasma over [peak - 6 dB, peak]: a sounding target is the frame's peak, the top of the ramp
  (0 dB). A silent candidate sits 3 dB under it, the ramp's middle: the covering next to the ringing one
  reads 1-2 dB under the peak in the real scenes (colormap.py) and farther ones fall off the bottom.
- mmwave, viridis over [peak - 20 dB, peak]: an occupied target is the peak (0 dB); an empty one reads
  6 dB under it, the middle of the real scenes' occupied-minus-empty contrast (2.5-9 dB, colormap.py).

Randomisation (per episode, :func:`sample_colour`): the physical value is drawn uniformly in
``value +- spread`` and coloured through the same LUT, so the colour moves *along the sensor's ramp* (the
real sensor cannot paint an off-ramp colour). Spreads: thermal +-5 C for hot (the 50-60 C task range),
+-4 C warm, +-3 C room (rooms 20-25 C), +-2 C cold (4-8 C); a relative sounding / occupied target 0 to
-1 dB (the target's mask mean sits a little under the frame's peak), silent +-1 dB, empty +-3 dB (the
2.5-9 dB contrast). Relative values are clipped at 0 dB (nothing is above the peak).

``positive``: the state is the presence of the property the sensor reads high (hot, warm, sounding,
occupied); room, cold, silent and empty are its absence. Both polarities are targets ("Open the empty
box"), except acoustic silent: a scene has one sound source, so "the quiet towel" would not single out a
candidate; silent is only a clone-shift colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from muse_envs.sensors.colormap import SENSOR_COLORMAP, colormap_lut, to_index

MODALITIES = ("thermal", "acoustic", "mmwave")


@dataclass(frozen=True)
class State:
    modality: str
    name: str
    positive: bool  # the sensed property is present (reads high on the sensor's ramp)
    target: bool  # may be the target's state in an instruction (False: only a clone-shift colour)


@dataclass(frozen=True)
class Keyword:
    """A physical keyword: its exact surface text and the grammatical slots it fits.

    ``adj``: before the noun ("the hot can"); ``pred``: after "is" ("the can that is at room temperature");
    ``post``: right after the noun ("the can with something inside"). ``value``: deg C (thermal) or dB
    relative to the frame's peak (acoustic, mmwave); ``spread``: the per-episode randomisation half-width.
    """

    text: str
    modality: str
    state: str
    value: float
    spread: float
    adj: bool = True
    pred: bool = True
    post: bool = False

    @property
    def index(self) -> int:
        """The colormap index (0..255) the real colorizer gives :attr:`value`."""
        return value_index(self.modality, self.value)

    @property
    def colour(self) -> tuple[int, int, int]:
        """The base colour (RGB uint8): the sensor's LUT at :attr:`index`."""
        return tuple(int(v) for v in colormap_lut(SENSOR_COLORMAP[self.modality])[self.index])


STATES: dict[str, dict[str, State]] = {
    "thermal": {"hot": State("thermal", "hot", True, True), "warm": State("thermal", "warm", True, True),
                "room": State("thermal", "room", False, True), "cold": State("thermal", "cold", False, True)},
    "acoustic": {"sounding": State("acoustic", "sounding", True, True),
                 "silent": State("acoustic", "silent", False, False)},
    "mmwave": {"occupied": State("mmwave", "occupied", True, True),
               "empty": State("mmwave", "empty", False, True)},
}


def _kw(modality: str, state: str, value: float, spread: float, *texts: str, adj=True, pred=True, post=False):
    return [Keyword(t, modality, state, value, spread, adj, pred, post) for t in texts]


# (modality, state, value, spread): deg C for thermal, dB under the frame's peak for the relative sensors.
KEYWORDS: tuple[Keyword, ...] = tuple(
    # thermal / hot
    _kw("thermal", "hot", 55.0, 5.0, "hot", "heated", "very hot")
    + _kw("thermal", "hot", 58.0, 2.0, "steaming", "piping hot", "scalding", "boiling hot")
    + _kw("thermal", "hot", 52.0, 3.0, "hot to the touch", adj=False, post=True)
    # thermal / warm
    + _kw("thermal", "warm", 40.0, 4.0, "warm", "warmed", "warmed-up")
    + _kw("thermal", "warm", 34.0, 2.0, "lukewarm")
    + _kw("thermal", "warm", 32.0, 2.0, "tepid")
    + _kw("thermal", "warm", 37.0, 2.0, "slightly warm", "body-temperature")
    # thermal / room
    + _kw("thermal", "room", 22.0, 3.0, "room-temperature", "ambient-temperature")
    + _kw("thermal", "room", 22.0, 3.0, "at room temperature", "neither hot nor cold", adj=False, post=True)
    # thermal / cold
    + _kw("thermal", "cold", 6.0, 2.0, "cold", "chilled", "refrigerated", "fridge-cold")
    + _kw("thermal", "cold", 2.0, 2.0, "icy", "ice-cold", "frosty")
    + _kw("thermal", "cold", 1.0, 1.0, "freezing")
    + _kw("thermal", "cold", 12.0, 3.0, "cool")
    # acoustic / sounding (the ramp's top)
    + _kw("acoustic", "sounding", 0.0, 0.5, "ringing", "buzzing", "beeping", "chiming", "vibrating", "noisy")
    + _kw("acoustic", "sounding", 0.0, 0.5, "making a sound", "making noise", "going off", "sounding",
          "playing a sound", adj=False, post=True)
    # acoustic / silent (clone colour only)
    + _kw("acoustic", "silent", -3.0, 1.0, "silent", "quiet")
    + _kw("acoustic", "silent", -3.0, 1.0, "not making a sound", adj=False, post=True)
    # mmwave / occupied
    + _kw("mmwave", "occupied", 0.0, 0.5, "occupied", "full", "loaded", "filled", "packed")
    + _kw("mmwave", "occupied", 0.0, 0.5, "not empty", adj=False)
    + _kw("mmwave", "occupied", 0.0, 0.5, "with something inside", "with something in it", adj=False,
          pred=False, post=True)
    + _kw("mmwave", "occupied", 0.0, 0.5, "holding something", "containing something", adj=False, pred=False, post=True)
    # mmwave / empty
    + _kw("mmwave", "empty", -6.0, 3.0, "empty", "hollow", "unoccupied", "unfilled")
    + _kw("mmwave", "empty", -6.0, 3.0, "with nothing inside", "with nothing in it", adj=False, pred=False,
          post=True)
    + _kw("mmwave", "empty", -6.0, 3.0, "holding nothing", "containing nothing", adj=False, pred=False, post=True)
)
BY_TEXT: dict[str, Keyword] = {k.text: k for k in KEYWORDS}
assert len(BY_TEXT) == len(KEYWORDS), "duplicate keyword text"


def value_index(modality: str, value: float) -> int:
    """The colormap index of a physical value, through the real colorizer (``colormap.to_index``):
    thermal absolute deg C; acoustic / mmwave dB relative to the peak (the peak at 0 dB)."""
    peak = None if modality == "thermal" else 0.0
    return int(to_index(modality, np.full((1, 1), value, np.float32), peak_db=peak)[0, 0])


def keywords(modality: str, state: str | None = None, target_only: bool = False) -> list[Keyword]:
    """The keywords of a modality (and state); ``target_only``: only states a target may have."""
    if modality not in STATES:
        raise ValueError(f"unknown modality {modality!r}; known: {MODALITIES}")
    return [k for k in KEYWORDS if k.modality == modality and (state is None or k.state == state)
            and (not target_only or STATES[modality][k.state].target)]


def wrong_states(keyword: Keyword) -> list[str]:
    """The other states of the keyword's modality (a clone-shift negative's candidates)."""
    return [s for s in STATES[keyword.modality] if s != keyword.state]


def sample_value(rng: np.random.Generator, keyword: Keyword) -> float:
    """A per-episode physical value ``value +- spread`` (relative dB clipped at the peak, 0)."""
    v = float(rng.uniform(keyword.value - keyword.spread, keyword.value + keyword.spread))
    return v if keyword.modality == "thermal" else min(v, 0.0)


def sample_colour(rng: np.random.Generator, keyword: Keyword) -> dict:
    """The episode's colour of ``keyword``: {keyword, value, index, rgb} (see the module docstring)."""
    v = sample_value(rng, keyword)
    i = value_index(keyword.modality, v)
    rgb = colormap_lut(SENSOR_COLORMAP[keyword.modality])[i]
    return {"keyword": keyword.text, "state": keyword.state, "value": round(v, 3), "index": i,
            "rgb": [int(c) for c in rgb]}
