"""The expert benchmark resumes from its JSONL without losing or repeating trials."""

from __future__ import annotations

import json

import pytest

from benchmarks.experts import _load
from benchmarks.perf import measure, measure_vector


def test_truncated_last_line_is_dropped_and_rerun(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_text(json.dumps({"env_id": "a", "seed": 0}) + "\n" + '{"env_id": "a", "se')
    assert _load(p) == [{"env_id": "a", "seed": 0}]
    assert p.read_text() == json.dumps({"env_id": "a", "seed": 0}) + "\n"  # appends start on a clean line


def test_corruption_before_the_end_is_refused(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_text("garbage\n" + json.dumps({"env_id": "a", "seed": 0}) + "\n")
    with pytest.raises(ValueError, match="r.jsonl:1"):
        _load(p)


def test_perf_reports_the_floor_and_the_async_speed_up():
    r = measure("MuseEnvs/PickPlace-v0", steps=8)
    assert r["floor_steps_per_s"] > 0 and r["env_over_floor"] > 0
    v = measure_vector("MuseEnvs/PickPlace-v0", steps=4)
    assert v["one_env_steps_per_s"] > 0 and v["async_steps_per_s"] > 0 and v["speedup"] > 0
