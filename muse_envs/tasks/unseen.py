"""Unseen tasks (issue 19): recombinations of a modality with targets, containers and phrasings never in
training. Nothing from them enters any training file."""

from __future__ import annotations

# Every noun and synonym of the objects only the unseen tasks use; the procedural variety catalog excludes
# exactly these, so no variant shares a name with an unseen-task object.
UNSEEN_NOUNS: tuple[str, ...] = (
    "mug", "mugs", "thermos", "thermoses", "flask", "flasks", "vacuum flask", "vacuum flasks",
    "cloth bag", "cloth bags", "bag", "bags", "pouch", "pouches", "tote", "totes",
    "napkin", "napkins", "serviette", "serviettes", "kitchen timer", "kitchen timers", "timer", "timers",
    "shoe box", "shoe boxes", "shoebox", "shoeboxes",
)

UNSEEN_TASKS: dict = {}
