"""Demonstration files: collection, round trip against the env, labels per step, resume, refusal of bad files,
action chunks."""

from __future__ import annotations

import shutil

import gymnasium as gym
import h5py
import numpy as np
import pytest

from benchmarks.collect import DEFAULT_SEED_OFFSET, collect
from muse_envs.experts.scripted import ScriptedExpert
from muse_envs.episodes.demos import (ACTION_DIM, SENSORS, DemoDataError, DemoDataset, chunk_index, data_hash,
                           step_schema)
from muse_envs.episodes.labels import SENSOR_TOKENS, stage_labels

SIZE = 32
NOISE = 0.3
PICK = "MuseEnvs/RadarThenPick-v0"
PLAIN = "MuseEnvs/PickPlace-v0"
SEED = DEFAULT_SEED_OFFSET  # both IDs succeed on this seed at NOISE (wrist noise)


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    """One collection shared by the module: a radar -> RGB episode and an RGB pick-and-place episode."""
    path = tmp_path_factory.mktemp("demos") / "demos.h5"
    summary = collect([PICK, PLAIN], 1, path, noise=NOISE, seed_offset=SEED, image_size=SIZE, progress=False)
    assert all(s["kept"] == 1 for s in summary.values()), summary
    return path


@pytest.fixture
def copy_of(demo_file, tmp_path):
    def make(name: str = "copy.h5"):
        p = tmp_path / name
        shutil.copyfile(demo_file, p)
        return p
    return make


def _episode(ds: DemoDataset, env_id: str) -> int:
    return next(e.index for e in ds.episodes if e.env_id == env_id)


def test_file_layout_and_metadata(demo_file):
    with h5py.File(demo_file, "r") as f:
        assert f.attrs["format"] == "muse-demos" and int(f.attrs["format_version"]) == 1
        assert tuple(f.attrs["image_size"]) == (SIZE, SIZE)
        for g in f["episodes"].values():
            assert bool(g.attrs["complete"])
            for name, (shape, dtype) in step_schema((SIZE, SIZE)).items():
                assert g[name].dtype == np.dtype(dtype) and g[name].shape[1:] == shape, name
                assert g[name].compression in ("gzip", "lzf"), name
    with DemoDataset(demo_file) as ds:
        assert [(e.env_id, e.seed) for e in ds.episodes] == [(PICK, SEED), (PLAIN, SEED)]
        assert all(e.task_success and e.noise == NOISE for e in ds.episodes)
        assert len(ds) == sum(e.steps for e in ds.episodes)
        assert ds.episodes[0].stage_results[0]["name"] == "open_box"


def test_round_trip_matches_the_env_replayed_step_by_step(demo_file):
    """Replay the stored executed actions in a fresh env: every stored observation, label and the expert's
    clean action equal what the env and the expert produce at that step."""
    with DemoDataset(demo_file) as ds:
        e = _episode(ds, PICK)
        rec = ds.read_episode(e)
        meta = ds.episodes[e]
        quantum = ds.heatmap_quantum
    env = gym.make(PICK, sensors="all", image_size=SIZE)
    u = env.unwrapped
    expert = ScriptedExpert(env, noise=NOISE, seed=meta.seed)
    obs, info = env.reset(seed=meta.seed)
    expert.reset()
    assert u.episode.instruction == meta.instruction
    labels = [stage_labels(u.episode, k) for k in range(len(u.episode.stages))]
    for t in range(meta.steps):
        assert np.array_equal(rec["rgb"][t], obs["rgb"]), t
        assert np.array_equal(rec["proprio"][t], obs["proprio"]), t
        assert np.array_equal(rec["wrist_target"][t], u.wrist_target.astype(np.float32)), t
        assert rec["stage"][t] == info["stage"], t
        token, desc = labels[info["stage"]]
        assert SENSOR_TOKENS[rec["token"][t]] == token and rec["description"][t] == desc, t
        assert np.array_equal(rec["mask"][t], u.tools.segment(desc)), t
        for s in SENSORS:
            err = np.abs(rec[s][t].astype(np.float32) - obs[s])
            # rounding to the quantum, then float16 (relative 2^-11)
            assert err.max() <= quantum[s] / 2 + np.abs(obs[s]).max() * 2 ** -10, (s, t)
        expert.act(obs)
        assert np.array_equal(rec["expert_action"][t], expert.last_clean_action), t
        obs, r, term, trunc, info = env.step(rec["action"][t])
    assert term and info["task_success"]
    env.close()
    # DART: the executed action is the clean one plus noise on the wrist only.
    assert not np.allclose(rec["action"][:, :6], rec["expert_action"][:, :6])
    assert np.array_equal(rec["action"][:, 6:], rec["expert_action"][:, 6:])


def test_radar_then_rgb_labels_switch_once_when_the_lid_opens(demo_file):
    with DemoDataset(demo_file) as ds:
        rec = ds.read_episode(_episode(ds, PICK))
    stage, token = rec["stage"], [SENSOR_TOKENS[i] for i in rec["token"]]
    assert stage[0] == 0 and stage[-1] == 1 and np.all(np.diff(stage) >= 0)
    switch = int(np.argmax(stage == 1))
    assert set(token[:switch]) == {"<mmWave>"} and set(token[switch:]) == {"<None>"}
    assert set(rec["description"][:switch]) == {"the boxes"}
    assert set(rec["description"][switch:]) == {"the can", "the tape roll", "the shovel"} & set(rec["description"])
    # Once the lid is open the item is grounded (visible in the mask) and its centroid is known.
    assert rec["mask"][switch].any()
    assert not np.isnan(rec["target_px"][switch]).any()
    assert rec["mask"][:switch].any(axis=(1, 2)).all()  # the boxes are in view throughout stage 1


def test_samples_chunks_and_padding_at_the_episode_end(demo_file):
    with DemoDataset(demo_file, chunk=8) as ds:
        e = ds.episodes[0]
        acts = ds.read_episode(0, ["expert_action", "action"])
        i = e.start + e.steps - 3
        s = ds[i]
        assert s["episode"] == 0 and s["t"] == e.steps - 3
        assert s["actions"].shape == (8, ACTION_DIM) and s["actions"].dtype == np.float32
        assert np.array_equal(s["actions"][:3], acts["expert_action"][-3:])
        assert np.array_equal(s["actions"][3:], np.repeat(acts["expert_action"][-1:], 5, axis=0))
        assert s["pad"].tolist() == [False] * 3 + [True] * 5
        s2 = ds.sample(i, chunk=4, action_key="action", keys=("rgb", "instruction"))
        assert np.array_equal(s2["actions"][:3], acts["action"][-3:]) and s2["pad"].tolist() == [False] * 3 + [True]
        assert s2["instruction"] == e.instruction
        assert set(s2) == {"rgb", "instruction", "actions", "pad", "episode", "t"}
        first = ds[e.start + 5]
        assert not first["pad"].any() and np.array_equal(first["actions"], acts["expert_action"][5:13])
        # load_all + chunk_index cut the same chunks for any sample
        data = ds.load_all(("rgb", "description", "instruction", "expert_action"))
        assert len(data["rgb"]) == len(ds) and data["episode"].dtype == np.int32
        idx = np.array([0, i, len(ds) - 1, ds.episodes[1].start])
        rows, pad = chunk_index(data["episode_start"], data["episode_len"], data["episode_row"][idx], idx, 8)
        for b, j in enumerate(idx):
            ref = ds[int(j)]
            assert np.array_equal(data["expert_action"][rows[b]], ref["actions"])
            assert np.array_equal(pad[b], ref["pad"])
            assert np.array_equal(data["rgb"][j], ref["rgb"]) and data["description"][j] == ref["description"]
        # a subset: episode_row indexes the subset's episode_start / episode_len
        sub = ds.load_all(("expert_action",), episodes=[1])
        assert sub["episode"].tolist() == [1] * ds.episodes[1].steps and not sub["episode_row"].any()
        j = np.array([ds.episodes[1].steps - 2])
        rows, pad = chunk_index(sub["episode_start"], sub["episode_len"], sub["episode_row"][j], j, 4)
        assert np.array_equal(sub["expert_action"][rows[0]], ds[ds.episodes[1].start + int(j[0])]["actions"][:4])
        assert pad[0].tolist() == [False, False, True, True]
        # the derived sensor_heatmap: the token's sensor (mmWave for the boxes), zeros under <None>
        both = ds.load_all(("sensor_heatmap", "mmwave", "token"), episodes=[0])
        radar, rgb_stage = both["token"] == 3, both["token"] == 0
        assert radar.any() and rgb_stage.any()
        assert np.array_equal(both["sensor_heatmap"][radar], both["mmwave"][radar])
        assert not both["sensor_heatmap"][rgb_stage].any()
        assert np.array_equal(ds.sample(e.start, keys=("sensor_heatmap",))["sensor_heatmap"], both["mmwave"][0])
        n = sum(1 for _ in ds.samples(keys=("token",)))
        assert n == len(ds)
        with pytest.raises(ValueError, match="action_key"):
            ds.sample(0, action_key="wrist_target")


def test_start_jitter_moves_the_wrist_away_first_with_clean_labels():
    from benchmarks.collect import record_episode

    env = gym.make(PLAIN, sensors="all", image_size=SIZE)
    plain, _ = record_episode(env, SEED, max_steps=8)
    jit, attrs = record_episode(env, SEED, max_steps=8, start_jitter=0.06)
    env.close()
    off = np.asarray(attrs["start_offset"])
    n = int(np.ceil(np.abs(off).max() / 0.02 - 1e-9))
    assert attrs["start_jitter"] == 0.06 and 0 < n <= 3 and np.abs(off[:2]).max() <= 0.06 and off[2] >= 0
    # the first n executed wrist moves add up to the offset, and the labels at t=0 are the same clean action
    assert np.allclose(jit["wrist_target"][n, :3] - jit["wrist_target"][0, :3], off, atol=1e-5)
    assert np.array_equal(jit["expert_action"][0], plain["expert_action"][0])
    assert not np.allclose(jit["action"][:n, :3], jit["expert_action"][:n, :3])
    assert np.array_equal(plain["action"], plain["expert_action"])  # no noise, no jitter: executed = clean


def test_resume_neither_duplicates_nor_loses_episodes(tmp_path):
    """Kill simulation: 2 episodes written, a 3rd group left without complete=True; the reader refuses the
    file naming that episode, and re-running with N=4 repairs it and ends with 4 distinct complete seeds."""
    env_id, path = "MuseEnvs/RadarBoxOpen-v0", tmp_path / "resume.h5"
    s = collect([env_id], 2, path, image_size=SIZE, progress=False)[env_id]
    assert s["kept"] == 2
    with h5py.File(path, "a") as f:
        g = f["episodes"].create_group("000002")
        g.create_dataset("rgb", data=np.zeros((3, SIZE, SIZE, 3), np.uint8))
        g.attrs["env_id"], g.attrs["seed"] = env_id, DEFAULT_SEED_OFFSET + 2
    with pytest.raises(DemoDataError, match="episode 000002 is incomplete.*muse-bench collect"):
        DemoDataset(path)
    s = collect([env_id], 4, path, image_size=SIZE, progress=False)[env_id]
    assert s["tried"] == 2 and s["kept_total"] == 4
    with DemoDataset(path) as ds:
        seeds = [e.seed for e in ds.episodes]
        assert sorted(seeds) == list(range(DEFAULT_SEED_OFFSET, DEFAULT_SEED_OFFSET + 4))
    with h5py.File(path, "r") as f:
        att = f["attempts"][()]
        assert sorted(att["seed"].tolist()) == seeds and att["success"].all()
    # a third run does nothing
    assert collect([env_id], 4, path, image_size=SIZE, progress=False)[env_id]["tried"] == 0


def test_failed_seeds_are_recorded_and_not_retried(tmp_path):
    env_id, path = "MuseEnvs/PickPlace-v0", tmp_path / "fail.h5"
    s = collect([env_id], 2, path, image_size=SIZE, max_steps=3, progress=False)[env_id]
    assert s["failed"] == 2 and s["kept"] == 0
    s = collect([env_id], 2, path, image_size=SIZE, progress=False)[env_id]
    assert s["tried"] == 0 and s["failed_total"] == 2
    with DemoDataset(path) as ds:
        assert len(ds.episodes) == 0 and len(ds) == 0
    with pytest.raises(DemoDataError, match="image_size"):
        collect([env_id], 2, path, image_size=SIZE * 2, progress=False)


def test_worker_processes_write_the_same_records(tmp_path):
    env_id, path = "MuseEnvs/PickPlace-v0", tmp_path / "workers.h5"
    s = collect([env_id], 2, path, image_size=SIZE, max_steps=2, workers=2, progress=False)[env_id]
    assert s["tried"] == 2 and s["failed"] == 2
    with h5py.File(path, "r") as f:
        assert sorted(f["attempts"]["seed"].tolist()) == [DEFAULT_SEED_OFFSET, DEFAULT_SEED_OFFSET + 1]


def test_truncated_or_corrupt_file_is_refused(copy_of, tmp_path):
    p = copy_of()
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(DemoDataError, match=r"copy\.h5.*truncated or corrupt"):
        DemoDataset(p)
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all" * 100)
    with pytest.raises(DemoDataError, match=r"junk\.h5: not an HDF5 file"):
        DemoDataset(junk)
    with pytest.raises(FileNotFoundError):
        DemoDataset(tmp_path / "missing.h5")


def test_a_file_being_written_is_reported_as_such(tmp_path):
    """HDF5 locks a file open for writing; the reader says a collection holds it, not that it is corrupt."""
    import subprocess
    import sys

    from muse_envs.episodes.demos import DemoWriter

    path = tmp_path / "busy.h5"
    code = ("import sys; from muse_envs.episodes.demos import DemoDataset\n"
            "try:\n    DemoDataset(sys.argv[1])\nexcept Exception as e:\n    print(type(e).__name__, e)")
    with DemoWriter(path, SIZE):
        r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    assert "DemoDataError" in r.stdout and "open for writing in another process" in r.stdout, r.stdout + r.stderr


def test_wrong_format_version_or_shapes_are_refused(copy_of):
    p = copy_of("fmt.h5")
    with h5py.File(p, "a") as f:
        f.attrs["format_version"] = 2
    with pytest.raises(DemoDataError, match="format_version 2"):
        DemoDataset(p)
    p = copy_of("other.h5")
    with h5py.File(p, "a") as f:
        f.attrs["format"] = "robomimic"
    with pytest.raises(DemoDataError, match="not a MuseEnvs demonstration file"):
        DemoDataset(p)
    p = copy_of("shape.h5")
    with h5py.File(p, "a") as f:
        g = f["episodes/000001"]
        T = g["proprio"].shape[0]
        del g["proprio"]
        g.create_dataset("proprio", data=np.zeros((T, 30), np.float32))
    with pytest.raises(DemoDataError, match="episode 000001: dataset 'proprio' is"):
        DemoDataset(p)
    p = copy_of("dtype.h5")
    with h5py.File(p, "a") as f:
        g = f["episodes/000000"]
        x = g["thermal"][()]
        del g["thermal"]
        g.create_dataset("thermal", data=x.astype(np.float32))
    with pytest.raises(DemoDataError, match="episode 000000: dataset 'thermal'.*float32"):
        DemoDataset(p)


def test_data_hash_follows_the_data_not_the_file(demo_file, copy_of):
    h = data_hash(demo_file)
    assert len(h) == 64 and data_hash(copy_of("same.h5")) == h
    p = copy_of("edited.h5")
    with h5py.File(p, "a") as f:
        a = f["episodes/000001/expert_action"]
        a[0, 0] = a[0, 0] + 0.5
    assert data_hash(p) != h


def test_cli_help_explains_the_seed_offset(capsys):
    from benchmarks.cli import main

    with pytest.raises(SystemExit) as e:
        main(["collect", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "--seed-offset" in out and "100000" in out and "evaluat" in out


def _synthetic_steps(T: int = 5, H: int = 16) -> dict:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (T, H, H, 3), dtype=np.uint8)
    img = rgb.copy()
    img[:, 4:8, 4:8] = (250, 200, 30)
    return {"rgb": rgb, "proprio": np.zeros((T, 36)), "action": np.zeros((T, 18)), "expert_action": np.zeros((T, 18)),
            "wrist_target": np.zeros((T, 6)), "stage": np.zeros(T), "token": np.ones(T),
            "description": ["the spice jars"] * T, "mask": np.zeros((T, H, H), bool),
            "target_px": np.zeros((T, 2)), "sensor_image": img}


def _synthetic_attrs(seed: int) -> dict:
    return {"env_id": "synth/MuseEnvs/PickPlace-v0", "seed": seed, "subtask": "can", "instruction": "Grab the hot jar.",
            "task_success": True, "sensing_success": True, "manipulation_success": True, "steps": 5, "noise": 0.2,
            "stage_results": []}


def test_synthetic_files_carry_a_sensor_image_and_no_heatmaps(tmp_path):
    from muse_envs.episodes.demos import SENSOR_IMAGE, DemoDataError, DemoDataset, DemoWriter

    path = tmp_path / "synth.h5"
    steps = _synthetic_steps()
    with DemoWriter(path, image_size=16, sensors=(), synthetic=True) as w:
        w.write_episode(steps, _synthetic_attrs(0))
    with DemoDataset(path, chunk=4) as ds:
        assert ds.synthetic and ds.sensors == ()
        assert SENSOR_IMAGE in ds.keys and "thermal" not in ds.keys
        a = ds.load_all()
        np.testing.assert_array_equal(a[SENSOR_IMAGE], steps["sensor_image"])
        assert list(a["description"]) == ["the spice jars"] * 5
    # a synthetic step needs its image; a collected file cannot take synthetic episodes, nor the reverse
    with DemoWriter(path, image_size=16, sensors=(), synthetic=True) as w:
        bad = dict(steps)
        bad.pop(SENSOR_IMAGE)
        with pytest.raises(ValueError, match="sensor_image"):
            w.write_episode(bad, _synthetic_attrs(1))
    with pytest.raises(DemoDataError, match="synthetic demo file"):
        DemoWriter(path, image_size=16, sensors=(), synthetic=False)


def test_expert_plans_are_stored_read_and_checked(tmp_path):
    """A collection with --plan-chunk C stores the expert's plan (T, C, 18) per step under the file's
    plan_chunk; appending with another C is refused; a plan dataset missing or of the wrong shape is
    refused; a file without plans reads as before (plan_chunk 0)."""
    from muse_envs.episodes.demos import EXPERT_PLAN, DemoWriter

    path = tmp_path / "plans.h5"
    collect([PLAIN], 1, path, noise=NOISE, seed_offset=SEED, image_size=SIZE, progress=False, plan_chunk=5)
    with DemoDataset(path) as ds:
        assert ds.plan_chunk == 5 and ds.schema[EXPERT_PLAN] == ((5, ACTION_DIM), "float32")
        a = ds.load_all([EXPERT_PLAN, "wrist_target"])
        assert a[EXPERT_PLAN].shape == (len(a["wrist_target"]), 5, ACTION_DIM)
        assert np.isfinite(a[EXPERT_PLAN]).all()
    with pytest.raises(DemoDataError, match="expert plans of 5 steps, asked for 0"):
        DemoWriter(path, SIZE)
    bad = tmp_path / "bad.h5"
    shutil.copyfile(path, bad)
    with h5py.File(bad, "a") as f:
        del f["episodes/000000"][EXPERT_PLAN]
    with pytest.raises(DemoDataError, match="dataset 'expert_plan' is missing"):
        DemoDataset(bad)
    with h5py.File(bad, "a") as f:
        f.attrs["plan_chunk"] = 0  # a file that says it has none reads without them
    with DemoDataset(bad) as ds:
        assert ds.plan_chunk == 0 and EXPERT_PLAN not in ds.schema
    with pytest.raises(ValueError, match="plan_chunk must be an int >= 0"):
        DemoWriter(tmp_path / "neg.h5", SIZE, plan_chunk=-1)
