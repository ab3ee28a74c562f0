"""A per-task row (benchmarks.per_task): every trial runs its own env ID's checkpoint, a row is one variant,
and a changed, mixed or escaping row is refused by name."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from benchmarks.harness import build_policy, evaluate, parse_policy, plan_trials
from benchmarks.per_task import PER_TASK_FILE, PerTaskError, main, read_per_task, write_per_task

RADAR, THERMAL = "MuseEnvs/RadarBoxOpen-v0", "MuseEnvs/ThermalPickPlace-v0"


def _tiny(folder: Path, variant: str = "musevla", seed: int = 0) -> Path:
    from policies.musevla.config import VARIANTS, make_config
    from policies.musevla.policy import MuseVLAPolicy

    cfg = make_config("tiny", seed=seed, **VARIANTS[variant])  # the init seed: members with different weights
    MuseVLAPolicy(cfg).save(folder, train_log=[], data_hash="test")
    return folder


@pytest.fixture(scope="module")
def members(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("members")
    return {RADAR: _tiny(root / "a", seed=1), THERMAL: _tiny(root / "b", seed=2)}


def _weights(policy) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in policy.model.parameters()])


def test_each_trial_runs_its_own_tasks_checkpoint(members, tmp_path):
    import policies

    row = write_per_task(tmp_path / "row", members)
    assert row.variant == "musevla" and set(row.tasks) == {RADAR, THERMAL}
    spec = parse_policy(str(tmp_path / "row"))
    assert spec.kind == "per-task" and spec.label == "musevla" and spec.sha256 == row.sha256
    for env_id, src in members.items():
        got = _weights(build_policy(spec, None, env_id))
        assert torch.equal(got, _weights(policies.load(src)))
    assert not torch.equal(_weights(build_policy(spec, None, RADAR)), _weights(build_policy(spec, None, THERMAL)))
    (rec,) = evaluate(plan_trials([spec], [RADAR], trials=1), tmp_path / "r.jsonl", progress=False)
    assert rec["policy"] == "musevla" and rec["policy_kind"] == "per-task"
    assert rec["checkpoint_sha256"] == row.sha256 and rec["env_id"] == RADAR


def test_a_task_without_a_checkpoint_is_refused_before_any_trial(members, tmp_path):
    write_per_task(tmp_path / "row", {RADAR: members[RADAR]})
    spec = parse_policy(str(tmp_path / "row"))
    with pytest.raises(ValueError, match="has none for.*AcousticSearch"):
        plan_trials([spec], [RADAR, "MuseEnvs/AcousticSearch-v0"], trials=1)
    with pytest.raises(ValueError, match="one checkpoint, not a per-task row"):
        parse_policy(f"oracle:{tmp_path / 'row'}")


def test_a_row_is_one_variant_and_stays_inside_its_folder(members, tmp_path):
    rgb = _tiny(tmp_path / "rgb", variant="musevla-rgb")
    with pytest.raises(PerTaskError, match="different variants"):
        write_per_task(tmp_path / "mixed", {RADAR: members[RADAR], THERMAL: rgb})
    assert not (tmp_path / "mixed").exists()  # refused before anything was written
    with pytest.raises(PerTaskError, match="not a registered|unknown|MuseEnvs/Nope"):
        write_per_task(tmp_path / "x", {"MuseEnvs/Nope-v0": members[RADAR]})
    row = write_per_task(tmp_path / "row", members)
    with pytest.raises(PerTaskError, match="not empty"):
        write_per_task(tmp_path / "row", members)
    man = json.loads((row.folder / PER_TASK_FILE).read_text())
    for bad in ("../a", str(members[RADAR].resolve())):
        man["tasks"][RADAR] = bad
        (row.folder / PER_TASK_FILE).write_text(json.dumps(man))
        with pytest.raises(PerTaskError, match="relative to the row"):
            read_per_task(row.folder)
    man["tasks"][RADAR] = "RadarBoxOpen-v0"
    man["variant"] = "pi0-rgb"
    (row.folder / PER_TASK_FILE).write_text(json.dumps(man))
    with pytest.raises(PerTaskError, match="says variant 'pi0-rgb'"):
        read_per_task(row.folder)
    (row.folder / PER_TASK_FILE).write_text("{not json")
    with pytest.raises(PerTaskError, match="not valid JSON"):
        read_per_task(row.folder)


def test_a_member_changed_mid_run_is_refused(members, tmp_path):
    from policies.checkpoint import CheckpointError

    write_per_task(tmp_path / "row", members)
    spec = parse_policy(str(tmp_path / "row"))
    # a member replaced by another valid checkpoint of the same variant: the row's hash moves
    import shutil

    shutil.rmtree(tmp_path / "row" / "ThermalPickPlace-v0")
    _tiny(tmp_path / "row" / "ThermalPickPlace-v0", seed=3)
    with pytest.raises(CheckpointError, match="changed since the run started"):
        build_policy(spec, None, RADAR)


def test_the_command_writes_a_row_and_refuses_a_bad_member(members, tmp_path, capsys):
    main(["--out", str(tmp_path / "row"), f"{RADAR}={members[RADAR]}"])
    assert "musevla" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["--out", str(tmp_path / "row2"), f"{RADAR}={tmp_path / 'missing'}"])
    assert e.value.code == 2 and "is not a folder" in capsys.readouterr().err
