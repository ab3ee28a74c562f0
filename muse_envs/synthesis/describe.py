"""Target descriptions of synthesized episodes: a pluggable generator (the paper prompts a VLM; here a
rule-based default from the catalog's words), following ``policies.labels``' convention:

- a sensing stage names the candidates of the target's kind in the plural, as the segmenter understands
  them ("the spice jars", "the cans", "the towels"): the sensor, not the description, tells which one;
- an RGB stage names the target in the singular, with the spec word the instruction uses when it uses one
  ("the soda can"), else the spec's first word.

Objects are looked up with ``muse_envs.objects.lookup`` (the catalog, then the procedural variants).
"""

from __future__ import annotations

import re
from typing import Protocol, runtime_checkable

from muse_envs.objects import CATALOG, ObjectSpec
from policies.data import DESCRIPTION_LEN
from policies.labels import plural


def lookup(name: str) -> ObjectSpec:
    """The spec of a catalog object or variant (``objects.lookup`` when there, else the catalog)."""
    from muse_envs import objects

    if hasattr(objects, "lookup"):
        return objects.lookup(name)
    try:
        return CATALOG[name]
    except KeyError:
        raise KeyError(f"unknown object {name!r}; known: {sorted(CATALOG)}") from None


@runtime_checkable
class DescriptionGenerator(Protocol):
    """``(spec, modality, instruction) -> description`` (ASCII, at most ``DESCRIPTION_LEN`` bytes);
    ``modality`` "rgb" for an RGB stage, else the sensing stage's modality."""

    def __call__(self, spec: ObjectSpec, modality: str, instruction: str) -> str: ...


def _tokens(text: str) -> list[str]:
    return re.findall(r"[a-z0-9_\-]+", text.lower())


def word_in(instruction: str, spec: ObjectSpec) -> str:
    """The spec word the instruction uses (longest match), else the spec's first word."""
    toks = _tokens(instruction)
    best, best_len = spec.words[0], 0
    for w in spec.words:
        wt = _tokens(w)
        n = len(wt)
        if n > best_len and any(toks[i:i + n] == wt for i in range(len(toks) - n + 1)):
            best, best_len = w, n
    return best


def _fit(candidates: list[str], spec: ObjectSpec) -> str:
    for d in candidates:
        if d.isascii() and len(d.encode()) <= DESCRIPTION_LEN:
            return d
    raise ValueError(f"object {spec.name!r}: no description of at most {DESCRIPTION_LEN} ASCII bytes among "
                     f"{candidates}")


class RuleDescriber:
    """The default generator: the labels convention over the spec's words (shorter words when a long
    one would not fit the 48-byte description field)."""

    def __call__(self, spec: ObjectSpec, modality: str, instruction: str) -> str:
        words = sorted(spec.words, key=len)
        if modality == "rgb":
            return _fit([f"the {word_in(instruction, spec)}"] + [f"the {w}" for w in words], spec)
        return _fit([f"the {plural(spec.words[0])}"] + [f"the {plural(w)}" for w in words], spec)


def target_spec(subtask: str, description: str) -> ObjectSpec:
    """The source episode's target: its ``subtask`` (the target object's name in PickPlace sources), else
    the object whose word the source's RGB description names ("the tape roll")."""
    try:
        return lookup(subtask)
    except KeyError:
        pass
    want = description.lower().removeprefix("the ").strip()
    for spec in CATALOG.values():
        if want in (w.lower() for w in spec.words):
            return spec
    raise KeyError(f"cannot tell the target object: subtask {subtask!r} is no known object and the "
                   f"description {description!r} names none")
