"""``muse-bench``: every sub-command answers a usage error with one line and exit status 2 (argparse's
convention, no traceback), names itself in its usage line, and ``--help`` exits 0. Each bad input here fails
before any work starts (no rollout, no training), so the file stays quick."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from benchmarks import cli, tables
from benchmarks.records import load_records

PICK = "MuseEnvs/PickPlace-v0"


def _usage_error(capsys, argv: list[str], cmd: str | None, *needles: str) -> str:
    """Run ``muse-bench argv``; it must exit 2 with ``muse-bench <cmd>: error: ...`` as stderr's last line
    naming every needle, and no traceback. Returns that line."""
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"muse-bench {cmd}: error:" if cmd else "muse-bench: error:"), err
    for n in needles:
        assert n in last, (n, last)
    return last


def _record(seed: int, success: bool, policy: str = "musevla", env_id: str = "MuseEnvs/ThermalPickPlace-v0") -> dict:
    return {"policy": policy, "env_id": env_id, "seed": seed, "reference": False, "privileged": False,
            "task_success": success, "sensing_success": success, "manipulation_success": success,
            "score": float(success), "stage_results": [], "steps": 10, "tool_counts": {"thermal": 1},
            "policy_stats": {"fallbacks": 0}, "params": 1000, "measured": {"plan_ms_median": 5.0, "ms_per_step": 2.0}}


def _lines(n: int = 4) -> str:
    return "".join(json.dumps(_record(s, s < 3)) + "\n" for s in range(n))


@pytest.fixture
def corrupt_jsonl(tmp_path) -> Path:
    """A results file whose second of three lines is not JSON (not a torn last line: a corrupt file)."""
    f = tmp_path / "corrupt.jsonl"
    f.write_text(json.dumps(_record(0, True)) + "\n" + "{garbage\n" + json.dumps(_record(1, False)) + "\n")
    return f


@pytest.fixture
def truncated_h5(tmp_path) -> Path:
    """An HDF5 file cut in half, as a copy interrupted mid-transfer leaves it."""
    f = tmp_path / "truncated.h5"
    with h5py.File(f, "w") as h:
        h.attrs["format"] = "muse-demos"
        h.create_dataset("episodes/000000/rgb", data=np.zeros((8, 32, 32, 3), np.uint8))
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    return f


# --- the dispatcher -----------------------------------------------------------------------------------
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_help_lists_every_command_and_exits_0(capsys, flag):
    with pytest.raises(SystemExit) as exc:
        cli.main([flag])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: muse-bench")
    for cmd in cli.COMMANDS:
        assert cmd in out
    assert cli.COMMANDS["export-checkpoints"] == "benchmarks.export_checkpoints"


def test_no_command_is_a_usage_error(capsys):
    _usage_error(capsys, [], None, "no command given", "export-checkpoints")


def test_unknown_command_is_a_usage_error(capsys):
    _usage_error(capsys, ["tabel"], None, "unknown command 'tabel'", "table")


@pytest.mark.parametrize("cmd", [c for c in cli.COMMANDS if c != "export"])  # export: another module's tests
def test_each_sub_command_help_names_it(capsys, cmd):
    with pytest.raises(SystemExit) as exc:
        cli.main([cmd, "--help"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: muse-bench {cmd} ")


# --- one bad input per sub-command ---------------------------------------------------------------------
def test_experts_refuses_an_unknown_id_and_a_corrupt_results_file(capsys, corrupt_jsonl):
    _usage_error(capsys, ["experts", "--ids", "MuseEnvs/Nope-v0"], "experts", "unknown env IDs", "Nope-v0")
    _usage_error(capsys, ["experts", "--ids", PICK, "--episodes", "1", "--out", str(corrupt_jsonl)], "experts",
                 f"{corrupt_jsonl}:2: not a JSON record")


def test_perf_refuses_an_unknown_id(capsys):
    _usage_error(capsys, ["perf", "--ids", "MuseEnvs/Nope-v0"], "perf", "unknown env IDs", "Nope-v0")
    _usage_error(capsys, ["perf", "--steps", "0"], "perf", "--steps must be >= 1, got 0")


def test_physics_refuses_no_seeds(capsys):
    _usage_error(capsys, ["physics", "--seeds", "0"], "physics", "--seeds must be >= 1, got 0")


def test_scene_sensors_refuses_a_gate_cut_past_the_slab(capsys):
    _usage_error(capsys, ["scene-sensors", "--gate-top-cut-cm", "500"], "scene-sensors",
                 "--gate-top-cut-cm must be in", "got 500")


def test_scene_sensors_refuses_bad_what_ifs(capsys):
    _usage_error(capsys, ["scene-sensors", "--second-view", "45"], "scene-sensors",
                 "--second-view must be AZ,DEP in degrees", "'45'")
    _usage_error(capsys, ["scene-sensors", "--second-view", "45,5"], "scene-sensors",
                 "--second-view azimuth must be in [-90, 90] and depression in [10, 80] deg", "45,5")
    _usage_error(capsys, ["scene-sensors", "--bandwidth-ghz", "9"], "scene-sensors",
                 "--bandwidth-ghz must be in [0.5, 7]", "got 9")
    _usage_error(capsys, ["scene-sensors", "--seed0", "-1"], "scene-sensors", "--seed0 must be >= 0, got -1")


def test_render_threads_refuses_a_bad_setting(capsys):
    _usage_error(capsys, ["render-threads", "--settings", "two"], "render-threads", "--settings", "'two'")


def test_train_refuses_a_bad_preset_a_missing_file_and_a_truncated_one(capsys, tmp_path, truncated_h5):
    out = str(tmp_path / "run")
    _usage_error(capsys, ["train", "--policy", "musevla", "--config", "smal", "--data", str(truncated_h5),
                          "--out", out], "train", "--config", "invalid choice: 'smal'")
    _usage_error(capsys, ["train", "--policy", "musevla", "--data", str(tmp_path / "none.h5"), "--out", out],
                 "train", "none.h5", "no such demonstration file")
    _usage_error(capsys, ["train", "--policy", "musevla", "--data", str(truncated_h5), "--out", out], "train",
                 str(truncated_h5), "truncated")
    assert not (tmp_path / "run").exists()  # refused before anything was written


def test_train_passes_a_seed_to_the_config_and_refuses_a_negative_one(capsys, tmp_path, truncated_h5, monkeypatch):
    import policies.musevla.train as tr

    out = str(tmp_path / "run")
    _usage_error(capsys, ["train", "--policy", "musevla", "--data", str(truncated_h5), "--out", out, "--seed", "-1"],
                 "train", "--seed must be >= 0, got -1")
    seen = {}
    monkeypatch.setattr(tr, "train", lambda *args, **kw: seen.update(kw))
    tr.main(["--policy", "musevla", "--data", str(truncated_h5), "--out", out, "--seed", "3", "--steps", "7"])
    assert seen["seed"] == 3 and seen["steps"] == 7  # overrides of the preset, recorded in the checkpoint's config
    seen.clear()
    tr.main(["--policy", "musevla", "--data", str(truncated_h5), "--out", out])
    assert "seed" not in seen  # no flag: the preset's seed (0), as the shipped suite was trained


def test_policy_efficiency_refuses_zero_runs(capsys):
    _usage_error(capsys, ["policy-efficiency", "--runs", "0"], "policy-efficiency", "--runs", "got 0")


def test_collect_refuses_an_unknown_id_and_a_truncated_demo_file(capsys, truncated_h5):
    _usage_error(capsys, ["collect", "--ids", "MuseEnvs/Nope-v0"], "collect", "unknown env IDs", "Nope-v0")
    _usage_error(capsys, ["collect", "--ids", PICK, "--episodes", "1", "--out", str(truncated_h5)], "collect",
                 str(truncated_h5), "truncated")


def test_eval_refuses_a_corrupt_results_file_and_a_gz_output(capsys, corrupt_jsonl, tmp_path):
    _usage_error(capsys, ["eval", "--policies", "random", "--ids", PICK, "--trials", "1", "--out",
                          str(corrupt_jsonl)], "eval", f"{corrupt_jsonl}:2: not a JSON record")
    _usage_error(capsys, ["eval", "--policies", "random", "--ids", PICK, "--trials", "1", "--out",
                          str(tmp_path / "r.jsonl.gz")], "eval", "r.jsonl.gz", "plain JSON lines")
    assert not (tmp_path / "r.jsonl.gz").exists()


def test_run_refuses_a_folder_without_checkpoints(capsys, tmp_path):
    _usage_error(capsys, ["run", "--checkpoints", str(tmp_path / "none")], "run", "no checkpoints under")


def test_table_names_the_corrupt_line_without_eval_wording(capsys, corrupt_jsonl):
    last = _usage_error(capsys, ["table", str(corrupt_jsonl)], "table", f"{corrupt_jsonl}:2: not a JSON record")
    assert "resume" not in last


def test_table_refuses_a_missing_file_and_records_that_are_not_episode_lines(capsys, tmp_path):
    _usage_error(capsys, ["table", str(tmp_path / "none.jsonl")], "table", "none.jsonl: no such results file")
    f = tmp_path / "other.jsonl"
    f.write_text('{"step": 1, "loss": 0.5}\n')
    _usage_error(capsys, ["table", str(f)], "table", "other.jsonl: episode record 1 lacks", "'policy'")
    gz = tmp_path / "plain.jsonl"
    gz.write_bytes(gzip.compress(_lines().encode()))
    _usage_error(capsys, ["table", str(gz)], "table", "gzip-compressed", "plain.jsonl.gz")


def test_table_reads_gzip_results_as_the_plain_file(capsys, tmp_path):
    plain, gz = tmp_path / "r.jsonl", tmp_path / "r.jsonl.gz"
    plain.write_text(_lines())
    gz.write_bytes(gzip.compress(_lines().encode()))
    assert load_records(gz) == load_records(plain) == [_record(s, s < 3) for s in range(4)]
    cli.main(["table", str(plain)])
    want = capsys.readouterr().out
    cli.main(["table", str(gz)])
    got = capsys.readouterr().out
    assert got == want and "75.0% (3/4)" in got and got.startswith(tables.render(load_records(plain))[:40])


def test_table_refuses_a_truncated_or_corrupt_gzip_file(capsys, tmp_path):
    data = gzip.compress(_lines(40).encode())
    cut = tmp_path / "cut.jsonl.gz"
    cut.write_bytes(data[: len(data) // 2])
    _usage_error(capsys, ["table", str(cut)], "table", "cut.jsonl.gz", "not a readable gzip file")
    bad = tmp_path / "bad.jsonl.gz"
    bad.write_bytes(gzip.compress((json.dumps(_record(0, True)) + "\n[1, 2\n" + json.dumps(_record(1, True))
                                   + "\n").encode()))
    _usage_error(capsys, ["table", str(bad)], "table", f"{bad}:2: not a JSON record")


def test_table_leaves_a_torn_last_line_in_place(capsys, tmp_path):
    # a reader: the unfinished trial is left out of the tables, the file is not rewritten (eval's resume does that)
    f = tmp_path / "r.jsonl"
    text = _lines() + '{"policy": "musevla", "env_id": "MuseEnvs/Therm'
    f.write_text(text)
    cli.main(["table", str(f)])
    assert "75.0% (3/4)" in capsys.readouterr().out
    assert f.read_text() == text


def test_export_checkpoints_refuses_a_missing_runs_folder_and_a_run_that_is_no_checkpoint(capsys, tmp_path):
    _usage_error(capsys, ["export-checkpoints", "--runs", str(tmp_path / "none")], "export-checkpoints",
                 "none: no such directory")
    runs = tmp_path / "runs"
    (runs / "musevla").mkdir(parents=True)
    (runs / "musevla.done").touch()
    _usage_error(capsys, ["export-checkpoints", "--runs", str(runs), "--out", str(tmp_path / "out")],
                 "export-checkpoints", "musevla")
    assert not (tmp_path / "out" / "musevla").exists()


def test_training_refuses_a_missing_folder(capsys, tmp_path):
    _usage_error(capsys, ["training", str(tmp_path / "none")], "training", "none: no such directory")


def test_offline_error_refuses_a_missing_demo_file_and_a_non_checkpoint(capsys, tmp_path, truncated_h5):
    _usage_error(capsys, ["offline-error", "--policy", str(tmp_path), "--data", str(tmp_path / "none.h5")],
                 "offline-error", "none.h5", "no such demonstration file")
    _usage_error(capsys, ["offline-error", "--policy", str(tmp_path), "--data", str(truncated_h5)],
                 "offline-error", str(tmp_path))


def test_train_speed_refuses_a_bad_variant_a_missing_file_and_a_truncated_one(capsys, tmp_path, truncated_h5):
    _usage_error(capsys, ["train-speed", "--data", str(truncated_h5), "--variant", "musevla-x"], "train-speed",
                 "--variant", "invalid choice: 'musevla-x'")
    _usage_error(capsys, ["train-speed", "--data", str(tmp_path / "none.h5")], "train-speed", "none.h5",
                 "no such demonstration file")
    _usage_error(capsys, ["train-speed", "--data", str(truncated_h5), "--steps", "0"], "train-speed",
                 "--steps must be >= 1, got 0")
    _usage_error(capsys, ["train-speed", "--data", str(truncated_h5)], "train-speed", str(truncated_h5),
                 "truncated")


def test_loss_mix_refuses_a_missing_file_a_bad_count_and_a_non_checkpoint(capsys, tmp_path, truncated_h5):
    _usage_error(capsys, ["loss-mix", "--policy", "musevla-rgb", "--data", str(tmp_path / "none.h5")],
                 "loss-mix", "none.h5", "no such demonstration file")
    _usage_error(capsys, ["loss-mix", "--policy", "musevla-rgb", "--data", str(truncated_h5), "--batches", "0"],
                 "loss-mix", "must be >= 1")
    _usage_error(capsys, ["loss-mix", "--policy", str(tmp_path / "nope"), "--data", str(truncated_h5)],
                 "loss-mix", "neither a checkpoint folder nor a variant")
