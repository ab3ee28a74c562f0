"""benchmarks.studies.label_target: the share of a plan label's variance the target pixel explains."""

from __future__ import annotations

import numpy as np
import pytest


def test_r2_is_one_for_a_quadratic_and_near_zero_for_noise():
    from benchmarks.studies.label_target import _quad, r2

    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (500, 2))
    y = np.c_[x[:, 0] ** 2 - 2 * x[:, 1], x[:, 0] * x[:, 1], 3 + 0 * x[:, 0] + 0.5 * x[:, 1]]
    assert r2(_quad(x), y) == pytest.approx(1.0, abs=1e-9)
    assert abs(r2(_quad(x), rng.normal(size=(500, 3)))) < 0.05


def test_rows_are_the_plan_end_relative_to_the_wrist_and_a_thin_file_is_refused(thermal_demos):
    import h5py

    from benchmarks.studies.label_target import rows_at, shares

    y, tp, w = rows_at(thermal_demos, 3)
    with h5py.File(thermal_demos, "r") as f:
        e = f["episodes"][sorted(f["episodes"])[0]]
        want = e["expert_plan"][3][-1, :3] - e["wrist_target"][3][:3]
    assert y.shape[1] == 3 and tp.shape[1] == 2 and w.shape[1] == 3
    np.testing.assert_allclose(y[0], want)
    with pytest.raises(ValueError, match="too few for a fit"):
        shares(thermal_demos, 3)
