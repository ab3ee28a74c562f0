"""benchmarks/recipe_suite.sh end to end at toy sizes: data, both phases and the acting switch per task, one
per-task row per training seed, Table 1 lines where each training seed plays its own block of seeds, and a
second run that repeats nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.records import load_records

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("RadarBoxOpen-v0", "ThermalPickPlace-v0")


def _run(out: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, TASKS=" ".join(TASKS), EPISODES="2", PREFIXES="2", PREFIXES_THERMAL="2", P1_STEPS="3",
               STEPS="6", STOP_AT="3", TRIALS="1", PROBE_SEEDS="1", WORKERS="1",
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    return subprocess.run(["bash", "benchmarks/recipe_suite.sh", str(out), "0 1", "musevla"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=1500)


@pytest.mark.slow
def test_the_recipe_suite_trains_each_task_and_pools_its_seeds_in_one_row(tmp_path):
    out = tmp_path / "suite"
    r = _run(out)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    for s in (0, 1):
        for task in TASKS:
            cfg = json.loads((out / "musevla" / f"s{s}" / task / "acting" / "config.json").read_text())["config"]
            assert cfg["anchor_snap"] and cfg["wrist_targets"] == "target_start" and cfg["chunk_labels"] == "plan"
            assert cfg["place_input"] is (task != "RadarBoxOpen-v0")  # the radar task places nothing
            assert cfg["seed"] == s and cfg["steps"] == 6
            log = [json.loads(x) for x in
                   (out / "musevla" / f"s{s}" / task / "phase2" / "train_log.jsonl").read_text().splitlines()]
            assert log[-1]["step"] == 3  # stopped at STOP_AT of the STEPS schedule
        man = json.loads((out / "rows" / f"musevla_s{s}" / "per_task.json").read_text())
        assert set(man["tasks"]) == {f"MuseEnvs/{t}" for t in TASKS}
    recs = load_records(out / "table1.jsonl")
    mine = [x for x in recs if x["policy"] == "musevla"]
    # one row name; training seed k plays trial seed k (TRIALS=1), so no trial seed is played twice
    assert sorted((x["env_id"], x["seed"]) for x in mine) == sorted(
        (f"MuseEnvs/{t}", k) for t in TASKS for k in (0, 1))
    shas = {x["seed"]: x["checkpoint_sha256"] for x in mine}
    assert shas[0] != shas[1]
    assert sorted((x["policy"], x["seed"]) for x in recs if x["policy"] == "expert") == [("expert", 0), ("expert", 0),
                                                                                       ("expert", 1), ("expert", 1)]
    assert "Table 1" in r.stdout or "musevla" in r.stdout
    # a second run trains and plays nothing again
    r2 = _run(out)
    assert r2.returncode == 0, r2.stderr[-3000:]
    assert len(load_records(out / "table1.jsonl")) == len(recs)
