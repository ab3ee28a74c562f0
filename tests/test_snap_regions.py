"""benchmarks.studies.snap_regions: the snap handed the target's own pixel, among union regions and instances."""

from __future__ import annotations

import numpy as np


def test_instances_leave_a_perfect_estimate_in_place_where_touching_coverings_move_it():
    """AcousticSearch's coverings touch in the head camera: the union mask's region holds two or three of them,
    so snapping the target's own centroid moves it; one mask per object leaves it where it is."""
    from benchmarks.studies.snap_regions import measure

    r = measure("MuseEnvs/AcousticSearch-v0", range(100_000, 100_004))
    assert r["n"] == 4
    assert np.all(r["instances"] < 1e-4)
    assert r["union"].max() > 3.0
