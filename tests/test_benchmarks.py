"""The expert benchmark resumes from its JSONL without losing or repeating trials."""

from __future__ import annotations

import json

import pytest

from benchmarks.studies.experts import _load
from benchmarks.studies.perf import measure, measure_sensors, measure_vector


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


def test_perf_sets_the_sensor_reads_beside_their_budget():
    """all/RGB >= 0.5 is the same as the three reads costing at most one RGB-only step: the table sets
    the reads' sum beside that step's time, from the same run."""
    r = measure_sensors("MuseEnvs/PickPlace-v0", steps=4, blocks=2)
    assert r["reads_ms"] == pytest.approx(r["thermal_ms"] + r["acoustic_ms"] + r["mmwave_ms"])
    assert r["budget_ms"] == pytest.approx(1e3 / r["rgb_steps_per_s"])
    assert 0 < r["mmwave_median_ms"] and r["all_over_rgb"] == pytest.approx(r["all_steps_per_s"] / r["rgb_steps_per_s"])


def test_sensor_costs_nest_the_radar_pieces_in_its_read_and_restore_the_functions():
    from benchmarks.studies import sensor_costs as sc

    before = [(o, n, sc._get(o, n)) for _, o, n, _ in sc.PIECES]
    r = sc.measure("MuseEnvs/RadarBoxOpen-v0", steps=4, blocks=2)
    for owner, name, f in before:  # the timers are gone: later reads run the real functions
        assert sc._get(owner, name) is f
    # The pieces are timed inside their own read only (nested, not beside it, and not the acoustic
    # beamformer's use of a shared kernel): what is left of each read is >= 0.
    assert r["PO integrals"] > 0 and r["beam powers"] > 0 and r["back-projection"] > 0
    assert r["thermal geom-id frame"] > 0  # called on every thermal read, even when nothing moved
    assert r["mmwave rest"] >= 0 and r["thermal rest"] >= 0
    assert r["reads"] == pytest.approx(r["thermal"] + r["acoustic"] + r["mmwave"])
    assert r["all"] > r["reads"]  # the all-sensor step holds the reads and the RGB step's own work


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


def test_levers_table_pools_training_seeds_per_budget_and_tests_against_the_first_recipe():
    from pathlib import Path

    from benchmarks.studies.levers import RECIPES, table, train_command

    def rec(label, ok):
        return {"policy": label, "task_success": ok}

    recs = [rec("path/s0@2000", i < 2) for i in range(10)] + [rec("path/s1@2000", i < 1) for i in range(10)]
    recs += [rec("plan/s0@2000", i < 9) for i in range(10)] + [rec("plan/s1@2000", i < 8) for i in range(10)]
    recs += [rec("expert", True)]  # not a lever row: left out
    out = table(recs)
    rows = [line for line in out.splitlines() if line.startswith("| path") or line.startswith("| plan")]
    assert rows[0].startswith("| path | 2000 | 3/20 (15%)") and "s0 2/10, s1 1/10" in rows[0]
    assert rows[1].startswith("| plan | 2000 | 17/20 (85%)")
    from benchmarks.stats import fisher_exact

    assert f"{fisher_exact(17, 3, 3, 17):.3g}" in rows[1]
    cmd = train_command(Path("d.h5"), Path("runs/x"), "musevla-rgb", "plan+positions", 1, 6000, 2000, "enc.st")
    assert cmd[cmd.index("--set") + 1:] == [f"{k}={v}" for k, v in RECIPES["plan+positions"].items()]
    assert "--freeze-encoder" in cmd and cmd[cmd.index("--out") + 1] == str(Path("runs/x/plan+positions/s1"))
    assert "--set" not in train_command(Path("d.h5"), Path("o"), "musevla-rgb", "path", 0, 10, 5, "")
    named = train_command(Path("agg.h5"), Path("o"), "musevla", "plan", 0, 10, 5, "", "plan+dagger1")
    assert named[named.index("--out") + 1] == str(Path("o/plan+dagger1/s0"))  # its own rows and folder
    assert named[named.index("--set") + 1:] == ["chunk_labels=plan"]  # the recipe's overrides
    tuned = train_command(Path("d.h5"), Path("o"), "musevla", "plan+finetune", 0, 10, 5, "enc.st")
    assert "--freeze-encoder" not in tuned and tuned[tuned.index("--encoder") + 1] == "enc.st"
    assert tuned[tuned.index("--set") + 1:] == ["chunk_labels=plan"]  # fine-tuned from the same encoder
    two = train_command(Path("d.h5"), Path("o"), "musevla", "plan+pointer", 3, 10, 5, "enc.st", "p2",
                        "runs/choice_first/s{seed}")
    assert two[two.index("--set") + 1:] == ["chunk_labels=plan", "pointer_weight=0.1",
                                            "init_weights=runs/choice_first/s3"]  # each seed its own phase 1
    both = train_command(Path("d.h5"), Path("o"), "musevla", "plan+choice+pointer+target", 0, 10, 5, "enc.st")
    assert "expert_target=true" in both  # JSON, which --set reads: "True" would be the string "True"


@pytest.mark.parametrize("argv,needle", [(["--init", "x/s{seed}"], "--init needs --name"),
                                          (["--init", "nowhere/s{seed}", "--name", "p2"], "no checkpoint folder"),
                                          (["--init", "x/{bad}", "--name", "p2"], "folder pattern")])
def test_levers_init_is_a_named_rows_existing_folders(argv, needle, tmp_path, capsys):
    from benchmarks.studies import levers

    data = tmp_path / "d.h5"
    data.write_bytes(b"")
    with pytest.raises(SystemExit) as exc:
        levers.main(["--data", str(data), "--encoder", "", "--recipes", "plan", *argv])
    assert exc.value.code == 2 and needle in capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.parametrize("argv", [["--recipes", "plan", "path", "--name", "x"], ["--recipes", "plan", "--name", "a/b"]])
def test_levers_name_labels_exactly_one_recipe(argv, tmp_path, capsys):
    from benchmarks.studies import levers

    data = tmp_path / "d.h5"
    data.write_bytes(b"")
    with pytest.raises(SystemExit) as exc:
        levers.main(["--data", str(data), "--encoder", "", *argv])
    assert exc.value.code == 2 and "--name" in capsys.readouterr().err.strip().splitlines()[-1]


def test_levers_table_splits_several_tasks_and_draws_the_curve(tmp_path):
    from benchmarks.studies.levers import plot, table

    def rec(label, env, ok):
        return {"policy": label, "env_id": f"MuseEnvs/{env}-v0", "task_success": ok}

    recs = [rec("plan/s0@2000", "AcousticSearch", i < 3) for i in range(4)]
    recs += [rec("plan/s1@2000", "AcousticSearch", i < 1) for i in range(4)]
    recs += [rec("plan/s0@2000", "ThermalPickPlace", False) for _ in range(4)]
    recs += [rec("plan/s1@4000", "ThermalPickPlace", True) for _ in range(2)]
    lines = table(recs).splitlines()
    assert lines[0].split(" | ")[5:7] == ["AcousticSearch", "ThermalPickPlace"]
    row = next(x for x in lines if x.startswith("| plan | 2000"))
    assert "4/12 (33%)" in row and "s0 3/8, s1 1/4" in row and "| 4/8 | 0/4 |" in row
    assert "| 0/0 | 2/2 |" in next(x for x in lines if x.startswith("| plan | 4000"))
    png = plot(recs, tmp_path / "curve.png", "t")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
