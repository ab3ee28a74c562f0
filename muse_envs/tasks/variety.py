"""PickPlace over procedural object variants: the RGB-only source episodes for data synthesis (issue 19)."""

from __future__ import annotations

VARIETY_TASKS: dict = {}
