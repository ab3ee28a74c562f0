"""LeRobot interop by format: ``muse-bench export --format lerobot`` read back with pyarrow and an mp4 reader
and checked against the HDF5 frame by frame; its usage errors; the LeRobotObservation wrapper. The slow
``test_lerobot_dataset_reads_the_export`` reads the export with LeRobot's own ``LeRobotDataset`` in the
interpreter ``$MUSE_LEROBOT_PYTHON`` names (README "### LeRobot": LeRobot cannot sit beside this project's
torch) and skips, saying why, where there is none."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import imageio_ffmpeg
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

import muse_envs  # noqa: E402,F401  (registers the IDs)
from benchmarks.collect import record_episode  # noqa: E402
from benchmarks.export_lerobot import (QUANTILE_KEYS, QUANTILES, VIDEO_KEY, action_names,  # noqa: E402
                                       aggregate_stats, export_lerobot, frame_stats, main, state_names,
                                       video_stats)
from muse_envs.lerobot import LeRobotObservation  # noqa: E402
from muse_envs.episodes.demos import DemoDataset, DemoWriter  # noqa: E402
from muse_envs.episodes.labels import SENSOR_TOKENS  # noqa: E402

SIZE = 64
FPS = 20
ID = "MuseEnvs/PickPlace-v0"
# (seed, steps): seeds 0 and 2 share an instruction ("the towel"), seed 1 has another ("the block")
EPISODES = ((0, 14), (1, 10), (2, 6))


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """Three short scripted-expert episodes (30 steps of real renders at 64 px, every HDF5 dataset)."""
    path = tmp_path_factory.mktemp("demo") / "demos.h5"
    env = gym.make(ID, sensors="all", image_size=SIZE)
    with DemoWriter(path, image_size=SIZE) as w:
        for seed, n in EPISODES:
            w.write_episode(*record_episode(env, seed, noise=0.3, max_steps=n))
    env.close()
    with DemoDataset(path) as ds:
        eps = [ds.read_episode(e) for e in range(len(ds.episodes))]
        metas = list(ds.episodes)
    assert [m.steps for m in metas] == [n for _, n in EPISODES]
    assert metas[0].instruction == metas[2].instruction != metas[1].instruction
    return path, eps, metas


@pytest.fixture(scope="module")
def export(demo, tmp_path_factory):
    out = export_lerobot(demo[0], tmp_path_factory.mktemp("lr") / "ds", fps=FPS, heatmaps=("thermal",))
    return out


def _read_all(root, template_dir: str):
    files = sorted((root / template_dir).glob("chunk-*/file-*.parquet"))
    assert files, template_dir
    return files, pa.concat_tables([pq.read_table(f) for f in files])


def _episode_rows(root):
    return _read_all(root, "meta/episodes")[1].to_pylist()


def _decode(path):
    """Every frame of an mp4 as (N, H, W, 3) uint8, with the stream's metadata, via imageio-ffmpeg."""
    gen = imageio_ffmpeg.read_frames(str(path), pix_fmt="rgb24")
    meta = next(gen)
    W, H = meta["size"]
    frames = np.stack([np.frombuffer(b, np.uint8).reshape(H, W, 3) for b in gen])
    return frames, meta


def _pts(path) -> np.ndarray:
    """Presentation time (s) of every frame as ffmpeg's showinfo filter reports it."""
    r = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path), "-vf", "showinfo",
                        "-f", "null", "-"], capture_output=True, text=True, check=True)
    return np.array([float(t) for t in re.findall(r"pts_time:\s*([0-9.eE+-]+)", r.stderr)])


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 10 * np.log10(255.0 ** 2 / max(mse, 1e-12))


def _luma(x: np.ndarray) -> np.ndarray:
    x = x.astype(np.float64)
    return 0.299 * x[..., 0] + 0.587 * x[..., 1] + 0.114 * x[..., 2]


# ----------------------------------------------------------------------------------------------------
def test_layout_and_info_json(export, demo):
    _, eps, metas = demo
    root = export
    for rel in ("meta/info.json", "meta/stats.json", "meta/tasks.parquet", "meta/episodes/chunk-000/file-000.parquet",
                "data/chunk-000/file-000.parquet", f"videos/{VIDEO_KEY}/chunk-000/file-000.mp4"):
        assert (root / rel).is_file(), rel
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["robot_type"] == "muse_xhand" and info["fps"] == FPS
    assert info["total_episodes"] == 3 and info["total_frames"] == 30 and info["total_tasks"] == 2
    assert info["splits"] == {"train": "0:3"} and info["chunks_size"] == 1000
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    f = info["features"]
    assert list(f) == ["observation.state", "action", "expert_action", VIDEO_KEY, "observation.thermal", "stage",
                       "sensor_token", "description", "timestamp", "frame_index", "episode_index", "index",
                       "task_index"]
    assert f["observation.state"] == {"dtype": "float32", "shape": [36], "names": state_names()}
    assert f["action"] == f["expert_action"] == {"dtype": "float32", "shape": [18], "names": action_names()}
    assert f["observation.thermal"]["dtype"] == "float32" and f["observation.thermal"]["shape"] == [SIZE, SIZE]
    v = f[VIDEO_KEY]
    assert v["dtype"] == "video" and v["shape"] == [SIZE, SIZE, 3] and v["names"] == ["height", "width", "channels"]
    assert {k: v["info"][k] for k in ("video.codec", "video.pix_fmt", "video.height", "video.width", "video.fps",
                                      "is_depth_map")} == {"video.codec": "h264", "video.pix_fmt": "yuv420p",
                                                           "video.height": SIZE, "video.width": SIZE,
                                                           "video.fps": FPS, "is_depth_map": False}
    for k in ("timestamp", "stage", "frame_index", "episode_index", "index", "task_index", "description"):
        assert f[k]["shape"] == [1], k
    assert not list(root.parent.glob(".ds.partial-*"))  # built aside, moved into place


def test_frames_match_the_hdf5_exactly(export, demo):
    _, eps, metas = demo
    info = json.loads((export / "meta/info.json").read_text())
    _, table = _read_all(export, "data")
    assert table.num_rows == 30
    assert set(table.column_names) == {k for k, v in info["features"].items() if v["dtype"] != "video"}
    assert table.schema.field("observation.state").type == pa.list_(pa.float32(), 36)
    assert table.schema.field("action").type == pa.list_(pa.float32(), 18)
    assert table.schema.field("observation.thermal").type == pa.list_(pa.list_(pa.float32(), SIZE), SIZE)
    assert table.schema.field("timestamp").type == pa.float32()
    for k in ("frame_index", "episode_index", "index", "task_index", "stage"):
        assert table.schema.field(k).type == pa.int64(), k
    col = {k: table.column(k).to_numpy(zero_copy_only=False) for k in table.column_names}
    arr = lambda k: np.stack(col[k]) if col[k].dtype == object else col[k]  # noqa: E731
    state = np.asarray(table.column("observation.state").combine_chunks().flatten()).reshape(-1, 36)
    action = np.asarray(table.column("action").combine_chunks().flatten()).reshape(-1, 18)
    expert = np.asarray(table.column("expert_action").combine_chunks().flatten()).reshape(-1, 18)
    thermal = np.asarray(table.column("observation.thermal").combine_chunks().flatten().flatten())
    thermal = thermal.reshape(-1, SIZE, SIZE)
    tasks = pq.read_table(export / "meta/tasks.parquet").to_pylist()
    task_of = {r["task"]: r["task_index"] for r in tasks}
    start = 0
    for e, (rec, meta) in enumerate(zip(eps, metas)):
        T = meta.steps
        s = slice(start, start + T)
        assert np.array_equal(state[s], rec["proprio"])
        assert np.array_equal(action[s], rec["action"])
        assert np.array_equal(expert[s], rec["expert_action"])
        assert np.array_equal(thermal[s], rec["thermal"].astype(np.float32))
        assert np.array_equal(arr("stage")[s], rec["stage"])
        assert list(col["sensor_token"][s]) == [SENSOR_TOKENS[i] for i in rec["token"]]
        assert list(col["description"][s]) == list(rec["description"])
        assert np.array_equal(arr("frame_index")[s], np.arange(T))
        assert np.array_equal(arr("timestamp")[s], (np.arange(T) / FPS).astype(np.float32))
        assert set(arr("episode_index")[s]) == {e}
        assert np.array_equal(arr("index")[s], np.arange(start, start + T))
        assert set(arr("task_index")[s]) == {task_of[meta.instruction]}
        start += T
    # the executed action is the expert's plus wrist noise: both columns are there, and differ
    assert not np.array_equal(action, expert)


def test_tasks_table_and_episode_metadata(export, demo):
    _, eps, metas = demo
    t = pq.read_table(export / "meta/tasks.parquet")
    assert t.to_pylist() == [{"task_index": 0, "task": metas[0].instruction},
                             {"task_index": 1, "task": metas[1].instruction}]
    pandas_meta = json.loads(t.schema.metadata[b"pandas"])  # pd.read_parquet restores "task" as the index
    assert pandas_meta["index_columns"] == ["task"]
    rows = _episode_rows(export)
    start = 0
    for e, (row, rec, meta) in enumerate(zip(rows, eps, metas)):
        T = meta.steps
        assert row["episode_index"] == e and row["length"] == T and row["tasks"] == [meta.instruction]
        assert (row["dataset_from_index"], row["dataset_to_index"]) == (start, start + T)
        assert (row["data/chunk_index"], row["data/file_index"]) == (0, 0)
        assert (row["meta/episodes/chunk_index"], row["meta/episodes/file_index"]) == (0, 0)
        assert row[f"videos/{VIDEO_KEY}/chunk_index"] == 0 and row[f"videos/{VIDEO_KEY}/file_index"] == 0
        assert row[f"videos/{VIDEO_KEY}/from_timestamp"] == pytest.approx(start / FPS, abs=1e-9)
        assert row[f"videos/{VIDEO_KEY}/to_timestamp"] == pytest.approx((start + T) / FPS, abs=1e-9)
        assert (row["muse/env_id"], row["muse/seed"], row["muse/source_episode"]) == (meta.env_id, meta.seed, meta.key)
        # per-episode stats: numpy's on the episode's frames
        for key, x in (("observation.state", rec["proprio"]), ("action", rec["action"]),
                       ("observation.thermal", rec["thermal"].astype(np.float32)),
                       ("frame_index", np.arange(T)[:, None]), ("index", np.arange(start, start + T)[:, None])):
            x = x.astype(np.float64)
            assert np.allclose(row[f"stats/{key}/min"], x.min(0)) and np.allclose(row[f"stats/{key}/max"], x.max(0))
            assert np.allclose(row[f"stats/{key}/mean"], x.mean(0), rtol=1e-12, atol=1e-12)
            assert np.allclose(row[f"stats/{key}/std"], x.std(0), rtol=1e-9, atol=1e-12)
            assert row[f"stats/{key}/count"] == [T]
            for q, k in zip(QUANTILES, QUANTILE_KEYS):
                assert np.allclose(row[f"stats/{key}/{k}"], np.quantile(x, q, axis=0), rtol=1e-12, atol=1e-12), (key, k)
        px = rec["rgb"].reshape(-1, 3).astype(np.float64) / 255.0  # per channel over every pixel of every frame
        for k, ref in (("min", px.min(0)), ("max", px.max(0)), ("mean", px.mean(0)), ("std", px.std(0)),
                       *((k, np.quantile(px, q, axis=0)) for q, k in zip(QUANTILES, QUANTILE_KEYS))):
            got = np.asarray(row[f"stats/{VIDEO_KEY}/{k}"])
            assert got.shape == (3, 1, 1) and np.allclose(got.ravel(), ref, rtol=1e-10, atol=1e-12), k
        start += T


def test_stats_json_equals_numpy_on_the_whole_data(export, demo):
    _, eps, metas = demo
    stats = json.loads((export / "meta/stats.json").read_text())
    cat = lambda k: np.concatenate([r[k] for r in eps]).astype(np.float64)  # noqa: E731
    lens = [m.steps for m in metas]
    data = {"observation.state": cat("proprio"), "action": cat("action"), "expert_action": cat("expert_action"),
            "observation.thermal": cat("thermal"), "stage": cat("stage")[:, None],
            "frame_index": np.concatenate([np.arange(n) for n in lens])[:, None].astype(np.float64),
            "timestamp": np.concatenate([(np.arange(n) / FPS).astype(np.float32) for n in lens])[:, None].astype(float),
            "episode_index": np.repeat(np.arange(3), lens)[:, None].astype(np.float64),
            "index": np.arange(30)[:, None].astype(np.float64)}
    data[VIDEO_KEY] = np.concatenate([r["rgb"] for r in eps]).reshape(-1, 3).astype(np.float64) / 255.0
    assert set(stats) == set(data) | {"task_index"}
    for key, x in data.items():
        st = stats[key]
        shape = (3, 1, 1) if key == VIDEO_KEY else x.shape[1:]
        for k, ref in (("min", x.min(0)), ("max", x.max(0)), ("mean", x.mean(0)), ("std", x.std(0))):
            got = np.asarray(st[k])
            assert got.shape == shape, (key, k)
            assert np.allclose(got.reshape(ref.shape), ref, rtol=1e-9, atol=1e-12), (key, k)
        assert st["count"] == [30]
        # LeRobot's rule: each quantile is the count-weighted mean of the episodes' exact (numpy) quantiles
        parts = np.split(x, np.cumsum(lens)[:-1]) if key != VIDEO_KEY else \
            [r["rgb"].reshape(-1, 3).astype(np.float64) / 255.0 for r in eps]
        for q, k in zip(QUANTILES, QUANTILE_KEYS):
            ref = sum(n * np.quantile(part, q, axis=0) for n, part in zip(lens, parts)) / sum(lens)
            got = np.asarray(st[k])
            assert got.shape == shape, (key, k)
            assert np.allclose(got.reshape(ref.shape), ref, rtol=1e-12, atol=1e-12), (key, k)


def test_aggregation_is_lerobots_count_weighted_rule_on_synthetic_episodes():
    """aggregate_stats on three synthetic episodes of unequal length (a (T, 4) float feature, an integer
    one, RGB frames) against numpy on the pooled data (min, max, mean, std, count) and, for the quantiles,
    the count-weighted mean of each episode's numpy quantile written out here: LeRobot's rule, which differs
    from the pooled quantile and from the lowest / highest episode quantile on this data."""
    rng = np.random.default_rng(0)
    lens = (3, 11, 40)
    floats = [rng.normal(loc=4.0 * e, scale=1.0 + e, size=(n, 4)) for e, n in enumerate(lens)]
    ints = [rng.integers(-5 + 10 * e, 5 + 10 * e, size=n) for e, n in enumerate(lens)]
    frames = [rng.integers(60 * e, 60 * e + 100, size=(n, 6, 8, 3)).astype(np.uint8) for e, n in enumerate(lens)]
    cases = [(floats, [frame_stats(x) for x in floats], lambda x: x),
             (ints, [frame_stats(x) for x in ints], lambda x: x.astype(np.float64)[:, None]),
             (frames, [video_stats(x) for x in frames], lambda x: x.reshape(-1, 3).astype(np.float64) / 255.0)]
    for raw, per_episode, flat in cases:
        agg = aggregate_stats(per_episode)
        pooled = np.concatenate([flat(x) for x in raw])
        shape = agg["mean"].shape
        assert agg["count"].tolist() == [sum(lens)] and agg["count"].dtype == np.int64
        for k, ref in (("min", pooled.min(0)), ("max", pooled.max(0)), ("mean", pooled.mean(0)),
                       ("std", pooled.std(0))):
            assert agg[k].shape == shape and np.allclose(agg[k].ravel(), ref, rtol=1e-12, atol=1e-12), k
        for q, k in zip(QUANTILES, QUANTILE_KEYS):
            weighted = np.zeros(pooled.shape[1])
            for x, n in zip(raw, lens):
                weighted += n * np.quantile(flat(x), q, axis=0)
            weighted /= sum(lens)
            assert agg[k].shape == shape and np.allclose(agg[k].ravel(), weighted, rtol=1e-12, atol=1e-12), k
            # neither the pooled quantile nor the old envelope (lowest q01 ... highest q99) of the episodes'
            envelope = np.stack([s[k].ravel() for s in per_episode])
            envelope = envelope.min(0) if q <= 0.5 else envelope.max(0)
            assert not np.allclose(agg[k].ravel(), envelope), k
            assert not np.allclose(agg[k].ravel(), np.quantile(pooled, q, axis=0)), k
    # the module docstring's example: all-0 and all-1 episodes of equal length give q01 = q99 = 0.5
    agg = aggregate_stats([frame_stats(np.zeros(10)), frame_stats(np.ones(10))])
    assert [agg[k].tolist() for k in QUANTILE_KEYS] == [[0.5]] * 5
    assert (agg["min"].tolist(), agg["max"].tolist(), agg["mean"].tolist(), agg["std"].tolist()) == \
        ([0], [1], [0.5], [0.5])
    with pytest.raises(ValueError, match="at least one episode"):
        aggregate_stats([])


def test_video_frames_are_the_hdf5_frames_within_h264_loss(export, demo):
    """h264 is lossy, and yuv420p stores colour at half resolution: on these 64 px renders that alone caps an
    RGB frame at about 29 dB PSNR (29.4 dB losslessly), while luma (full resolution) stays above 40 dB at
    crf 15. So: luma PSNR > 35 dB and RGB mean abs error < 6 / PSNR > 26 dB per frame, and each decoded
    frame is nearer its own HDF5 frame than the next one (no frame dropped, added or shifted)."""
    _, eps, metas = demo
    rows = _episode_rows(export)
    frames, meta = _decode(export / f"videos/{VIDEO_KEY}/chunk-000/file-000.mp4")
    assert frames.shape == (30, SIZE, SIZE, 3)
    assert meta["fps"] == FPS and tuple(meta["size"]) == (SIZE, SIZE) and meta["codec"].startswith("h264")
    assert meta["pix_fmt"].startswith("yuv420p")
    pts = _pts(export / f"videos/{VIDEO_KEY}/chunk-000/file-000.mp4")
    assert np.allclose(pts, np.arange(30) / FPS, atol=1e-4)  # LeRobot's decoders check timestamps to 1e-4 s
    for row, rec in zip(rows, eps):
        first = round(row[f"videos/{VIDEO_KEY}/from_timestamp"] * FPS)
        dec = frames[first:first + row["length"]]
        for t, (d, ref) in enumerate(zip(dec, rec["rgb"])):
            assert _psnr(_luma(d), _luma(ref)) > 35, t
            assert np.abs(d.astype(float) - ref).mean() < 6 and _psnr(d, ref) > 26, t
            if t + 1 < len(dec) and _psnr(_luma(rec["rgb"][t + 1]), _luma(ref)) < 35:
                assert _psnr(_luma(d), _luma(ref)) > _psnr(_luma(d), _luma(rec["rgb"][t + 1])), t


def test_yuv444_expert_action_and_file_rotation(demo, tmp_path):
    """Tiny file limits: each episode opens the next file (chunks of 2 files), in data, videos and episode
    metadata alike, and the metadata points at them; yuv444p keeps colour: RGB PSNR > 35 dB, MAE < 3."""
    _, eps, metas = demo
    out = export_lerobot(demo[0], tmp_path / "rot", fps=FPS, action="expert", pix_fmt="yuv444p",
                         data_file_mb=1e-9, video_file_mb=1e-9, chunks_size=2)
    info = json.loads((out / "meta/info.json").read_text())
    assert "executed_action" in info["features"] and "expert_action" not in info["features"]
    assert info["features"][VIDEO_KEY]["info"]["video.pix_fmt"] == "yuv444p"
    locs = [(0, 0), (0, 1), (1, 0)]
    rows = _episode_rows(out)
    for e, (row, rec, loc) in enumerate(zip(rows, eps, locs)):
        assert (row["data/chunk_index"], row["data/file_index"]) == loc
        assert (row[f"videos/{VIDEO_KEY}/chunk_index"], row[f"videos/{VIDEO_KEY}/file_index"]) == loc
        assert (row["meta/episodes/chunk_index"], row["meta/episodes/file_index"]) == loc
        assert row[f"videos/{VIDEO_KEY}/from_timestamp"] == 0.0
        data = pq.read_table(out / info["data_path"].format(chunk_index=loc[0], file_index=loc[1]))
        assert data.column("episode_index").to_pylist() == [e] * metas[e].steps
        act = np.asarray(data.column("action").combine_chunks().flatten()).reshape(-1, 18)
        exe = np.asarray(data.column("executed_action").combine_chunks().flatten()).reshape(-1, 18)
        assert np.array_equal(act, rec["expert_action"]) and np.array_equal(exe, rec["action"])
        video = out / info["video_path"].format(video_key=VIDEO_KEY, chunk_index=loc[0], file_index=loc[1])
        frames, meta = _decode(video)
        assert meta["pix_fmt"].startswith("yuv444p") and len(frames) == metas[e].steps
        for t, (d, ref) in enumerate(zip(frames, rec["rgb"])):
            assert _psnr(d, ref) > 35 and np.abs(d.astype(float) - ref).mean() < 3, (e, t)


# ----------------------------------------------------------------------------------------------------
def _usage_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as ex:
        main(argv)
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1 and lines[0].startswith("muse-bench export: error: "), err
    assert err.strip().splitlines()[-1] == lines[0]
    return lines[0]


def test_cli_writes_a_dataset_and_replaces_an_earlier_export(demo, tmp_path, capsys):
    out = tmp_path / "cli"
    main(["--format", "lerobot", "--data", str(demo[0]), "--out", str(out), "--fps", str(FPS)])
    assert "3 episodes, 30 frames, 2 tasks" in capsys.readouterr().out
    msg = _usage_error(capsys, ["--format", "lerobot", "--data", str(demo[0]), "--out", str(out)])
    assert "not empty" in msg and "--overwrite" in msg
    main(["--format", "lerobot", "--data", str(demo[0]), "--out", str(out), "--overwrite", "--heatmaps", "all"])
    info = json.loads((out / "meta/info.json").read_text())
    assert {"observation.thermal", "observation.acoustic", "observation.mmwave"} <= set(info["features"])


def test_cli_usage_errors(demo, tmp_path, capsys, monkeypatch):
    good = ["--data", str(demo[0]), "--out", str(tmp_path / "x")]
    assert "no such demonstration file" in _usage_error(
        capsys, ["--format", "lerobot", "--data", str(tmp_path / "missing.h5"), "--out", str(tmp_path / "o")])
    bad = tmp_path / "corrupt.h5"
    bad.write_bytes(b"not a demonstration file\n" * 64)
    assert "not an HDF5 file" in _usage_error(capsys, ["--data", str(bad), "--out", str(tmp_path / "o")])
    bad.write_bytes(demo[0].read_bytes()[:4096])  # truncated
    assert "truncated or corrupt" in _usage_error(capsys, ["--data", str(bad), "--out", str(tmp_path / "o")])
    assert "unknown --format 'rlds'" in _usage_error(capsys, ["--format", "rlds", *good])
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    assert "--overwrite" in _usage_error(capsys, ["--data", str(demo[0]), "--out", str(other)])
    msg = _usage_error(capsys, ["--data", str(demo[0]), "--out", str(other), "--overwrite"])
    assert "not an earlier export" in msg and (other / "notes.txt").read_text() == "keep me"
    assert "unknown heatmaps" in _usage_error(capsys, [*good, "--heatmaps", "sonar"])
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as if not installed
    msg = _usage_error(capsys, good)
    assert "pyarrow" in msg and "pip install -e '.[lerobot]'" in msg
    assert not (tmp_path / "x").exists() and not (tmp_path / "o").exists()


def test_cli_dispatcher_runs_the_export(demo, tmp_path, capsys):
    from benchmarks import cli

    cli.main(["export", "--format", "lerobot", "--data", str(demo[0]), "--out", str(tmp_path / "d")])
    assert (tmp_path / "d/meta/info.json").is_file() and "30 frames" in capsys.readouterr().out
    with pytest.raises(SystemExit) as ex:
        cli.main(["export", "--format", "rlds", "--data", str(demo[0]), "--out", str(tmp_path / "e")])
    assert ex.value.code == 2 and "muse-bench export: error: unknown --format" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------------
# LeRobot's own dataset code, in its own interpreter
LEROBOT_PYTHON = "MUSE_LEROBOT_PYTHON"
READER = Path(__file__).with_name("lerobot_reader.py")
FFMPEG_DEBS = "libavcodec59 libavformat59 libavutil57 libavdevice59 libavfilter8 libswscale6 libswresample4"


def _run_reader(python: str, *args: str, tmp: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_HOME=str(tmp / "hf_home"), OMP_NUM_THREADS="1")
    return subprocess.run([python, str(READER), *args], capture_output=True, text=True, timeout=timeout, env=env,
                          check=False)


@pytest.fixture(scope="module")
def lerobot_python(tmp_path_factory) -> tuple[str, dict]:
    """The interpreter with LeRobot's dataset code (``$MUSE_LEROBOT_PYTHON``, else this one) and its probe
    ({"package", "torchcodec"}); a skip that says why where neither imports it."""
    tmp = tmp_path_factory.mktemp("lerobot_probe")
    named = os.environ.get(LEROBOT_PYTHON, "").strip()
    python = named or sys.executable
    where = f"${LEROBOT_PYTHON}={named}" if named else f"${LEROBOT_PYTHON} is unset and this interpreter"
    if named and not (os.path.isfile(named) and os.access(named, os.X_OK)):
        pytest.skip(f"{where} is not an executable file (README '### LeRobot' builds one)")
    r = _run_reader(python, "--probe", tmp=tmp)
    if r.returncode != 0:
        why = (r.stderr.strip().splitlines() or [f"exit {r.returncode}"])[-1]
        pytest.skip(f"{where} cannot read a LeRobotDataset: {why} (README '### LeRobot' gives the recipe)")
    return python, json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["torchcodec", "pyav"])
def test_lerobot_dataset_reads_the_export(lerobot_python, backend, export, demo, tmp_path):
    """``LeRobotDataset(repo_id, root=export)`` in LeRobot's interpreter gives back the HDF5: counts, fps,
    features, tasks, episode boundaries, every item's numbers and strings exactly, its RGB frames exactly as
    FFmpeg decodes the mp4 (and so within the h264 loss of the HDF5), ``delta_timestamps`` windows padded at
    the episode ends as LeRobot pads them, and stats.json equal to the library's ``aggregate_stats`` over the
    episodes' stats, quantiles included."""
    python, probe = lerobot_python
    if backend == "torchcodec" and probe["torchcodec"]:
        pytest.skip(f"torchcodec cannot load FFmpeg here ({probe['torchcodec']}): apt-get install {FFMPEG_DEBS}")
    r = _run_reader(python, str(export), str(tmp_path / "read"), "--video-backend", backend, tmp=tmp_path)
    assert r.returncode == 0, f"{probe['package']} could not read the export:\n{r.stderr[-3000:]}"
    _, eps, metas = demo
    read = json.loads((tmp_path / "read/read.json").read_text())
    z = np.load(tmp_path / "read/items.npz", allow_pickle=False)
    info = json.loads((export / "meta/info.json").read_text())
    stats = json.loads((export / "meta/stats.json").read_text())
    lens = [m.steps for m in metas]
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
    N = sum(lens)
    assert read["video_backend"] == backend
    assert (read["len"], read["num_frames"], read["num_episodes"], read["fps"]) == (N, N, 3, FPS)
    assert read["features"] == info["features"] and read["camera_keys"] == [VIDEO_KEY]
    assert read["total_tasks"] == 2
    assert read["tasks"] == {metas[0].instruction: 0, metas[1].instruction: 1}
    assert read["episodes"] == [{"episode_index": e, "length": n, "tasks": [m.instruction], "from": int(a),
                                 "to": int(a) + n} for e, (n, m, a) in enumerate(zip(lens, metas, starts))]
    # every item, against the HDF5
    cat = lambda k: np.concatenate([rec[k] for rec in eps])  # noqa: E731
    frame = np.concatenate([np.arange(n) for n in lens])
    item = lambda k: z[f"item/{k}"]  # noqa: E731
    for k, ref in (("observation.state", cat("proprio")), ("action", cat("action")),
                   ("expert_action", cat("expert_action")), ("observation.thermal", cat("thermal").astype(np.float32)),
                   ("stage", cat("stage").astype(np.int64)), ("frame_index", frame), ("index", np.arange(N)),
                   ("episode_index", np.repeat(np.arange(3), lens)), ("timestamp", (frame / FPS).astype(np.float32)),
                   ("task_index", np.array([{0: 0, 1: 1, 2: 0}[e] for e in np.repeat(np.arange(3), lens)]))):
        assert item(k).dtype == ref.dtype and np.array_equal(item(k), ref), k
    assert list(item("task")) == [metas[e].instruction for e in np.repeat(np.arange(3), lens)]
    assert list(item("sensor_token")) == [SENSOR_TOKENS[i] for i in cat("token")]
    assert list(item("description")) == list(cat("description"))
    rgb = item(VIDEO_KEY)
    assert rgb.shape == (N, 3, SIZE, SIZE) and rgb.dtype == np.float32
    decoded, _ = _decode(export / f"videos/{VIDEO_KEY}/chunk-000/file-000.mp4")
    assert np.abs(rgb.transpose(0, 2, 3, 1) * 255 - decoded).max() < 1e-3  # FFmpeg's own frames
    for t, (d, ref) in enumerate(zip(decoded, cat("rgb"))):
        assert _psnr(_luma(d), _luma(ref)) > 35 and _psnr(d, ref) > 26, t
    # delta_timestamps: LeRobot clamps each window to the episode and flags the frames outside it
    delta = lambda k: z[f"delta/{k}"]  # noqa: E731
    for key, src in (("action", item("action")), ("observation.state", item("observation.state")),
                     (VIDEO_KEY, rgb)):
        offsets = np.asarray(read["delta_frames"][key])
        got, pad = delta(key), delta(f"{key}_is_pad")
        assert got.shape == (N, len(offsets), *src.shape[1:]) and pad.shape == (N, len(offsets)), key
        for i in range(N):
            e = int(np.searchsorted(starts, i, side="right")) - 1
            want = frame[i] + offsets
            assert np.array_equal(pad[i], (want < 0) | (want >= lens[e])), (key, i)
            assert np.array_equal(got[i], src[starts[e] + np.clip(want, 0, lens[e] - 1)]), (key, i)
        assert pad.any() and not pad.all(), key
    # stats: what LeRobot loaded is stats.json; the library's aggregate_stats over the episodes' stats gives it
    assert read["meta_stats"] == stats
    agg = read["aggregate_stats"]
    assert set(agg) == set(stats)
    for key, st in stats.items():
        assert set(agg[key]) == set(st), key
        for k, v in st.items():
            assert np.allclose(agg[key][k], v, rtol=1e-12, atol=0), (key, k)


# ----------------------------------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")  # check_env on a wrapper: meant
@pytest.mark.parametrize("image", ["chw_float32", "hwc_uint8"])
def test_wrapper_keys_spaces_and_step(image):
    make = lambda: gym.make(ID, sensors=("thermal", "mmwave"), image_size=32)  # noqa: E731
    env, plain = LeRobotObservation(make(), image=image), make()
    space = env.observation_space
    assert set(space.spaces) == {"observation.state", VIDEO_KEY, "observation.thermal", "observation.mmwave", "task"}
    rgb_space = space[VIDEO_KEY]
    if image == "chw_float32":
        assert rgb_space.shape == (3, 32, 32) and rgb_space.dtype == np.float32
        assert rgb_space.low.min() == 0.0 and rgb_space.high.max() == 1.0
    else:
        assert rgb_space.shape == (32, 32, 3) and rgb_space.dtype == np.uint8
    assert space["observation.state"].shape == (36,) and space["observation.state"].dtype == np.float32
    assert space["observation.state"] == plain.observation_space["proprio"]
    assert isinstance(space["task"], gym.spaces.Text)
    a = env.action_space.sample()
    for obs, raw in ((env.reset(seed=0)[0], plain.reset(seed=0)[0]), (env.step(a)[0], plain.step(a)[0])):
        assert space.contains(obs)
        assert obs["task"] == raw["instruction"] and isinstance(obs["task"], str)
        assert np.array_equal(obs["observation.state"], raw["proprio"])
        if image == "hwc_uint8":
            assert np.array_equal(obs[VIDEO_KEY], raw["rgb"])
        else:
            assert np.array_equal(obs[VIDEO_KEY], raw["rgb"].transpose(2, 0, 1).astype(np.float32) / 255)
        for s in ("thermal", "mmwave"):
            assert np.array_equal(obs[f"observation.{s}"], raw[s])
    check_env(env, skip_render_check=True)
    again = gym.make(env.spec)  # the spec records the wrapper and its argument
    assert isinstance(again, LeRobotObservation) and again.image == image
    assert again.observation_space == space
    for e in (env, plain, again):
        e.close()


def test_wrapper_matches_the_export_keys_and_refuses_other_envs(export):
    info = json.loads((export / "meta/info.json").read_text())
    env = LeRobotObservation(gym.make(ID, sensors=("thermal",), image_size=SIZE), image="hwc_uint8")
    obs, _ = env.reset(seed=0)
    for k in ("observation.state", VIDEO_KEY, "observation.thermal"):
        assert list(np.shape(obs[k])) == info["features"][k]["shape"], k
    env.close()
    with pytest.raises(ValueError, match="image="):
        LeRobotObservation(gym.make(ID, image_size=32), image="chw_uint8")
    with pytest.raises(ValueError, match="Dict observation space"):
        LeRobotObservation(gym.make("CartPole-v1"))
