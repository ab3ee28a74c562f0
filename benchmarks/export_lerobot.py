"""Export a demonstration file (``muse_envs/episodes/demos.py`` HDF5) as a LeRobotDataset folder (codebase v3.0).

    muse-bench export --format lerobot --data data/demos.h5 --out exports/demos_lerobot [--fps 20] [--overwrite]

The ``lerobot`` package is not a dependency (it needs an older torch than the project's): this writes its
on-disk format with pyarrow (``pip install -e ".[lerobot]"``) and imageio-ffmpeg, so that
``LeRobotDataset(repo_id, root=OUT)`` reads the folder like one it recorded, in a venv of its own (README
"### LeRobot": lerobot 0.4.4 with torch 2.9.1, ``tests/lerobot_requirements.txt``; checked by the slow
``tests/test_lerobot.py::test_lerobot_dataset_reads_the_export``). One HDF5 episode is one LeRobot episode,
step t is frame t::

    OUT/meta/info.json                    codebase_version "v3.0", robot_type, fps, features (dtype, shape,
                                          names; the video's codec, size, pixel format), total_episodes /
                                          total_frames / total_tasks, chunks_size, file size limits,
                                          data_path / video_path templates, splits {"train": "0:N"}
    OUT/meta/stats.json                   per feature: min, max, mean, std, count, q01 q10 q50 q90 q99
    OUT/meta/tasks.parquet                task (the instruction, the pandas index) -> task_index
    OUT/meta/episodes/chunk-000/file-000.parquet   a row per episode: episode_index, tasks, length,
                                          data/chunk_index, data/file_index, dataset_from_index,
                                          dataset_to_index, videos/<key>/{chunk_index, file_index,
                                          from_timestamp, to_timestamp}, stats/<feature>/<stat>,
                                          meta/episodes/{chunk_index, file_index}, and muse/* (the source
                                          episode key, env ID, seed, sub-task, success, noise)
    OUT/data/chunk-000/file-000.parquet   a row per frame, a row group per episode, episodes back to back
    OUT/videos/observation.images.rgb/chunk-000/file-000.mp4   the episodes' frames back to back

Files grow to about ``data_files_size_in_mb`` (100) / ``video_files_size_in_mb`` (200), then the next
``file-XXX`` starts (``chunks_size`` = 1000 files a chunk), as LeRobot does; an episode never spans two
files. Only one episode is in memory at a time.

Keys (a frame = one step; ``names`` in info.json label every dimension):

| key                     | dtype, shape         | from the HDF5 episode                                        |
|-------------------------|----------------------|--------------------------------------------------------------|
| observation.state       | float32 (36,)        | proprio: wrist + finger joint positions, then velocities     |
| action                  | float32 (18,)        | action, the executed one (``--action expert``: expert_action) |
| expert_action           | float32 (18,)        | the expert's clean (DART) label (``executed_action`` with     |
|                         |                      | ``--action expert``); not ``action.*``: LeRobot would take    |
|                         |                      | any key starting with "action" for a second policy output    |
| observation.images.rgb  | video (H, W, 3)      | rgb, as h264 mp4 (below)                                     |
| observation.<sensor>    | float32 (H, W)       | ``--heatmaps``: the float16 heatmap, physical units           |
| stage                   | int64 (1,)           | stage index (a label; no "observation." prefix, so policies   |
| sensor_token            | string (1,)          | the stage's token, "<None>" / "<Thermal>" / ... ignore them)  |
| description             | string (1,)          | the stage target's description                               |
| timestamp               | float32 (1,)         | frame_index / fps                                            |
| frame_index, episode_index, index, task_index | int64 (1,) | t; the episode; the frame over the dataset; the task  |

The task of every frame is the episode's instruction (``tasks.parquet``; an instruction shared by several
episodes is one task). Left in the HDF5: the segmenter's mask, target_px and wrist_target (training-only
labels), and by default the heatmaps: as float32 (what a LeRobot policy normalises) they are 16 KB a frame
each at 64 px against about 0.5 KB for the video frame, and LeRobot gives every ``observation.*`` key
to its policies as a state input (so a policy would take a (H, W) "state"); ``--heatmaps all`` adds them.

Video: libx264, ``-crf 15``, GOP 2 (LeRobot's own ``g=2``: any frame decodes from the key frame before it),
no B-frames (presentation time = frame_index / fps exactly, which LeRobot's decoders check to 1e-4 s),
pixel format yuv420p (default: what every decoder, the Hub's viewer and NVDEC take) or ``--pix-fmt
yuv444p``. At 64 px yuv420p halves the chroma resolution, which bounds an RGB frame's PSNR against the
HDF5 at about 29 dB even losslessly (its luma stays above 40 dB at crf 15); yuv444p keeps about 38 dB
(crf 15) but plays only in FFmpeg-based decoders (PyAV, torchcodec on the CPU). Frame sizes must be even.

Stats as LeRobot computes them: per episode over the episode's frames (numbers: per dimension; the video:
per channel, shape (3, 1, 1), of the source frames scaled to [0, 1]; heatmaps: per pixel), exact (the
quantiles are numpy's linear ones). stats.json combines the episodes as the released LeRobot's
``aggregate_stats`` does (``lerobot`` 0.4.0 to 0.6.1, ``lerobot-dataset`` 0.4.4), in its arithmetic order:
min and max over the episodes, count summed, mean count-weighted, std from the count-weighted variances and
the means' spread (the pooled population std, exact), and each quantile q01 ... q99 the count-weighted mean
of the episodes' quantiles, which is not the pooled quantile (two equally long episodes, one all 0 and one
all 1, aggregate to q01 = q99 = 0.5, where the pooled data has q01 = 0 and q99 = 1). LeRobot's main branch
after 0.6.1 (commit 31fedfd, in no release up to 0.6.1) keeps the lowest episode q01 / q10 / q50 and the
highest q90 / q99 instead; the per-episode quantiles are in the episodes parquet (``stats/<feature>/q01``
...) for either rule.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from muse_envs.episodes.demos import ACTION_DIM, PROPRIO_DIM, SENSORS, DemoDataError, DemoDataset

CODEBASE_VERSION = "v3.0"
ROBOT_TYPE = "muse_xhand"  # the 6-DoF position-controlled wrist carrying the 12-DoF XHand
FORMATS = ("lerobot",)
VIDEO_KEY = "observation.images.rgb"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TASKS_PATH = "meta/tasks.parquet"
CHUNKS_SIZE = 1000  # files per chunk-XXX folder
DATA_FILE_MB = 100
VIDEO_FILE_MB = 200
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)
PIX_FMTS = ("yuv420p", "yuv444p")
DEFAULT_CRF = 15
GOP = 2
PRESET = "medium"
PYARROW_HINT = "pip install -e '.[lerobot]' (or pip install 'pyarrow>=15')"


class ExportError(ValueError):
    """An export that cannot run as asked (the output folder, the options); the message says what to change."""


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as e:
        raise ImportError(f"the LeRobot export writes parquet with pyarrow, which is not installed: "
                          f"{PYARROW_HINT}") from e
    return pa, pq


def state_names() -> list[str]:
    """Names of the 36 proprio dimensions: each wrist and finger joint's position, then its velocity."""
    from muse_envs.robot.hand import FINGER_JOINTS, WRIST_JOINTS

    joints = WRIST_JOINTS + FINGER_JOINTS
    names = [f"{j}.pos" for j in joints] + [f"{j}.vel" for j in joints]
    assert len(names) == PROPRIO_DIM
    return names


def action_names() -> list[str]:
    """Names of the 18 action dimensions (``muse_envs/robot/hand.py``): wrist deltas, finger targets."""
    from muse_envs.robot.hand import FINGER_JOINTS

    names = ["wrist_dx", "wrist_dy", "wrist_dz", "wrist_dyaw", "wrist_dpitch", "wrist_droll"]
    names += [f"{j}.target" for j in FINGER_JOINTS]
    assert len(names) == ACTION_DIM
    return names


def _scalar(dtype: str) -> dict:
    return {"dtype": dtype, "shape": [1], "names": None}


def lerobot_features(image_size: tuple[int, int], fps: int, heatmaps: Sequence[str] = (), action: str = "executed",
                     pix_fmt: str = "yuv420p", crf: int = DEFAULT_CRF) -> dict[str, dict]:
    """The ``features`` of info.json for an export (module docstring's table), in column order."""
    H, W = image_size
    extra = "expert_action" if action == "executed" else "executed_action"
    vec = {"dtype": "float32", "shape": [ACTION_DIM], "names": action_names()}
    f: dict[str, dict] = {
        "observation.state": {"dtype": "float32", "shape": [PROPRIO_DIM], "names": state_names()},
        "action": dict(vec),
        extra: dict(vec),
        VIDEO_KEY: {"dtype": "video", "shape": [H, W, 3], "names": ["height", "width", "channels"],
                    "info": {"video.height": H, "video.width": W, "video.codec": "h264", "video.pix_fmt": pix_fmt,
                             "video.is_depth_map": False, "video.fps": int(fps), "video.channels": 3,
                             "video.g": GOP, "video.crf": int(crf), "video.preset": PRESET, "has_audio": False,
                             "is_depth_map": False}},
    }
    for s in heatmaps:
        f[f"observation.{s}"] = {"dtype": "float32", "shape": [H, W], "names": ["height", "width"]}
    f["stage"] = _scalar("int64")
    f["sensor_token"] = _scalar("string")
    f["description"] = _scalar("string")
    f["timestamp"] = _scalar("float32")
    for k in ("frame_index", "episode_index", "index", "task_index"):
        f[k] = _scalar("int64")
    return f


# ----------------------------------------------------------------------------------------------------
# statistics
def _quantiles_from_counts(counts: np.ndarray, qs: Sequence[float]) -> np.ndarray:
    """numpy's linear quantiles of integer data 0..len(counts)-1 given each value's count."""
    n = int(counts.sum())
    cum = np.cumsum(counts)
    out = []
    for q in qs:
        h = (n - 1) * q
        lo = int(np.floor(h))
        hi = min(lo + 1, n - 1)
        a = np.searchsorted(cum, lo, side="right")  # value of the lo-th order statistic (0-based)
        b = np.searchsorted(cum, hi, side="right")
        out.append(a + (h - lo) * (b - a))
    return np.asarray(out, dtype=np.float64)


def frame_stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """Stats of one episode's numeric feature ``x`` (T, ...) over its T frames: per dimension (a scalar
    feature (T,) gives shape (1,)); min / max keep the dtype's kind (int64 or float64), the rest float64."""
    x = np.asarray(x)
    if x.ndim == 1:
        x = x[:, None]
    kind = np.int64 if np.issubdtype(x.dtype, np.integer) else np.float64
    xf = x.astype(np.float64)
    st = {"min": x.min(axis=0).astype(kind), "max": x.max(axis=0).astype(kind), "mean": xf.mean(axis=0),
          "std": xf.std(axis=0), "count": np.array([len(x)], dtype=np.int64)}
    qv = np.quantile(xf, QUANTILES, axis=0)
    for k, v in zip(QUANTILE_KEYS, qv):
        st[k] = v
    return st


def video_stats(frames: np.ndarray) -> dict[str, np.ndarray]:
    """Stats of one episode's RGB frames (T, H, W, 3) uint8 per channel, scaled to [0, 1], shape (3, 1, 1)
    (``count``: the number of frames), exact: from each channel's 256-bin histogram."""
    mins, maxs, means, stds, qs = [], [], [], [], []
    levels = np.arange(256, dtype=np.float64)
    for c in range(frames.shape[-1]):
        counts = np.bincount(frames[..., c].ravel(), minlength=256).astype(np.float64)
        n = counts.sum()
        nz = np.flatnonzero(counts)
        mean = (counts * levels).sum() / n
        mins.append(nz[0])
        maxs.append(nz[-1])
        means.append(mean)
        stds.append(np.sqrt(max((counts * (levels - mean) ** 2).sum() / n, 0.0)))
        qs.append(_quantiles_from_counts(counts, QUANTILES))
    col = lambda v: (np.asarray(v, dtype=np.float64) / 255.0).reshape(3, 1, 1)  # noqa: E731
    st = {"min": col(mins), "max": col(maxs), "mean": col(means), "std": col(stds),
          "count": np.array([len(frames)], dtype=np.int64)}
    qs = np.asarray(qs)  # (3, n_quantiles)
    for i, k in enumerate(QUANTILE_KEYS):
        st[k] = col(qs[:, i])
    return st


def aggregate_stats(per_episode: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """One feature's dataset stats from its episodes' (module docstring), as LeRobot's
    ``aggregate_feature_stats`` combines them (0.4.0 to 0.6.1): min / max over the episodes, count summed,
    mean and every quantile the count-weighted mean of the episodes', std the pooled population std."""
    if not per_episode:
        raise ValueError("aggregate_stats needs the stats of at least one episode")
    counts = np.stack([np.asarray(s["count"]) for s in per_episode])  # (N, 1)
    total = counts.sum(axis=0)  # (1,)
    means = np.stack([s["mean"] for s in per_episode])
    w = counts.reshape(counts.shape + (1,) * (means.ndim - counts.ndim))  # counts broadcast over a feature's dims
    mean = (means * w).sum(axis=0) / total
    var = ((np.stack([s["std"] for s in per_episode]) ** 2 + (means - mean) ** 2) * w).sum(axis=0) / total
    out = {"min": np.min(np.stack([s["min"] for s in per_episode]), axis=0),
           "max": np.max(np.stack([s["max"] for s in per_episode]), axis=0),
           "mean": mean, "std": np.sqrt(var), "count": total.astype(np.int64)}
    for k in QUANTILE_KEYS:
        out[k] = (np.stack([s[k] for s in per_episode]) * w).sum(axis=0) / total
    return out


def _jsonable(stats: dict[str, dict[str, np.ndarray]]) -> dict:
    return {key: {k: np.asarray(v).tolist() for k, v in st.items()} for key, st in stats.items()}


# ----------------------------------------------------------------------------------------------------
# writers
def _next_file(chunk: int, file: int, chunks_size: int) -> tuple[int, int]:
    return (chunk + 1, 0) if file + 1 >= chunks_size else (chunk, file + 1)


class _Shards:
    """Where the next episode goes: the current file, or the next one once the current would pass
    ``limit_bytes`` (estimated from its bytes per row so far). A file always takes its first episode."""

    def __init__(self, root: Path, template: str, limit_bytes: float, chunks_size: int, **fmt: str):
        self.root, self.template, self.limit, self.chunks_size, self.fmt = root, template, limit_bytes, chunks_size, fmt
        self.loc = (0, 0)
        self.rows = 0  # rows (frames or episodes) in the current file

    def path(self, loc: tuple[int, int] | None = None) -> Path:
        c, f = loc or self.loc
        return self.root / self.template.format(chunk_index=c, file_index=f, **self.fmt)

    def place(self, n_rows: int) -> tuple[int, int]:
        """The (chunk, file) of the next ``n_rows`` rows (a new file if the current one would pass the limit;
        at least a byte a row is assumed, as an encoder may not have flushed anything yet)."""
        if self.rows > 0:
            size = self.size()
            if size + max(size / self.rows, 1.0) * n_rows > self.limit:
                self.close()
                self.loc = _next_file(*self.loc, self.chunks_size)
                self.rows = 0
        if self.rows == 0:
            self.path().parent.mkdir(parents=True, exist_ok=True)
            self.open()
        self.rows += n_rows
        return self.loc

    def size(self) -> int:
        p = self.path()
        return p.stat().st_size if p.exists() else 0

    def open(self) -> None:
        """Start the current file (the subclasses' writers)."""

    def close(self) -> None:
        """Finish the current file."""


class _ParquetShards(_Shards):
    def __init__(self, *args: Any, **kw: Any):
        super().__init__(*args, **kw)
        self.writer = None
        self.schema = None

    def open(self) -> None:
        self.writer = None  # made at the first table (its schema)

    def write(self, table) -> None:
        _, pq = _pyarrow()
        if self.schema is None:
            self.schema = table.schema
        table = table.cast(self.schema)
        if self.writer is None:
            self.writer = pq.ParquetWriter(self.path(), self.schema, compression="snappy")
        self.writer.write_table(table, row_group_size=max(len(table), 1))  # a row group per episode

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class _VideoShards(_Shards):
    """Consecutive episodes' frames into one mp4 per file; ``from_timestamp`` = frames before / fps."""

    def __init__(self, *args: Any, fps: int, size: tuple[int, int], pix_fmt: str, crf: int, **kw: Any):
        super().__init__(*args, **kw)
        self.fps, self.size_hw, self.pix_fmt, self.crf = fps, size, pix_fmt, crf
        self.gen = None
        self.frames = 0  # frames in the current file

    def open(self) -> None:
        import imageio_ffmpeg

        H, W = self.size_hw
        self.gen = imageio_ffmpeg.write_frames(
            str(self.path()), (W, H), fps=self.fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out=self.pix_fmt,
            quality=None, bitrate=None, macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-crf", str(self.crf), "-g", str(GOP), "-bf", "0", "-preset", PRESET])
        self.gen.send(None)
        self.frames = 0

    def write_episode(self, frames: np.ndarray) -> dict[str, Any]:
        chunk, file = self.place(len(frames))
        start = self.frames
        for f in frames:
            self.gen.send(np.ascontiguousarray(f))
        self.frames += len(frames)
        return {"chunk_index": chunk, "file_index": file, "from_timestamp": start / self.fps,
                "to_timestamp": self.frames / self.fps}

    def close(self) -> None:
        if self.gen is not None:
            self.gen.close()
            self.gen = None


def _column(pa, x: np.ndarray, dtype: str):
    """(T, ...) -> a pyarrow column: scalars plain, (T, D) fixed_size_list<D>, (T, H, W) lists of lists."""
    if dtype == "string":
        return pa.array([str(v) for v in x], type=pa.string())
    x = np.ascontiguousarray(x, dtype=np.dtype(dtype))
    arr = pa.array(x.reshape(-1))
    for dim in reversed(x.shape[1:]):
        arr = pa.FixedSizeListArray.from_arrays(arr, dim)
    return arr


def _tasks_table(pa, tasks: list[str]):
    """tasks.parquet as pandas writes a DataFrame indexed by "task": pd.read_parquet gives that index back."""
    table = pa.table({"task_index": pa.array(np.arange(len(tasks), dtype=np.int64)),
                      "task": pa.array(tasks, type=pa.string())})
    meta = {"index_columns": ["task"], "column_indexes": [],
            "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                         "numpy_type": "int64", "metadata": None},
                        {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
                         "metadata": None}],
            "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    return table.replace_schema_metadata({b"pandas": json.dumps(meta).encode()})


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ExportError(f"--out {out} is a file; give a folder for the dataset")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ExportError(f"--out {out} exists and is not empty; pass --overwrite to replace it, or choose "
                              "another folder")
        if not (out / "meta" / "info.json").is_file():
            raise ExportError(f"--out {out} is not an earlier export (no meta/info.json) and --overwrite only "
                              "replaces one; move its files away or choose another folder")


def export_lerobot(h5_path: str | Path, out_dir: str | Path, fps: int = 20, overwrite: bool = False,
                   heatmaps: Sequence[str] = (), action: str = "executed", pix_fmt: str = "yuv420p",
                   crf: int = DEFAULT_CRF, data_file_mb: float = DATA_FILE_MB, video_file_mb: float = VIDEO_FILE_MB,
                   chunks_size: int = CHUNKS_SIZE) -> Path:
    """Write the demonstration file ``h5_path`` as a LeRobotDataset v3.0 folder ``out_dir`` (module
    docstring) and return it. The folder is built beside ``out_dir`` and moved there when complete, so a
    failed export leaves no half dataset (and, with ``overwrite``, the earlier export in place).

    Raises :class:`muse_envs.episodes.demos.DemoDataError` / ``FileNotFoundError`` for an unusable demo file,
    :class:`ExportError` for an ``out_dir`` that holds files (without ``overwrite``) or options that do not
    fit the file, ``ImportError`` (saying what to install) without pyarrow.
    """
    pa, pq = _pyarrow()
    h5_path, out_dir = Path(h5_path), Path(out_dir)
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or fps < 1:
        raise ExportError(f"fps must be an int >= 1, got {fps!r}")
    if action not in ("executed", "expert"):
        raise ExportError(f"action must be 'executed' or 'expert', got {action!r}")
    if pix_fmt not in PIX_FMTS:
        raise ExportError(f"pix_fmt must be one of {PIX_FMTS}, got {pix_fmt!r}")
    if not 0 <= int(crf) <= 51:
        raise ExportError(f"crf must be in 0-51 (libx264), got {crf}")
    bad = [s for s in heatmaps if s not in SENSORS]
    if bad:
        raise ExportError(f"unknown heatmaps {bad}; choose from {SENSORS}")
    with DemoDataset(h5_path) as ds:
        missing = [s for s in heatmaps if s not in ds.sensors]
        if missing:
            raise ExportError(f"{h5_path} has no {missing} heatmaps (its sensors: {list(ds.sensors)})")
        H, W = ds.image_size
        if H % 2 or W % 2:
            raise ExportError(f"{h5_path} has {H} x {W} frames: h264 in yuv420p needs an even height and width; "
                              "collect with an even --image-size")
        if not ds.episodes:
            raise ExportError(f"{h5_path} holds no episodes; collect some first")
        _check_out(out_dir, overwrite)
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
        if tmp.exists():
            shutil.rmtree(tmp)
        try:
            _write(ds, tmp, pa, pq, int(fps), tuple(heatmaps), action, pix_fmt, int(crf), data_file_mb * 2 ** 20,
                   video_file_mb * 2 ** 20, int(chunks_size), data_file_mb, video_file_mb)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    if out_dir.exists():
        shutil.rmtree(out_dir)
    tmp.rename(out_dir)
    return out_dir


def _write(ds: DemoDataset, root: Path, pa, pq, fps: int, heatmaps: tuple[str, ...], action: str, pix_fmt: str,
           crf: int, data_limit: float, video_limit: float, chunks_size: int, data_mb: float, video_mb: float) -> None:
    from muse_envs.episodes.labels import SENSOR_TOKENS

    root.mkdir(parents=True)
    features = lerobot_features(ds.image_size, fps, heatmaps, action, pix_fmt, crf)
    act_key, extra_key = ("action", "expert_action") if action == "executed" else ("expert_action", "action")
    extra_name = "expert_action" if action == "executed" else "executed_action"
    data = _ParquetShards(root, DATA_PATH, data_limit, chunks_size)
    video = _VideoShards(root, VIDEO_PATH, video_limit, chunks_size, video_key=VIDEO_KEY, fps=fps,
                         size=ds.image_size, pix_fmt=pix_fmt, crf=crf)
    episodes = _ParquetShards(root, EPISODES_PATH, data_limit, chunks_size)
    tasks: dict[str, int] = {}
    per_feature: dict[str, list[dict[str, np.ndarray]]] = {}
    keys = ["rgb", "proprio", "action", "expert_action", "stage", "token", "description", *heatmaps]
    index = 0
    try:
        for e, meta in enumerate(ds.episodes):
            rec = ds.read_episode(e, keys)  # the one episode in memory
            T = meta.steps
            task_index = tasks.setdefault(meta.instruction, len(tasks))
            frame_index = np.arange(T, dtype=np.int64)
            cols: dict[str, np.ndarray] = {"observation.state": rec["proprio"], "action": rec[act_key],
                                           extra_name: rec[extra_key]}
            for s in heatmaps:
                cols[f"observation.{s}"] = rec[s].astype(np.float32)
            cols["stage"] = rec["stage"].astype(np.int64)
            cols["sensor_token"] = np.asarray([SENSOR_TOKENS[int(i)] for i in rec["token"]], dtype=object)
            cols["description"] = rec["description"]
            cols["timestamp"] = (frame_index / fps).astype(np.float32)
            cols["frame_index"] = frame_index
            cols["episode_index"] = np.full(T, e, dtype=np.int64)
            cols["index"] = index + frame_index
            cols["task_index"] = np.full(T, task_index, dtype=np.int64)
            table = pa.table({k: _column(pa, v, features[k]["dtype"]) for k, v in cols.items()})
            d_chunk, d_file = data.place(T)
            data.write(table)
            vid = video.write_episode(rec["rgb"])
            ep_stats = {k: frame_stats(v) for k, v in cols.items() if features[k]["dtype"] != "string"}
            ep_stats[VIDEO_KEY] = video_stats(rec["rgb"])
            for k, st in ep_stats.items():
                per_feature.setdefault(k, []).append(st)
            m_chunk, m_file = episodes.place(1)
            row: dict[str, Any] = {
                "episode_index": e, "tasks": [meta.instruction], "length": T,
                "data/chunk_index": d_chunk, "data/file_index": d_file,
                "dataset_from_index": index, "dataset_to_index": index + T,
                **{f"videos/{VIDEO_KEY}/{k}": v for k, v in vid.items()},
            }
            for k in features:  # LeRobot's column order: the features', then the stats
                if k in ep_stats:
                    for name, v in ep_stats[k].items():
                        row[f"stats/{k}/{name}"] = v.tolist()
            row.update({"meta/episodes/chunk_index": m_chunk, "meta/episodes/file_index": m_file,
                        "muse/source_episode": meta.key, "muse/env_id": meta.env_id, "muse/seed": meta.seed,
                        "muse/subtask": meta.subtask, "muse/task_success": meta.task_success,
                        "muse/sensing_success": meta.sensing_success,
                        "muse/manipulation_success": meta.manipulation_success, "muse/noise": meta.noise})
            episodes.write(pa.Table.from_pylist([row]))
            index += T
    finally:
        data.close()
        video.close()
        episodes.close()
    pq.write_table(_tasks_table(pa, list(tasks)), root / TASKS_PATH)
    stats = {k: aggregate_stats(v) for k, v in per_feature.items()}
    (root / "meta" / "stats.json").write_text(json.dumps(_jsonable(stats), indent=2))
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": ROBOT_TYPE, "total_episodes": len(ds.episodes),
            "total_frames": index, "total_tasks": len(tasks), "chunks_size": chunks_size,
            "data_files_size_in_mb": data_mb, "video_files_size_in_mb": video_mb, "fps": fps,
            "splits": {"train": f"0:{len(ds.episodes)}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH,
            "features": features}
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))


# ----------------------------------------------------------------------------------------------------
def _heatmap_list(text: str) -> tuple[str, ...]:
    if text in ("", "none"):
        return ()
    if text == "all":
        return SENSORS
    return tuple(s.strip() for s in text.split(",") if s.strip())


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench export", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--format", default="lerobot", help=f"output format: {', '.join(FORMATS)} (default lerobot)")
    p.add_argument("--data", type=Path, required=True, help="the demonstration file (muse-bench collect)")
    p.add_argument("--out", type=Path, required=True, help="the dataset folder to write")
    p.add_argument("--fps", type=int, default=20, help="frames per second (default 20: the env's 50 ms step)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier export in --out")
    p.add_argument("--heatmaps", type=_heatmap_list, default=(),
                   help="sensor heatmaps to add as float32 observation.<sensor>: 'all' or a comma list of "
                        f"{','.join(SENSORS)} (default none)")
    p.add_argument("--action", choices=("executed", "expert"), default="executed",
                   help="what 'action' holds: the executed action (default) or the expert's clean label; "
                        "the other goes to expert_action / executed_action")
    p.add_argument("--pix-fmt", choices=PIX_FMTS, default="yuv420p",
                   help="video pixel format (default yuv420p; yuv444p: full colour resolution, FFmpeg decoders only)")
    p.add_argument("--crf", type=int, default=DEFAULT_CRF,
                   help=f"libx264 quality, lower is better (default {DEFAULT_CRF})")
    a = p.parse_args(argv)
    if a.format not in FORMATS:
        p.error(f"unknown --format {a.format!r}; this command writes: {', '.join(FORMATS)}")
    if a.fps < 1:
        p.error(f"--fps must be >= 1, got {a.fps}")
    try:
        _pyarrow()
    except ImportError as e:
        p.error(str(e))
    try:
        out = export_lerobot(a.data, a.out, fps=a.fps, overwrite=a.overwrite, heatmaps=a.heatmaps, action=a.action,
                             pix_fmt=a.pix_fmt, crf=a.crf)
    except (DemoDataError, FileNotFoundError, ExportError) as e:
        p.error(" ".join(str(e).split()))  # one line
    info = json.loads((out / "meta" / "info.json").read_text())
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    print(f"{out}: LeRobotDataset {info['codebase_version']}, {info['total_episodes']} episodes, "
          f"{info['total_frames']} frames, {info['total_tasks']} tasks, {size / 2 ** 20:.1f} MiB")


if __name__ == "__main__":
    main()
