"""The benchmark harness: seeds disjoint from training, resumable episode lines, executor-independent
results, and tables that are counts over the lines."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import harness, tables
from benchmarks.harness import (
    PROTOCOL_TRIALS,
    TRAIN_SEED_OFFSET,
    comparable,
    evaluate,
    load_records,
    parse_policy,
    plan_trials,
)
from benchmarks.stats import fisher_exact, wilson_interval

CHEAP = "MuseEnvs/RadarBoxOpen-v0"  # the shortest episodes (200 steps)


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory) -> Path:
    from policies.musevla.policy import MuseVLAPolicy

    folder = tmp_path_factory.mktemp("ckpt") / "tiny_musevla"
    MuseVLAPolicy(preset="tiny", variant="musevla").save(folder, train_log=[], data_hash="test")
    return folder


def test_protocol_follows_the_paper_and_stays_off_the_training_seeds():
    spec = parse_policy("random")
    plan = plan_trials([spec], list(PROTOCOL_TRIALS))
    per_id = {i: sum(t.env_id == i for t in plan) for i in PROTOCOL_TRIALS}
    assert per_id == {**{i: 24 for i in harness.BASE_IDS}, **{i: 12 for i in harness.MULTI_IDS}}
    assert max(t.seed for t in plan) < TRAIN_SEED_OFFSET
    with pytest.raises(ValueError, match="training seeds"):
        plan_trials([spec], [CHEAP], trials=3, seed_start=TRAIN_SEED_OFFSET - 2)
    with pytest.raises(ValueError, match="row label"):
        plan_trials([spec, parse_policy("random")], [CHEAP], trials=1)
    with pytest.raises(ValueError, match="unknown env IDs"):
        plan_trials([spec], ["MuseEnvs/Nope-v0"], trials=1)


def test_policy_specs_name_their_rows_and_refuse_bad_checkpoints(tiny_ckpt, tmp_path):
    assert parse_policy("expert").reference and parse_policy("expert-random").reference
    assert not parse_policy("random").reference
    s = parse_policy(str(tiny_ckpt))
    assert (s.label, s.kind, s.image_size) == ("musevla", "checkpoint", 32) and len(s.sha256) == 64
    assert parse_policy(f"mine={tiny_ckpt}").label == "mine"
    assert parse_policy(f"oracle:{tiny_ckpt}").label == "musevla-oracle"
    with pytest.raises(ValueError, match="not a checkpoint folder"):
        parse_policy(str(tmp_path / "missing"))
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in tiny_ckpt.iterdir():
        (bad / f.name).write_bytes(f.read_bytes())
    data = bytearray((bad / "model.safetensors").read_bytes())
    data[-5] ^= 0xFF
    (bad / "model.safetensors").write_bytes(bytes(data))
    from policies import CheckpointError

    with pytest.raises(CheckpointError, match="model.safetensors"):
        parse_policy(str(bad))


def test_a_killed_run_resumes_without_losing_or_repeating_a_trial(tmp_path, monkeypatch):
    out = tmp_path / "r.jsonl"
    plan = plan_trials([parse_policy("random")], [CHEAP], trials=4)
    real = harness.run_trial

    def dies_on_seed_2(trial):
        if trial.seed == 2:
            raise KeyboardInterrupt  # the run is killed while trial 2 runs
        return real(trial)

    monkeypatch.setattr(harness, "run_trial", dies_on_seed_2)
    with pytest.raises(KeyboardInterrupt):
        evaluate(plan, out, progress=False)
    first = load_records(out)
    assert [r["seed"] for r in first] == [0, 1]
    # and a crash mid-write leaves half a line: it is the unfinished trial, dropped and rerun
    with out.open("a") as f:
        f.write('{"policy": "random", "env_id": "' + CHEAP + '", "se')
    monkeypatch.setattr(harness, "run_trial", real)
    recs = evaluate(plan, out, progress=False)
    lines = load_records(out)
    assert sorted(r["seed"] for r in lines) == [0, 1, 2, 3]  # each trial exactly once
    assert lines[:2] == first  # the finished trials were kept, not rerun
    assert [r["seed"] for r in recs] == [0, 1, 2, 3]
    rec = lines[0]
    for key in ("policy", "checkpoint_sha256", "env_id", "seed", "subtask", "instruction", "sensing_success",
                "manipulation_success", "task_success", "stage_results", "steps", "tool_counts", "tokens",
                "descriptions", "git_commit", "measured"):
        assert key in rec
    assert evaluate(plan, out, progress=False) == recs  # nothing left to run: the same records, no new lines
    assert len(load_records(out)) == 4


def test_a_results_file_from_another_checkpoint_is_refused(tiny_ckpt, tmp_path):
    out = tmp_path / "r.jsonl"
    spec = parse_policy(str(tiny_ckpt))
    rec = {"policy": spec.label, "env_id": CHEAP, "seed": 0, "checkpoint_sha256": "0" * 64, "task_success": False}
    out.write_text(json.dumps(rec) + "\n")
    with pytest.raises(ValueError, match="new results file"):
        evaluate(plan_trials([spec], [CHEAP], trials=1), out, progress=False)


def test_checkpoint_rows_record_tokens_and_grounding(tiny_ckpt, tmp_path):
    (rec,) = evaluate(plan_trials([parse_policy(str(tiny_ckpt))], [CHEAP], trials=1), tmp_path / "r.jsonl",
                      progress=False)
    assert rec["params"] > 0 and rec["checkpoint"] == str(tiny_ckpt)
    chunks = rec["policy_stats"]["chunks"]
    assert chunks > 0 and len(rec["tokens"]) == chunks  # a token generated at every chunk
    assert rec["true_tokens"] == ["<mmWave>"] * chunks  # RadarBoxOpen's one stage is a radar stage
    assert len(rec["true_descriptions"]) == chunks
    assert rec["measured"]["plan_ms_median"] > 0 and rec["measured"]["chunk_peak_mb"] > 0


def test_process_pool_writes_the_same_lines_as_serial(tiny_ckpt, tmp_path):
    specs = [parse_policy("expert-random"), parse_policy("random"), parse_policy(str(tiny_ckpt))]
    plan = plan_trials(specs, [CHEAP], trials=2)
    serial = evaluate(plan, tmp_path / "s.jsonl", "serial", progress=False)
    pooled = evaluate(plan, tmp_path / "p.jsonl", "process", workers=2, progress=False)
    assert comparable(serial) == comparable(pooled)
    assert len(load_records(tmp_path / "p.jsonl")) == len(plan)


@pytest.mark.slow
def test_ray_writes_the_same_lines_as_serial(tiny_ckpt, tmp_path):
    pytest.importorskip("ray")
    specs = [parse_policy("expert-random"), parse_policy(str(tiny_ckpt))]
    plan = plan_trials(specs, [CHEAP], trials=2)
    serial = evaluate(plan, tmp_path / "s.jsonl", "serial", progress=False)
    on_ray = evaluate(plan, tmp_path / "r.jsonl", "ray", workers=2, progress=False)  # a local Ray instance
    assert comparable(serial) == comparable(on_ray)


def test_rollout_video_shows_the_sensor_image_beside_the_frame(tiny_ckpt, tmp_path):
    import imageio.v3 as iio

    plan = plan_trials([parse_policy(str(tiny_ckpt))], [CHEAP], trials=1, video_dir=tmp_path / "v")
    (rec,) = evaluate(plan, tmp_path / "r.jsonl", progress=False)
    frames = iio.imread(rec["video"])
    assert frames.shape[0] == rec["steps"]
    # RGB frame + one sensor image, 4x upscaled 32 px, over a text band
    assert frames.shape[1:3] == (4 * 32 + 32, 2 * 4 * 32)


# --- tables: counts over synthetic lines ---------------------------------------------------------------
def _rec(policy, env_id, seed, task, sensing=None, manip=None, ref=False, stages=None):
    sensing = task if sensing is None else sensing
    manip = task if manip is None else manip
    return {"policy": policy, "env_id": env_id, "seed": seed, "reference": ref, "privileged": ref,
            "task_success": task, "sensing_success": sensing, "manipulation_success": manip,
            "score": 0.5 * sensing + 0.5 * manip, "stage_results": stages or [], "steps": 10,
            "tool_counts": {"thermal": 2, "segment": 1}, "policy_stats": {"fallbacks": 0}, "params": 1000,
            "measured": {"plan_ms_median": 5.0, "ms_per_step": 2.0}}


def _lines(policy, wins: dict[str, int], n=24, **kw):
    out = []
    for env_id in tables.MODALITIES:
        out += [_rec(policy, env_id, s, s < wins[env_id], **kw) for s in range(n)]
    return out


def test_table1_counts_and_statistics():
    ids = list(tables.MODALITIES)
    recs = _lines("musevla", dict(zip(ids, (20, 12, 18)))) + _lines("musevla-rgb", dict(zip(ids, (8, 4, 12))))
    rows = {r["policy"]: r for r in tables.table1(recs)}
    m, rgb = rows["musevla"], rows["musevla-rgb"]
    assert (m["Thermal_success"], m["Acoustic_success"], m["mmWave_success"], m["avg_success"], m["avg_n"]) == \
        (20, 12, 18, 50, 72)
    assert m["p_vs_reference"] is None
    assert rgb["p_vs_reference"] == pytest.approx(fisher_exact(24, 48, 50, 22))
    assert (rgb["wilson_lo"], rgb["wilson_hi"]) == pytest.approx(wilson_interval(24, 72))
    md = tables.table1_markdown(list(rows.values()))
    assert "69.4% (50/72)" in md and md.splitlines()[1].count("---") == md.splitlines()[0].count("|") - 1


def test_findings_follow_the_counts():
    ids = list(tables.MODALITIES)
    strong = dict(zip(ids, (20, 20, 20)))
    weak = dict(zip(ids, (4, 4, 4)))
    recs = (_lines("musevla", strong) + _lines("musevla-rawadapt", weak) + _lines("musevla-raw", weak)
            + _lines("musevla-rgb", weak)
            + [_rec("expert-random", i, s, s % 2 == 0, ref=True) for i in ids for s in range(24)])
    f = {r["claim"]: r for r in tables.findings(recs)}
    assert f["MuseVLA beats MuseVLA-RawAdapt"]["verdict"] == "supported"
    assert f["MuseVLA-RawAdapt beats MuseVLA-Raw"]["verdict"] == "not supported"  # equal counts
    assert f["MuseVLA beats MuseVLA-RGB"]["p"] == pytest.approx(fisher_exact(60, 12, 12, 60))
    # RGB rows sense 12/72 against chance 36/72: significantly below chance, so "at chance" is not supported
    assert f["RGB-only sensing is at chance"]["verdict"] == "not supported"
    # Raw rows sense no better than they manipulate here: the claim is not supported
    assert f["Raw variants sense well but manipulate badly"]["verdict"] == "not supported"
    raw_split = [_rec("musevla-raw", i, s, False, sensing=s < 22, manip=False) for i in ids for s in range(24)]
    recs2 = [r for r in recs if r["policy"] != "musevla-raw"] + raw_split
    f2 = {r["claim"]: r for r in tables.findings(recs2)}
    assert f2["Raw variants sense well but manipulate badly"]["verdict"] == "supported"


def test_commitment_table_separates_choosing_from_reaching():
    ids = list(tables.MODALITIES)

    def rec(policy, env_id, seed, committed, right, ref=False):
        st = [{"name": "pick_place", "modality": "thermal", "committed": "can_1" if committed else None,
               "sensing_success": bool(committed and right), "manipulation_success": False}]
        return _rec(policy, env_id, seed, False, sensing=bool(committed and right), manip=False, ref=ref, stages=st)

    # a learner that reaches something in 8 of 24 trials per task and then chooses right 7 times in 8;
    # a uniform guesser that always commits and is right 1 time in 3
    recs = [rec("musevla", i, s, s < 8, s < 7) for i in ids for s in range(24)]
    recs += [rec("expert-random", i, s, True, s % 3 == 0, ref=True) for i in ids for s in range(24)]
    rows = {r["policy"]: r for r in tables.commitment(recs)}
    m, chance = rows["musevla"], rows["expert-random"]
    assert (m["n"], m["committed"], m["right"], m["Thermal_committed"], m["Thermal_right"]) == (72, 24, 21, 8, 7)
    assert (chance["committed"], chance["right"], chance["p_vs_chance"]) == (72, 24, None)
    assert m["p_vs_chance"] == pytest.approx(fisher_exact(21, 3, 24, 48))
    # Table 1's sensing rate for the learner (21/72) is below the guesser's (24/72); its choices are not
    t1 = {r["policy"]: r for r in tables.table1(recs)}
    assert (t1["musevla"]["sensing"], t1["expert-random"]["sensing"]) == (21, 24)
    md = tables.commitment_markdown(list(rows.values()))
    assert "87.5% (21/24)" in md and "33.3% (24/72)" in md
    assert md.splitlines()[1].count("---") == md.splitlines()[0].count("|") - 1


def test_multistage_table_counts_each_stage_over_all_trials():
    env_id = "MuseEnvs/RadarThenThermal-v0"
    st = lambda s1, m1, s2, m2: [{"name": "open_box", "modality": "mmwave", "sensing_success": s1,
                                  "manipulation_success": m1},
                                 {"name": "pick_place", "modality": "thermal", "sensing_success": s2,
                                  "manipulation_success": m2}]
    recs = [_rec("musevla", env_id, 0, True, stages=st(True, True, True, True)),
            _rec("musevla", env_id, 1, False, stages=st(True, False, False, False)),
            _rec("musevla", env_id, 2, False, stages=st(False, True, None, None))]
    (row,) = tables.multistage(recs)
    assert (row["n"], row["end_to_end"], row["stage1_sensing"], row["stage1_manipulation"], row["stage2_sensing"],
            row["stage2_manipulation"]) == (3, 1, 2, 2, 1, 1)


def test_table_command_rebuilds_every_table_from_the_lines(tmp_path, capsys):
    ids = list(tables.MODALITIES)
    f = tmp_path / "r.jsonl"
    # 0/n and n/n cells too: the plot's interval bars must cope with both ends
    f.write_text("".join(json.dumps(r) + "\n" for r in _lines("musevla", dict(zip(ids, (3, 4, 0))), n=4)))
    tables.main([str(f), "--out", str(tmp_path / "t")])
    out = capsys.readouterr().out
    assert "75.0% (3/4)" in out and "100.0% (4/4)" in out and "## Findings" in out
    for name in ("table1", "commitment", "multistage", "grounding", "efficiency", "findings"):
        for ext in ("md", "csv", "json"):
            assert (tmp_path / "t" / f"{name}.{ext}").is_file()
    assert json.loads((tmp_path / "t" / "table1.json").read_text())[0]["avg_success"] == 7
    assert (tmp_path / "t" / "success.png").stat().st_size > 1000


def test_main_job_prints_table1_for_every_shipped_checkpoint_and_both_references(tiny_ckpt, tmp_path, capsys):
    root = tmp_path / "checkpoints"
    root.mkdir()
    (root / "musevla").symlink_to(tiny_ckpt)
    harness.main_job(["--trials", "1", "--workers", "1", "--checkpoints", str(root), "--out", str(tmp_path / "m.jsonl")])
    out = capsys.readouterr().out
    table = out.split("## Table 1")[1].split("##")[0]
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ") and "Policy" not in line]
    assert rows == ["musevla", "expert (reference, privileged)", "expert-random (reference, privileged)"]
    recs = load_records(tmp_path / "m.jsonl")
    assert sorted({r["env_id"] for r in recs}) == sorted(harness.BASE_IDS) and len(recs) == 9
    assert all(r["seed"] == 0 for r in recs)


def test_results_document_keeps_its_prose_around_the_rebuilt_tables(tmp_path, capsys):
    ids = list(tables.MODALITIES)
    f = tmp_path / "r.jsonl"
    f.write_text("".join(json.dumps(r) + "\n" for r in _lines("musevla", dict(zip(ids, (3, 2, 1))), n=4)))
    doc = tmp_path / "RESULTS.md"
    doc.write_text(f"# Results\n\nintro\n\n{tables.START}\nold\n{tables.END}\n\nwhy it is so\n")
    tables.main([str(f), "--results-md", str(doc)])
    text = doc.read_text()
    assert text.startswith("# Results\n\nintro\n\n") and text.endswith("\n\nwhy it is so\n")
    assert "old" not in text and "50.0% (6/12)" in text and "Fisher" not in text.split(tables.END)[1]
    doc.write_text(text + "\n<!-- tables:diag:start -->\n<!-- tables:diag:end -->\nend\n")
    tables.main([str(f), "--results-md", str(doc), "--section", "diag"])
    both = doc.read_text()
    assert both.startswith(text) and both.count("50.0% (6/12)") == 2 and both.endswith("end\n")
    doc.write_text("no markers")
    with pytest.raises(SystemExit) as exc:
        tables.main([str(f), "--results-md", str(doc)])
    assert exc.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("muse-bench table: error:")
    assert doc.read_text() == "no markers"
    with pytest.raises(ValueError, match="markers"):  # the library function itself still raises
        tables.update_results_md([], doc, [f])


def test_grounding_accuracy_compares_each_chunk_with_the_stage_it_was_planned_in():
    r = _rec("musevla", CHEAP, 0, False)
    r |= {"tokens": ["<mmWave>", "<mmWave>", "<None>"], "true_tokens": ["<mmWave>", "<Thermal>", "<None>"],
          "descriptions": ["the boxes", "The  boxes", "x"], "true_descriptions": ["the boxes", "the boxes", "the cans"]}
    rgb = _rec("musevla-rgb", CHEAP, 0, False)  # generates nothing: no row
    chain = _rec("musevla", "MuseEnvs/RadarThenPick-v0", 0, False) | {"tokens": ["<None>"], "true_tokens": ["<None>"]}
    row, chain_row = tables.grounding([r, rgb, chain])
    assert (chain_row["tasks"], chain_row["chunks"], chain_row["token_right"]) == ("multi-stage", 1, 1)
    assert (row["chunks"], row["token_right"], row["descriptions"], row["description_right"]) == (3, 2, 3, 2)


def test_ids_outside_the_paper_tables_get_their_own_rows():
    recs = [_rec("musevla-rgb", "MuseEnvs/PickPlace-v0", s, s < 3) for s in range(8)]
    (row,) = tables.per_id(recs)
    assert (row["env_id"], row["n"], row["task_success"]) == ("MuseEnvs/PickPlace-v0", 8, 3)
    assert "37.5% (3/8)" in tables.render(recs)
