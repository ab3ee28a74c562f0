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


def test_training_summary_reads_each_checkpoints_own_log(tmp_path, capsys):
    from benchmarks import training_summary as ts
    from policies.musevla.policy import MuseVLAPolicy

    log = [{"step": 10, "wall_s": 60.0, "action": 0.5, "val_action": 0.6},
           {"step": 20, "wall_s": 150.0, "action": 0.2, "val_action": 0.25, "val_aux": 0.1}]
    for v in ("musevla", "musevla-rgb"):
        MuseVLAPolicy(preset="tiny", variant=v).save(tmp_path / "suite" / v, train_log=log, data_hash="abc123")
    rows = [ts.summarise(f) for f in ts.folders([tmp_path / "suite"])]
    assert [r["sensor_input"] for r in rows] == ["grounded_selected", "none"]
    r = rows[0]
    assert (r["steps"], r["minutes"], r["val_action"], r["val_aux"], r["val_sensor"], r["data_hash"]) == \
        (20, 2.5, 0.25, 0.1, None, "abc123")
    ts.main([str(tmp_path / "suite" / "musevla")])
    out = capsys.readouterr().out
    assert "| musevla | grounded_selected | dit | 20/" in out and "0.2500" in out
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit):
        ts.main([str(tmp_path / "empty")])
    # a corrupt checkpoint is refused, naming the file
    (tmp_path / "suite" / "musevla" / "train_log.jsonl").write_text("{not json\n")
    with pytest.raises(ValueError, match="train_log.jsonl"):
        ts.summarise(tmp_path / "suite" / "musevla")
