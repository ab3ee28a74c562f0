"""Unseen tasks (issue 19): recombinations of a modality with targets, containers and phrasings never in
training. Nothing from them enters any training file."""

from __future__ import annotations

UNSEEN_TASKS: dict = {}
