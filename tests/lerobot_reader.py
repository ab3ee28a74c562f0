"""Read a ``muse-bench export --format lerobot`` folder with LeRobot's own dataset code and write down what it
gave, for ``tests/test_lerobot.py::test_lerobot_dataset_reads_the_export`` to compare with the HDF5.

Runs in the interpreter that has LeRobot (``$MUSE_LEROBOT_PYTHON``, README "### LeRobot"), not the
project's: it imports only LeRobot, numpy and pyarrow (both come with LeRobot), never ``muse_envs``.

    python tests/lerobot_reader.py --probe          # {"package": "lerobot 0.4.4", "torchcodec": null} (a JSON
                                                    # line; "torchcodec": why it cannot decode) or the import
                                                    # error on stderr, exit 3
    python tests/lerobot_reader.py ROOT OUT [--video-backend torchcodec|pyav]

``OUT/read.json``: the dataset's length, episodes, fps, features, tasks, episode boundaries, the stats it
loaded (``meta.stats``) and the library's ``aggregate_stats`` over the per-episode stats of the episodes
parquet. ``OUT/items.npz`` (no pickle): every item ``dataset[i]``, stacked per key (``item/<key>``), and every
item of a second dataset opened with ``DELTAS`` as ``delta_timestamps`` (``delta/<key>``, with the
``<key>_is_pad`` masks).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO_ID = "muse/export"  # any name: root= holds the files, nothing is downloaded
VIDEO_KEY = "observation.images.rgb"
DELTA_FRAMES = {"action": [-2, -1, 0, 1, 2], "observation.state": [-1, 0], VIDEO_KEY: [-1, 0, 1]}


def _import():
    """LeRobotDataset and aggregate_stats, and the package's name and version."""
    from importlib.metadata import version

    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset, aggregate_stats, f"lerobot {version('lerobot')}"


def _torchcodec_problem() -> str | None:
    """None if torchcodec (LeRobot's default video backend) loads its FFmpeg libraries here, else why not."""
    try:
        import torchcodec.decoders  # noqa: F401  (loads libtorchcodec_core<N>.so against the system FFmpeg)
    except Exception as e:  # noqa: BLE001 - any failure to load is the answer
        return f"{type(e).__name__}: {str(e).strip().splitlines()[0]}"
    return None


def _numpy(v):
    import numpy as np

    return v.numpy() if hasattr(v, "numpy") else np.asarray(v)


def _items(ds) -> dict:
    """Every item of ``ds`` stacked per key: numbers as arrays, strings as unicode arrays."""
    import numpy as np

    out: dict[str, list] = {}
    for i in range(len(ds)):
        for k, v in ds[i].items():
            out.setdefault(k, []).append(v if isinstance(v, str) else _numpy(v))
    return {k: np.asarray(v) if isinstance(v[0], str) else np.stack(v) for k, v in out.items()}


def _episode_stats(root: Path) -> list[dict]:
    """The per-episode stats of the episodes parquet (``stats/<feature>/<stat>`` columns) as LeRobot's
    ``compute_episode_stats`` returns them: {feature: {stat: array}}."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    rows = pa.concat_tables([pq.read_table(f) for f in files]).to_pylist()
    per = []
    for row in sorted(rows, key=lambda r: r["episode_index"]):
        st: dict[str, dict] = {}
        for col, v in row.items():
            if col.startswith("stats/"):
                feature, stat = col[len("stats/"):].rsplit("/", 1)
                st.setdefault(feature, {})[stat] = np.asarray(v)
        per.append(st)
    return per


def _jsonable(stats: dict) -> dict:
    import numpy as np

    return {k: {s: np.asarray(v).tolist() for s, v in st.items()} for k, st in stats.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("root", type=Path, nargs="?", help="the exported dataset folder")
    p.add_argument("out", type=Path, nargs="?", help="where to write read.json and items.npz")
    p.add_argument("--probe", action="store_true", help="only import LeRobot and print its version")
    p.add_argument("--video-backend", default=None, help="LeRobotDataset's video_backend (default: its own)")
    a = p.parse_args(argv)
    try:
        LeRobotDataset, aggregate_stats, package = _import()
    except Exception as e:  # noqa: BLE001 - ImportError, or a broken torch / torchvision / torchcodec under it
        print(f"cannot import LeRobot's dataset code in {sys.executable}: {type(e).__name__}: {e}", file=sys.stderr)
        return 3
    if a.probe:
        print(json.dumps({"package": package, "torchcodec": _torchcodec_problem()}))
        return 0
    if a.root is None or a.out is None:
        p.error("give ROOT and OUT (or --probe)")
    import numpy as np

    ds = LeRobotDataset(REPO_ID, root=a.root, video_backend=a.video_backend)
    fps = ds.fps
    deltas = {k: [f / fps for f in v] for k, v in DELTA_FRAMES.items()}
    with_deltas = LeRobotDataset(REPO_ID, root=a.root, video_backend=a.video_backend, delta_timestamps=deltas)
    eps = ds.meta.episodes
    read = {
        "package": package, "video_backend": ds.video_backend, "len": len(ds), "num_episodes": ds.num_episodes,
        "num_frames": ds.num_frames, "fps": fps, "features": ds.meta.features, "total_tasks": ds.meta.total_tasks,
        "tasks": {str(t): int(i) for t, i in zip(ds.meta.tasks.index, ds.meta.tasks["task_index"])},
        "episodes": [{"episode_index": int(eps["episode_index"][e]), "length": int(eps["length"][e]),
                      "tasks": list(eps["tasks"][e]), "from": int(eps["dataset_from_index"][e]),
                      "to": int(eps["dataset_to_index"][e])} for e in range(len(eps))],
        "camera_keys": list(ds.meta.camera_keys), "delta_frames": DELTA_FRAMES,
        "meta_stats": _jsonable(ds.meta.stats),
        "aggregate_stats": _jsonable(aggregate_stats(_episode_stats(Path(a.root)))),
    }
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "read.json").write_text(json.dumps(read, indent=1))
    arrays = {f"item/{k}": v for k, v in _items(ds).items()}
    arrays.update({f"delta/{k}": v for k, v in _items(with_deltas).items()})
    np.savez(a.out / "items.npz", **arrays)
    print(f"{package}: read {len(ds)} frames of {ds.num_episodes} episodes ({ds.video_backend})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
