"""Text-prompted segmentation and the paper's grounded sensor image.

The paper (method, "Sensor data representation") builds a grounded sensor image from the RGB frame o, an
aligned sensor heatmap s (colorized) and a binary mask M of the described target from a text-prompted
segmenter (SAM3 on the real robot)::

    M = f_seg(o, l_d),     m = M * s + (1 - M) * o

- :class:`Segmenter`: the protocol a segmenter satisfies, ``(rgb (H, W, 3) uint8, text) -> (H, W) bool``,
  so a real model (SAM3 or any other) can be plugged into :class:`muse_envs.sensors.tools.SensorTools`.
- :class:`SimSegmenter`: the simulator's stand-in. It grounds the description in the object catalog (names,
  synonyms, categories, colours; ``muse_envs.objects``) over the episode's placed instances, and returns
  the union of those objects' visible pixels from MuJoCo's segmentation render of the head camera. Words
  about what only a sensor can tell (hot, cold, ringing, occupied, ...) are ignored, as a segmenter cannot
  see them. Optional :class:`SegNoise` (erosion, dilation, missed objects) models a worse segmenter.
- :func:`grounded_image`: the composition above.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np
from scipy import ndimage

from muse_envs.objects import CATALOG, COLOURS
from muse_envs.rendering import sized_renderer

# Words that describe what only a non-RGB sensor reveals, articles and fillers: a segmenter ignores them.
SENSING_WORDS = frozenset("""
hot cold warm cool chilled heated room temperature room-temperature lukewarm ringing loud quiet silent
ring rings sounding beeping buzzing vibrating occupied empty full filled heavy light hidden
""".split())
FILLER_WORDS = frozenset("""
the a an all any every each one ones that this these those of some two three both and or please
object objects thing things item items
""".split())
# A relation word starts a clause about ANOTHER object ("the towel covering the phone", "the can in the
# box"): nouns after it are context, not the target. "covering" is a relation only after a noun (it is
# also a noun: "the coverings").
RELATION_WORDS = frozenset("on in inside under beneath below above over near next by with from covering "
                           "behind beside containing holding that which".split())
CATEGORY_WORDS = {"drink": "drink", "drinks": "drink", "covering": "covering", "coverings": "covering",
                  "box": "box", "boxes": "box", "phone": "phone", "phones": "phone"}


@runtime_checkable
class Segmenter(Protocol):
    """A text-prompted segmenter: ``(rgb (H, W, 3) uint8, text) -> (H, W) bool`` mask of the described
    objects (SAM3 on the real robot; :class:`SimSegmenter` in simulation)."""

    def __call__(self, rgb: np.ndarray, text: str) -> np.ndarray: ...


@dataclass(frozen=True)
class SegNoise:
    """Segmenter quality knobs (defaults: a perfect segmenter).

    ``erode_px`` / ``dilate_px``: the mask is eroded, then dilated, by this many pixels (a 3 x 3 cross per
    pixel) at the observation size: under- and over-segmentation. ``miss_prob``: each matched object is
    left out of the mask with this probability (a missed detection), drawn from the segmenter's rng.
    """

    erode_px: int = 0
    dilate_px: int = 0
    miss_prob: float = 0.0

    def __post_init__(self) -> None:
        if self.erode_px < 0 or self.dilate_px < 0:
            raise ValueError(f"SegNoise erode_px/dilate_px must be >= 0, got {self.erode_px}, {self.dilate_px}")
        if not 0.0 <= self.miss_prob <= 1.0:
            raise ValueError(f"SegNoise.miss_prob must be in [0, 1], got {self.miss_prob!r}")


@dataclass(frozen=True)
class Grounding:
    """What a description was understood as: nouns (catalog names), colours, instance names."""

    nouns: tuple[str, ...]
    colours: tuple[str, ...]
    instances: tuple[str, ...]  # explicit instance names given in the text (e.g. "can_0")

    def describe(self) -> str:
        parts = []
        if self.nouns:
            parts.append(f"objects {list(self.nouns)}")
        if self.colours:
            parts.append(f"colours {list(self.colours)}")
        if self.instances:
            parts.append(f"instances {list(self.instances)}")
        return ", ".join(parts) if parts else "nothing"


def _tokens(text: str) -> list[str]:
    return re.findall(r"[a-z0-9_\-]+", text.lower())


def _vocabulary(specs) -> dict[tuple[str, ...], set[str]]:
    """Phrase (as a token tuple) -> catalog names it can refer to, with simple plurals (built once per spec
    set: the specs are frozen, so equal sets share one vocabulary; do not edit the returned dict)."""
    return _vocabulary_of(tuple(specs))


@lru_cache(maxsize=256)
def _vocabulary_of(specs: tuple) -> dict[tuple[str, ...], set[str]]:
    vocab: dict[tuple[str, ...], set[str]] = {}
    for spec in specs:
        for w in spec.words:
            toks = tuple(_tokens(w))
            forms = {toks}
            last = toks[-1]
            if not last.endswith("s"):
                forms.add(toks[:-1] + (last + "s",))
                forms.add(toks[:-1] + (last + "es",))
            for f in forms:
                vocab.setdefault(f, set()).add(spec.name)
    for word, cat in CATEGORY_WORDS.items():
        for spec in specs:
            if spec.category == cat:
                vocab.setdefault((word,), set()).add(spec.name)
    return vocab


def parse_description(text: str, specs, instance_names=()) -> Grounding:
    """Ground ``text`` in the catalog ``specs``: longest-phrase noun matches, colour words and instance
    names up to the first relation word that follows a noun; sensing words and fillers are ignored."""
    toks = _tokens(text)
    vocab = _vocabulary(specs)
    max_len = max(len(k) for k in vocab)
    inst_set = set(instance_names)
    nouns: list[str] = []
    colours: list[str] = []
    insts: list[str] = []
    i = 0
    while i < len(toks):
        t = toks[i]
        if (nouns or insts) and t in RELATION_WORDS:
            break  # the rest describes another object
        if t in inst_set:
            insts.append(t)
            i += 1
            continue
        for n in range(min(max_len, len(toks) - i), 0, -1):
            phrase = tuple(toks[i:i + n])
            if phrase in vocab:
                nouns.extend(sorted(vocab[phrase] - set(nouns)))
                i += n
                break
        else:
            if t in COLOURS and t not in colours:
                colours.append(t)
            i += 1
    return Grounding(tuple(dict.fromkeys(nouns)), tuple(colours), tuple(insts))


def grounded_image(rgb: np.ndarray, mask: np.ndarray, colored_heatmap: np.ndarray) -> np.ndarray:
    """m = M * s + (1 - M) * o: the colorized heatmap inside the mask, the RGB frame elsewhere.

    ``rgb`` (H, W, 3) uint8, ``mask`` (H, W) bool, ``colored_heatmap`` (H, W, 3) uint8 -> (H, W, 3) uint8.
    """
    rgb = np.asarray(rgb)
    mask = np.asarray(mask, dtype=bool)
    s = np.asarray(colored_heatmap)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or s.shape != rgb.shape or mask.shape != rgb.shape[:2]:
        raise ValueError(f"grounded_image: rgb {rgb.shape}, colored_heatmap {s.shape} must both be (H, W, 3) "
                         f"and mask {mask.shape} (H, W)")
    return np.where(mask[..., None], s, rgb).astype(np.uint8)


def _called(spec) -> str:
    """What an error message calls an object: its catalog name; a procedural variant (its key says nothing)
    by its noun."""
    return spec.synonyms[0] if spec.category == "variant" else spec.name


def instance_segmenter(env) -> SimSegmenter:
    """A :class:`SimSegmenter` over the unwrapped ``env`` whose ``mask_of`` gives noise-free instance masks:
    the env's own segmenter when it is one (its render cache shared), else a fresh one."""
    seg = env.tools.segmenter
    return seg if isinstance(seg, SimSegmenter) else SimSegmenter(env)


def mask_centroid(mask: np.ndarray) -> np.ndarray:
    """(x, y) float32 mean pixel (column, row) of a mask; NaN if empty."""
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return np.array([np.nan, np.nan], dtype=np.float32)
    return np.array([xs.mean(), ys.mean()], dtype=np.float32)


FIXTURES = ("basket",)
"""Scene bodies that are no task object but that :class:`SimSegmenter` also segments by name (the body's name is
the prompt's noun). Their pixels are part of no object's mask."""


class SimSegmenter:
    """The simulator's text-prompted segmenter over ``env``'s head camera.

    ``__call__(rgb, text)`` follows :class:`Segmenter`; ``rgb`` is only checked for its size (the masks come
    from the simulator's segmentation render of the current state at the observation size, which is
    what a perfect segmenter would return for that frame). Noise draws use ``rng`` (reseeded by
    ``SensorTools.reset`` from the env's ``np_random``).
    """

    def __init__(self, env, noise: SegNoise | None = None, camera: str = "head_rgb",
                 rng: np.random.Generator | None = None) -> None:
        self.env = env
        self.noise = noise or SegNoise()
        self.camera = camera
        self.rng = rng or np.random.default_rng(0)
        self._renderer: mujoco.Renderer | None = None
        self.renders = 0  # segmentation renders done (for tests of laziness)
        # geom id -> index into the instance list (-1: not an object), for a vectorised lookup
        names = list(env.scene.slots)
        self._inst_names = names
        index = {n: k for k, n in enumerate(names)}
        self._geom_inst = np.array([index.get(str(n), -1) for n in env.scene.geom_instance], dtype=np.int64)
        # the fixtures it also finds: instance names past the objects', each owning its body's geoms (the
        # basket: where a pick-and-place stage puts its object; a real text-prompted segmenter finds it too)
        model = env.model
        for k, fix in enumerate(FIXTURES):
            body = model.body(fix).id
            self._geom_inst[model.geom_bodyid == body] = len(names) + k
        self._inst_names = [*names, *FIXTURES]
        self._cache_key: tuple | None = None
        self._cache_ids: np.ndarray | None = None
        self._specs = tuple(dict.fromkeys([*CATALOG.values(), *env.scene.slots.values()]))

    # -- grounding --------------------------------------------------------------------------------
    def ground(self, text: str) -> list[str]:
        """Placed instances the description refers to (sorted); ValueError if it names none."""
        if not isinstance(text, str) or not _tokens(text):
            raise ValueError(f"segment: empty description {text!r}; describe the target, e.g. 'the red towel'")
        env = self.env
        words = set(_tokens(text))
        fixtures = [f for f in FIXTURES if f in words or f + "s" in words]
        if fixtures:  # a fixture is named ("the basket"): it alone, whatever else the text says
            return fixtures
        active = list(env.episode.placements)
        # The whole catalog's vocabulary and the env's own objects' (procedural variants), so "the towel" in
        # a scene without towels reads as understood (and unmatched), not as gibberish.
        g = parse_description(text, self._specs, env.scene.slots)
        if not (g.nouns or g.colours or g.instances):
            raise ValueError(f"segment: could not ground {text!r}: no object name, synonym, colour or instance "
                             f"name understood (ignored sensing words and fillers); objects here: "
                             f"{sorted({_called(env.scene.slots[n]) for n in active})}")
        out = []
        for inst in active:
            spec = env.scene.slots[inst]
            if g.instances and inst not in g.instances:
                continue
            if g.nouns and spec.name not in g.nouns:
                continue
            if g.colours and env.colours.get(inst) not in g.colours:
                continue
            out.append(inst)
        if not out:
            here = sorted(f"{env.colours.get(n, '')} {_called(env.scene.slots[n])}".strip() for n in active)
            raise ValueError(f"segment: {text!r} understood as {g.describe()}, which matches no object in this "
                             f"scene; objects here: {here}")
        return sorted(out)

    # -- masks ------------------------------------------------------------------------------------
    def _instance_ids(self) -> np.ndarray:
        """(H, W) int64 instance index per pixel (-1 background), rendered once per sim state."""
        env = self.env
        key = (id(env.episode), env.elapsed_steps, float(env.data.time))
        if self._cache_key == key and self._cache_ids is not None:
            return self._cache_ids
        if self._renderer is None:
            h, w = env.cfg.image_size
            self._renderer = sized_renderer(env.model, h, w)
            self._renderer.enable_segmentation_rendering()
        self._renderer.update_scene(env.data, self.camera)
        seg = self._renderer.render()  # (H, W, 2) int32: object id, object type
        self.renders += 1
        geom = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)
        ids = np.where(geom >= 0, self._geom_inst[np.clip(geom, 0, None)], -1)
        self._cache_key, self._cache_ids = key, ids
        return ids

    def forget(self) -> None:
        """Drop the cached render (after the env's state was replaced: MuseEnv.set_state)."""
        self._cache_key, self._cache_ids = None, None

    def mask_of(self, instances) -> np.ndarray:
        """(H, W) bool: the visible pixels of the given instance names (no noise)."""
        ids = self._instance_ids()
        idx = [self._inst_names.index(n) for n in instances]
        return np.isin(ids, idx)

    def instances(self, rgb: np.ndarray | None, text: str) -> np.ndarray:
        """(K, H, W) bool: one mask per described object detected, as a concept-prompted instance segmenter
        (SAM3) returns them; the same noise as ``__call__``, applied to each object's mask (a missed object has
        none). Their union is ``__call__``'s mask (with ``erode_px`` > 0 it may differ where two objects touch:
        each is eroded on its own). Objects touching in the image stay apart here, not in the union."""
        insts = self._detected(rgb, text)
        nz = self.noise
        out = np.zeros((len(insts), *self.env.cfg.image_size), bool)
        for k, n in enumerate(insts):
            m = self.mask_of([n])
            if nz.erode_px:
                m = ndimage.binary_erosion(m, iterations=nz.erode_px)
            if nz.dilate_px:
                m = ndimage.binary_dilation(m, iterations=nz.dilate_px)
            out[k] = m
        return out

    def _detected(self, rgb: np.ndarray | None, text: str) -> list[str]:
        """The described instances the segmenter detects this call (each missed with SegNoise.miss_prob)."""
        h, w = self.env.cfg.image_size
        if rgb is not None and np.shape(rgb)[:2] != (h, w):
            raise ValueError(f"SimSegmenter: rgb has shape {np.shape(rgb)}, the env's frames are ({h}, {w}, 3)")
        insts = self.ground(text)
        if self.noise.miss_prob > 0:
            insts = [n for n in insts if self.rng.random() >= self.noise.miss_prob]
        return insts

    def __call__(self, rgb: np.ndarray | None, text: str) -> np.ndarray:
        nz = self.noise
        mask = self.mask_of(self._detected(rgb, text))
        if nz.erode_px:
            mask = ndimage.binary_erosion(mask, iterations=nz.erode_px)
        if nz.dilate_px:
            mask = ndimage.binary_dilation(mask, iterations=nz.dilate_px)
        return mask

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
