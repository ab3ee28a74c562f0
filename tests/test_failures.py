"""The failures study's outcome rule and its episode file: lines written as episodes end, a rerun rolls out
only the missing seeds, another checkpoint's file and a malformed line are refused by name."""

import json
from types import SimpleNamespace

import pytest

from benchmarks.studies import failures

ID = "MuseEnvs/ThermalPickPlace-v0"


def _u(targets):
    stage = SimpleNamespace(targets=targets)
    return SimpleNamespace(episode=SimpleNamespace(stages=[stage]))


@pytest.mark.parametrize("committed, trace, want", [
    ("hot_can", {"toppled": True, "first_reached": "hot_can"}, "not placed"),
    ("cold_can", {"toppled": False, "first_reached": "cold_can"}, "wrong choice"),
    (None, {"toppled": True, "first_reached": "hot_can"}, "toppled"),
    (None, {"toppled": False, "first_reached": "cold_can"}, "grasp"),
    (None, {"toppled": False, "first_reached": None}, "reach"),
])
def test_classify_orders_commitment_then_topple_then_reach(committed, trace, want):
    info = {"task_success": False, "stage_results": [{"committed": committed}]}
    assert failures.classify(_u(["hot_can"]), info, {"stage": 0, **trace}) == want
    assert failures.classify(_u(["hot_can"]), {**info, "task_success": True}, {"stage": 0, **trace}) == "success"


@pytest.fixture
def fake_rollouts(monkeypatch):
    calls = []

    def run(env, policy, seed, frames=None, frame_fn=None):
        calls.append(seed)
        outcome = "success" if seed % 2 else "reach"
        return {"env_id": ID, "seed": seed, "subtask": "hot_can", "instruction": "x", "outcome": outcome,
                "task_success": outcome == "success", "first_reached": None, "first_reached_target": None,
                "nearest_target_cm": 9.0, "nearest_other_cm": 12.0}

    monkeypatch.setattr(failures, "run", run)
    return calls


def test_out_is_written_per_episode_and_resumed(tmp_path, fake_rollouts, capsys):
    out = tmp_path / "f.jsonl"
    failures.main(["--policy", "random", "--seeds", "2", "--seed-start", "50000", "--out", str(out)])
    assert fake_rollouts == [50000, 50001]
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [(r["seed"], r["policy"]) for r in lines] == [(50000, "random"), (50001, "random")]
    # a rerun over more seeds rolls out only the new ones and tables all of them
    failures.main(["--policy", "random", "--seeds", "4", "--seed-start", "50000", "--out", str(out)])
    assert fake_rollouts == [50000, 50001, 50002, 50003]
    assert len(out.read_text().splitlines()) == 4
    capsys.readouterr()
    failures.main(["--table", str(out)])
    row = [x for x in capsys.readouterr().out.splitlines() if x.startswith("| ThermalPickPlace")][0]
    assert row.split("|")[2:5] == [" 4 ", " 2 ", " 0 "]  # n, success, wrong choice
    assert row.split("|")[-3].strip() == "2"  # reach
    # the shipped, gzipped copy tables the same
    import gzip

    (tmp_path / "f.jsonl.gz").write_bytes(gzip.compress(out.read_bytes()))
    failures.main(["--table", str(tmp_path / "f.jsonl.gz")])
    assert row in capsys.readouterr().out


def test_other_policy_and_malformed_lines_are_refused(tmp_path, fake_rollouts, capsys):
    out = tmp_path / "f.jsonl"
    failures.main(["--policy", "random", "--seeds", "1", "--out", str(out)])
    with pytest.raises(SystemExit):
        failures.main(["--policy", "expert", "--seeds", "1", "--out", str(out)])
    assert "holds episodes of random" in capsys.readouterr().err
    with open(out, "a") as f:
        f.write('{"env_id": "x", "se\n')
    with pytest.raises(SystemExit):
        failures.main(["--table", str(out)])
    assert f"{out}:2: not a JSON record" in capsys.readouterr().err
    assert fake_rollouts == [50000]


def test_a_line_cut_short_by_a_crash_is_rolled_out_again(tmp_path, fake_rollouts):
    out = tmp_path / "f.jsonl"
    failures.main(["--policy", "random", "--seeds", "2", "--out", str(out)])
    whole = out.read_text()
    out.write_text(whole[:-25])  # the second episode's line, half written
    failures.main(["--policy", "random", "--seeds", "2", "--out", str(out)])
    assert fake_rollouts == [50000, 50001, 50001]
    assert [json.loads(x)["seed"] for x in out.read_text().splitlines()] == [50000, 50001]
