"""Demonstration files: the HDF5 format, its writer, its reader and its hash (DESIGN.md, "Demonstrations").

One file per collection (``muse-bench collect``, :mod:`benchmarks.collect`), h5py, no pickle::

    /                      attrs: format="muse-demos", format_version=1, image_size (H, W), sensors
                                  ("thermal,acoustic,mmwave"), heatmap_quantum (JSON), compression,
                                  collector_version, created (ISO time, UTC), plan_chunk (0 or absent: no
                                  expert_plan; files collected before it read as before), place_px (True
                                  or absent: no place_px)
    /episodes/<k>          k zero-padded ("000042"); one group per successful episode, per step t = 0..T-1
                           (obs_t and the action taken at it):
        rgb            (T, H, W, 3) uint8     head RGB frame
        proprio        (T, 36)      float32   wrist + finger joint positions, then velocities
        action         (T, 18)      float32   the action executed (with the injected noise)
        expert_action  (T, 18)      float32   the expert's clean action at obs_t (the DART label)
        wrist_target   (T, 6)       float32   commanded wrist target before the action (training-only label)
        stage          (T,)         int8      the stage index the env is in at obs_t (info["stage"])
        token          (T,)         int8      index into muse_envs.episodes.labels.SENSOR_TOKENS
        description    (T,)         |S48      the stage's target description (ASCII)
        mask           (T, H, W)    bool      the description's mask (the segmenter on rgb)
        thermal, acoustic, mmwave (T, H, W) float16  raw heatmaps in physical units (deg C / dB SPL / dB),
                                              rounded to multiples of heatmap_quantum[sensor] (see below)
        target_px      (T, 2)       float32   (x, y) pixel centroid of the stage target's visible pixels in
                                              the RGB frame (column, row; NaN when not visible; training-only)
        expert_plan    (T, C, 18)   float32   files with the root attribute plan_chunk = C > 0: the expert's
                                              clean plan from the state at t (training-only): the wrist pose
                                              it would command after each of its next C actions and their
                                              finger targets (action units), looked ahead in the env
                                              (``ScriptedExpert.plan_chunk``); row 0 is expert_action's target
        place_px       (T, 2)       float32   files with the root attribute place_px = True: (x, y) pixel
                                              centroid of the basket's visible pixels (where a pick-and-place
                                              stage puts its object; NaN when hidden; training-only)
      attrs: env_id, seed, subtask, instruction, task_success, sensing_success, manipulation_success, steps,
             noise, noise_on, start_jitter, start_offset (3,), stage_results (JSON), complete=True (written
             last: a group without it is a crash mid-write; the collector deletes and redoes it, the reader
             refuses it); a scene prefix (``collect --prefix-steps P``) also prefix_steps = P: the seed's
             first P steps only, kept whatever the outcome, labelled by expert_plan
    /attempts              (n,) compound [env_id |S64, seed int64, success bool, steps int32]: every seed
                           tried, successful or not, so a resumed collection neither repeats nor retries one

Synthetic files (issue 19, ``muse_envs.synthesis``): a file written with ``DemoWriter(..., sensors=(),
synthetic=True)`` has the root attribute ``synthetic=True``, no heatmap datasets and one more per-step dataset::

        sensor_image   (T, H, W, 3) uint8     the synthesized grounded sensor image of the step's token (the
                                              keyword's colour over the description's mask, clone-shift
                                              negatives; equal to rgb for a <None> step)

  Its episodes' ``env_id`` starts with ``synth/``; everything else (actions, labels, masks) is as above. A
  file without the attribute is a collected one (``synthetic`` False), so older files read as before.

Heatmap quantum. The three float16 heatmaps are most of the bytes, and their low mantissa bits are the
sensors' own noise (frame-to-frame sigma about 0.2 deg C thermal, 1.2 dB acoustic, 0.5-1 dB mmWave at
64 px), which no compressor shrinks: stored as plain float16 they take about 3.5 + 4.7 + 4.8 KB per step
(gzip + shuffle; gzip 9 or no shuffle change little, lzf is 1.5x larger), i.e. about 14 KB per step with
the rest and about 2.9 GB for 300 seeds of each of the six IDs, over the small config's 2 GB. Rounding each
to a multiple of a quantum under that noise (default 0.125 deg C, 0.5 dB, 0.25 dB: the rounding error's
std is 0.036 / 0.14 / 0.07, 12-18 % of the noise sigma, adding 0.7-1.6 % to the noise std) brings them to
2.2 + 0.3 + 1.9 KB and a step to 5.3 KB on disk (measured over 26 episodes of the six IDs); the quantum
used is in the file's attrs, and ``heatmap_quantum=None`` (``--heatmap-quantum none``) stores plain float16.

Reader: :class:`DemoDataset` validates the whole file at open (metadata only: format, version, every
episode complete, every dataset's shape and dtype) and refuses it with :class:`DemoDataError` naming the
file, the episode and the dataset; it yields training samples (the observation at t and the action chunk
at t) one by one, or loads everything as stacked arrays (:meth:`DemoDataset.load_all`, with
:func:`chunk_index` to cut action chunks from them). :func:`data_hash` identifies a file's training data
for checkpoints.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import h5py
import numpy as np

from muse_envs.episodes.labels import SENSOR_TOKENS, TOKEN_SENSOR

FORMAT = "muse-demos"
FORMAT_VERSION = 1
COLLECTOR_VERSION = 1
SENSORS = ("thermal", "acoustic", "mmwave")
PROPRIO_DIM = 36
ACTION_DIM = 18
DESCRIPTION_LEN = 48
DESCRIPTION_DTYPE = f"S{DESCRIPTION_LEN}"
HEATMAP_QUANTUM: dict[str, float] = {"thermal": 0.125, "acoustic": 0.5, "mmwave": 0.25}
TIME_CHUNK = 32  # steps per HDF5 chunk of the image datasets
ATTEMPT_DTYPE = np.dtype([("env_id", "S64"), ("seed", "<i8"), ("success", "?"), ("steps", "<i4")])
EPISODE_ATTRS = ("env_id", "seed", "subtask", "instruction", "task_success", "sensing_success",
                 "manipulation_success", "steps", "noise", "stage_results")
# Keys of the observation at t (the sample's inputs and training-only labels).
OBS_KEYS = ("rgb", "proprio", "instruction", "token", "description", "mask", "thermal", "acoustic", "mmwave",
            "stage", "target_px", "wrist_target")
ACTION_KEYS = ("expert_action", "action")
# A derived sample key: the heatmap of the sensor the step's token names (zeros for <None>), (H, W) float16;
# one heatmap of memory per step instead of three for the variants that use the selected sensor only.
SENSOR_HEATMAP = "sensor_heatmap"
# The synthesized grounded sensor image of a synthetic file's step (see "Synthetic files").
SENSOR_IMAGE = "sensor_image"
# The expert's clean plan from each recorded state (files with plan_chunk > 0): the chunk labels.
EXPERT_PLAN = "expert_plan"
# The basket's pixel at every step (files with the root attribute place_px = True).
PLACE_PX = "place_px"


class DemoDataError(ValueError):
    """A demonstration file that cannot be used: not HDF5, truncated, corrupt, another format or version,
    an incomplete episode, a dataset of the wrong shape or dtype. The message names the file (and the
    episode and dataset) and says how to fix it."""


def step_schema(image_size: tuple[int, int], sensors: Sequence[str] = SENSORS, synthetic: bool = False,
                plan_chunk: int = 0, place: bool = False) -> dict[str, tuple[tuple, str]]:
    """Dataset name -> (shape after T, dtype) of one episode group (``synthetic``: plus ``sensor_image``;
    ``plan_chunk`` C > 0: plus ``expert_plan`` (C, 18); ``place``: plus ``place_px`` (2,))."""
    H, W = image_size
    s: dict[str, tuple[tuple, str]] = {
        "rgb": ((H, W, 3), "uint8"), "proprio": ((PROPRIO_DIM,), "float32"), "action": ((ACTION_DIM,), "float32"),
        "expert_action": ((ACTION_DIM,), "float32"), "wrist_target": ((6,), "float32"), "stage": ((), "int8"),
        "token": ((), "int8"), "description": ((), DESCRIPTION_DTYPE), "mask": ((H, W), "bool"),
        "target_px": ((2,), "float32"),
    }
    for sensor in sensors:
        s[sensor] = ((H, W), "float16")
    if synthetic:
        s[SENSOR_IMAGE] = ((H, W, 3), "uint8")
    if plan_chunk:
        s[EXPERT_PLAN] = ((int(plan_chunk), ACTION_DIM), "float32")
    if place:
        s[PLACE_PX] = ((2,), "float32")
    return s


def quantize_heatmap(x: np.ndarray, quantum: float | None) -> np.ndarray:
    """float16 of ``x`` rounded to a multiple of ``quantum`` (None or 0: plain float16)."""
    x = np.asarray(x, dtype=np.float32)
    if quantum:
        x = np.round(x / quantum) * quantum
    return x.astype(np.float16)


def _s(v: Any) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _show(v: Any) -> str:
    """An attribute value as written in an error message (numpy scalars as plain values)."""
    if v is None:
        return "missing"
    if isinstance(v, bytes):
        v = v.decode(errors="replace")
    return repr(v.item() if isinstance(v, np.generic) else v)


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# ----------------------------------------------------------------------------------------------------
# writer
class DemoWriter:
    """Append episodes to a demonstration file (created if missing).

    Reopening an existing file checks it is this format with the same ``image_size`` and ``sensors``,
    deletes episode groups left without ``complete=True`` (a crash mid-write; their seeds run again) and
    keeps its heatmap quantum and compression. ``done`` holds the (env_id, seed) pairs written,
    ``attempted`` every pair tried -> success. Each episode and attempt is flushed to disk when written.
    ``place``: whether episodes carry ``place_px``; None takes an existing file's own format (a new file:
    True), which is how ``muse-bench collect`` appends to a file collected before place_px.
    """

    def __init__(self, path: str | Path, image_size: int | tuple[int, int] = 64,
                 sensors: Sequence[str] = SENSORS, heatmap_quantum: dict[str, float] | None = HEATMAP_QUANTUM,
                 compression: str = "gzip", compression_level: int = 6, synthetic: bool = False,
                 plan_chunk: int = 0, place: bool | None = False):
        self.path = Path(path)
        self.place = None if place is None else bool(place)  # None: an existing file's own, True for a new one
        self.synthetic = bool(synthetic)
        if isinstance(plan_chunk, bool) or not isinstance(plan_chunk, (int, np.integer)) or plan_chunk < 0:
            raise ValueError(f"plan_chunk must be an int >= 0 (0: no expert_plan), got {plan_chunk!r}")
        self.plan_chunk = int(plan_chunk)
        if isinstance(image_size, (int, np.integer)):
            image_size = (int(image_size), int(image_size))
        self.image_size = tuple(int(v) for v in image_size)
        self.sensors = tuple(sensors)
        unknown = [s for s in self.sensors if s not in SENSORS]
        if unknown:
            raise ValueError(f"unknown sensors {unknown}; choose from {SENSORS}")
        if compression not in ("gzip", "lzf"):
            raise ValueError(f"compression must be 'gzip' or 'lzf', got {compression!r}")
        self.repaired: list[str] = []  # incomplete episode groups deleted at open
        exists = self.path.exists() and self.path.stat().st_size > 0
        if self.place is None and not exists:
            self.place = True
        if exists:
            _check_hdf5(self.path)
            try:
                self.f = h5py.File(self.path, "a")
            except OSError as e:
                _raise_if_locked(self.path, e)
                raise DemoDataError(f"{self.path}: cannot open for appending: the file is truncated or corrupt "
                                    f"({e}); move it away and collect again") from e
            self._check_existing()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.f = h5py.File(self.path, "w")
            a = self.f.attrs
            a["format"] = FORMAT
            a["format_version"] = FORMAT_VERSION
            a["image_size"] = np.asarray(self.image_size, dtype=np.int64)
            a["sensors"] = ",".join(self.sensors)
            a["heatmap_quantum"] = json.dumps({s: (heatmap_quantum or {}).get(s) for s in self.sensors})
            a["compression"] = json.dumps({"filter": compression, "level": compression_level})
            a["collector_version"] = COLLECTOR_VERSION
            a["created"] = _now()
            if self.synthetic:
                a["synthetic"] = True
            if self.plan_chunk:
                a["plan_chunk"] = self.plan_chunk
            if self.place:
                a["place_px"] = True
            self.f.create_group("episodes")
            self.f.create_dataset("attempts", shape=(0,), maxshape=(None,), dtype=ATTEMPT_DTYPE, chunks=(256,))
            self.f.flush()
        a = self.f.attrs
        self.heatmap_quantum: dict[str, float | None] = json.loads(_s(a["heatmap_quantum"]))
        comp = json.loads(_s(a["compression"]))
        self.compression, self.compression_level = comp["filter"], comp["level"]
        self.schema = step_schema(self.image_size, self.sensors, self.synthetic, self.plan_chunk, self.place)
        self.done: set[tuple[str, int]] = set()
        for key, g in self.f["episodes"].items():
            self.done.add((_s(g.attrs["env_id"]), int(g.attrs["seed"])))
        self.attempted: dict[tuple[str, int], bool] = {}
        for rec in self.f["attempts"][()]:
            self.attempted[(_s(rec["env_id"]), int(rec["seed"]))] = bool(rec["success"])
        for pair in self.done:  # a written episode whose attempt record a crash cut off
            self.attempted[pair] = True

    def _check_existing(self) -> None:
        a = self.f.attrs
        where = str(self.path)
        if _s(a.get("format", "")) != FORMAT:
            raise DemoDataError(f"{where}: not a MuseEnvs demonstration file (format={_show(a.get('format'))}); "
                                "choose another --out")
        if int(a.get("format_version", -1)) != FORMAT_VERSION:
            raise DemoDataError(f"{where}: format_version {_show(a.get('format_version'))}, this collector writes "
                                f"{FORMAT_VERSION}; choose another --out")
        size = tuple(int(v) for v in a["image_size"])
        sensors = tuple(s for s in _s(a["sensors"]).split(",") if s)
        if size != self.image_size or sensors != self.sensors:
            raise DemoDataError(f"{where}: holds image_size {size} and sensors {sensors}, asked for "
                                f"{self.image_size} and {self.sensors}; use the file's settings or another --out")
        if int(a.get("plan_chunk", 0)) != self.plan_chunk:
            raise DemoDataError(f"{where}: holds expert plans of {int(a.get('plan_chunk', 0))} steps, asked for "
                                f"{self.plan_chunk} (0: none); use the file's --plan-chunk or another --out")
        if self.place is None:  # appended in the format the file was written in
            self.place = bool(a.get("place_px", False))
        if bool(a.get("place_px", False)) != self.place:
            has = {True: "records", False: "does not record"}[bool(a.get("place_px", False))]
            raise DemoDataError(f"{where}: {has} the basket's pixel (place_px), asked {'' if self.place else 'not '}"
                                "to; collect into another --out")
        if bool(a.get("synthetic", False)) != self.synthetic:
            kind = {True: "synthetic", False: "collected"}
            raise DemoDataError(f"{where}: is a {kind[bool(a.get('synthetic', False))]} demo file, asked to append "
                                f"{kind[self.synthetic]} episodes; use another --out")
        eps = self.f["episodes"]
        for key in list(eps):
            if not bool(eps[key].attrs.get("complete", False)):
                del eps[key]
                self.repaired.append(key)
        if "attempts" not in self.f:
            self.f.create_dataset("attempts", shape=(0,), maxshape=(None,), dtype=ATTEMPT_DTYPE, chunks=(256,))
        self.f.flush()

    def _next_key(self) -> str:
        used = {int(k) for k in self.f["episodes"]}
        k = 0
        while k in used:
            k += 1
        return f"{k:06d}"

    def write_episode(self, steps: dict[str, np.ndarray], attrs: dict[str, Any]) -> str:
        """Write one episode (``steps``: the per-step arrays of :func:`step_schema`, heatmaps in float32 or
        float16; ``attrs``: :data:`EPISODE_ATTRS`); returns its key. ``complete=True`` is written last."""
        missing = [k for k in self.schema if k not in steps] + [k for k in EPISODE_ATTRS if k not in attrs]
        if missing:
            raise ValueError(f"write_episode: missing {missing}")
        T = int(len(steps["action"]))
        if T == 0:
            raise ValueError("write_episode: an episode needs at least one step")
        arrays = {}
        for name, (shape, dtype) in self.schema.items():
            x = steps[name]
            if name in SENSORS:
                x = quantize_heatmap(x, self.heatmap_quantum.get(name))
            elif name == "description":
                x = np.asarray([d.encode("ascii") if isinstance(d, str) else d for d in x])
                if x.dtype.itemsize > DESCRIPTION_LEN:
                    raise ValueError(f"write_episode: a description is longer than {DESCRIPTION_LEN} bytes")
                x = x.astype(DESCRIPTION_DTYPE)
            else:
                x = np.asarray(x).astype(dtype, copy=False)
            if x.shape != (T, *shape):
                raise ValueError(f"write_episode: {name} has shape {x.shape}, expected {(T, *shape)}")
            arrays[name] = x
        key = self._next_key()
        g = self.f["episodes"].create_group(key)
        opts = ({"compression": "gzip", "compression_opts": self.compression_level} if self.compression == "gzip"
                else {"compression": "lzf"})
        for name, x in arrays.items():
            chunks = (min(T, TIME_CHUNK), *x.shape[1:]) if x.ndim >= 3 else x.shape
            g.create_dataset(name, data=x, chunks=chunks, shuffle=True, **opts)
        for k, v in attrs.items():  # EPISODE_ATTRS and any extra (e.g. noise_on)
            if k == "complete":
                continue
            g.attrs[k] = json.dumps(v) if k == "stage_results" and not isinstance(v, str) else v
        g.attrs["steps"] = T
        g.attrs["complete"] = True
        self.f.flush()
        self.done.add((str(attrs["env_id"]), int(attrs["seed"])))
        return key

    def record_attempt(self, env_id: str, seed: int, success: bool, steps: int) -> None:
        """Append one tried seed to ``/attempts`` (flushed)."""
        ds = self.f["attempts"]
        n = ds.shape[0]
        ds.resize((n + 1,))
        ds[n] = np.array((env_id.encode(), seed, bool(success), steps), dtype=ATTEMPT_DTYPE)
        self.f.flush()
        self.attempted[(env_id, int(seed))] = bool(success)

    def close(self) -> None:
        if self.f.id.valid:
            self.f.close()

    def __enter__(self) -> "DemoWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ----------------------------------------------------------------------------------------------------
# reader
@dataclass(frozen=True)
class EpisodeMeta:
    """One episode of a demonstration file; ``start`` is its first step's index in the flat step order."""

    index: int
    key: str
    env_id: str
    seed: int
    subtask: str
    instruction: str
    steps: int
    noise: float
    task_success: bool
    sensing_success: bool
    manipulation_success: bool
    stage_results: list = field(default_factory=list)
    start: int = 0
    prefix_steps: int = 0  # > 0: a scene prefix, the seed's first steps only (``muse-bench collect --prefix-steps``)


def _raise_if_locked(path: Path, e: OSError) -> None:
    """HDF5 refuses a file another process has open for writing: say so rather than "corrupt"."""
    if "unable to lock" in str(e).lower():
        raise DemoDataError(f"{path}: is open for writing in another process (a collection still running?); "
                            f"wait for it to finish, or read a copy ({e})") from e


def _check_hdf5(path: Path) -> None:
    if not h5py.is_hdf5(str(path)):
        raise DemoDataError(f"{path}: not an HDF5 file (truncated or corrupt, or not a demonstration file); "
                            "collect it again with `muse-bench collect`")


def chunk_index(episode_start: np.ndarray, episode_len: np.ndarray, episode: np.ndarray, index: np.ndarray,
                chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows of an action chunk for flat step indices ``index`` (B,) of episodes ``episode`` (B,):
    (B, chunk) int64 rows index[i] .. index[i] + chunk - 1, clamped to the episode's last step, and (B, chunk)
    bool ``pad`` (True where a row repeats the last action past the episode's end)."""
    index = np.asarray(index, dtype=np.int64)
    last = np.asarray(episode_start, dtype=np.int64)[episode] + np.asarray(episode_len, dtype=np.int64)[episode] - 1
    rows = index[:, None] + np.arange(chunk, dtype=np.int64)[None, :]
    pad = rows > last[:, None]
    return np.minimum(rows, last[:, None]), pad


class DemoDataset:
    """Training samples from a demonstration file (read-only; validated at open).

    ``len(ds)`` is the number of steps over all episodes; ``ds[i]`` (or :meth:`samples`) is the sample of
    flat step i: the observation at t (``keys``: default :data:`OBS_KEYS` of this file's sensors; also the
    derived :data:`SENSOR_HEATMAP`), ``actions`` (chunk, 18) float32 = the label source's actions[t:t + chunk]
    padded by repeating the episode's last action, ``pad`` (chunk,) bool, plus ``episode`` and ``t``.
    ``action_key``: "expert_action" (the clean DART label, default) or "action" (what was executed).
    :meth:`load_all` returns everything stacked for in-memory training.
    """

    def __init__(self, path: str | Path, chunk: int = 16, action_key: str = "expert_action",
                 keys: Sequence[str] | None = None):
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"{self.path}: no such demonstration file; collect one with `muse-bench collect`")
        if chunk < 1:
            raise ValueError(f"chunk must be >= 1, got {chunk}")
        self._check_action_key(action_key)
        self.chunk = int(chunk)
        self.action_key = action_key
        _check_hdf5(self.path)
        try:
            self.f = h5py.File(self.path, "r")
        except OSError as e:
            _raise_if_locked(self.path, e)
            raise DemoDataError(f"{self.path}: cannot be read as HDF5: the file is truncated or corrupt ({e}); "
                                "collect it again") from e
        try:
            self._validate()
        except BaseException:
            self.f.close()
            raise
        # default: every observation key this file has (a file collected with fewer sensors lacks some)
        self.keys = tuple(k for k in OBS_KEYS if k not in SENSORS or k in self.sensors) \
            + ((SENSOR_IMAGE,) if self.synthetic else ()) if keys is None else tuple(keys)
        self._check_keys(self.keys)
        self._cache: tuple[int, dict[str, np.ndarray]] | None = None

    # -- validation -------------------------------------------------------------------------------
    def _validate(self) -> None:
        f, where = self.f, str(self.path)
        a = f.attrs
        if _s(a.get("format", "")) != FORMAT:
            raise DemoDataError(f"{where}: not a MuseEnvs demonstration file (format attribute "
                                f"{_show(a.get('format'))}, expected {FORMAT!r})")
        if int(a.get("format_version", -1)) != FORMAT_VERSION:
            raise DemoDataError(f"{where}: format_version {_show(a.get('format_version'))}; this reader reads version "
                                f"{FORMAT_VERSION}: collect the data again with this version")
        try:
            self.image_size = tuple(int(v) for v in a["image_size"])
            self.sensors = tuple(s for s in _s(a["sensors"]).split(",") if s)
            self.heatmap_quantum = json.loads(_s(a["heatmap_quantum"]))
            self.synthetic = bool(a.get("synthetic", False))
            self.plan_chunk = int(a.get("plan_chunk", 0))
            self.place = bool(a.get("place_px", False))
        except (KeyError, ValueError) as e:
            raise DemoDataError(f"{where}: missing or malformed file attribute ({e})") from e
        if "episodes" not in f:
            raise DemoDataError(f"{where}: no /episodes group")
        if self.plan_chunk < 0:
            raise DemoDataError(f"{where}: plan_chunk attribute {self.plan_chunk} is negative")
        schema = step_schema(self.image_size, self.sensors, self.synthetic, self.plan_chunk, self.place)
        self.schema = schema
        self.episodes: list[EpisodeMeta] = []
        start = 0
        for i, key in enumerate(sorted(f["episodes"])):
            g = f["episodes"][key]
            ga = g.attrs
            if not bool(ga.get("complete", False)):
                raise DemoDataError(f"{where}: episode {key} is incomplete (no complete=True: the collection "
                                    "stopped while writing it); re-run `muse-bench collect` with the same --out "
                                    "to repair it (it deletes and redoes that episode)")
            missing = [k for k in EPISODE_ATTRS if k not in ga]
            if missing:
                raise DemoDataError(f"{where}: episode {key}: missing attributes {missing}")
            T = int(ga["steps"])
            for name, (shape, dtype) in schema.items():
                if name not in g:
                    raise DemoDataError(f"{where}: episode {key}: dataset {name!r} is missing")
                ds = g[name]
                if ds.shape != (T, *shape) or ds.dtype != np.dtype(dtype):
                    raise DemoDataError(f"{where}: episode {key}: dataset {name!r} is {ds.shape} {ds.dtype}, "
                                        f"expected {(T, *shape)} {np.dtype(dtype)}")
            self.episodes.append(EpisodeMeta(
                index=i, key=key, env_id=_s(ga["env_id"]), seed=int(ga["seed"]), subtask=_s(ga["subtask"]),
                instruction=_s(ga["instruction"]), steps=T, noise=float(ga["noise"]),
                task_success=bool(ga["task_success"]), sensing_success=bool(ga["sensing_success"]),
                manipulation_success=bool(ga["manipulation_success"]),
                stage_results=json.loads(_s(ga["stage_results"])), start=start,
                prefix_steps=int(ga.get("prefix_steps", 0))))
            start += T
        self.n_steps = start
        self.episode_start = np.array([e.start for e in self.episodes], dtype=np.int64)
        self.episode_len = np.array([e.steps for e in self.episodes], dtype=np.int64)

    def _check_keys(self, keys: Sequence[str]) -> None:
        known = (*self.schema, "instruction", SENSOR_HEATMAP)
        bad = [k for k in keys if k not in known]
        bad += [k for k in keys if k in SENSORS and k not in self.sensors]
        if bad:
            raise ValueError(f"unknown sample keys {bad}; this file has {sorted(self.schema)} and 'instruction'")

    @staticmethod
    def _check_action_key(action_key: str) -> None:
        if action_key not in ACTION_KEYS:
            raise ValueError(f"action_key must be one of {ACTION_KEYS}, got {action_key!r}")

    # -- reading ----------------------------------------------------------------------------------
    def _read(self, ep: EpisodeMeta, name: str) -> np.ndarray:
        try:
            return self.f["episodes"][ep.key][name][()]
        except (OSError, RuntimeError, KeyError) as e:
            raise DemoDataError(f"{self.path}: episode {ep.key}: dataset {name!r} cannot be read: the file is "
                                f"corrupt ({e}); collect it again") from e

    def read_episode(self, index: int, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """The episode's whole per-step arrays (``keys``: dataset names or ``sensor_heatmap``; default every
        dataset), each dataset read once; ``description`` decoded to an object array of str."""
        ep = self.episodes[index]
        names = list(self.schema) if keys is None else [k for k in keys if k != "instruction"]
        raw: dict[str, np.ndarray] = {}

        def get(name: str) -> np.ndarray:
            if name not in raw:
                raw[name] = self._read(ep, name)
            return raw[name]

        out: dict[str, np.ndarray] = {}
        for name in names:
            if name == SENSOR_HEATMAP:
                out[name] = self._sensor_heatmap(get("token"), get)
            elif name == "description":
                out[name] = _decode(get(name))
            else:
                out[name] = get(name)
        return out

    def _sensor_heatmap(self, token: np.ndarray, get) -> np.ndarray:
        """(T, H, W) float16: per step the heatmap of the sensor its token names, zeros for <None>."""
        out = np.zeros((len(token), *self.image_size), dtype=np.float16)
        for i, tok in enumerate(SENSOR_TOKENS):
            sensor = TOKEN_SENSOR[tok]
            sel = token == i
            if sensor is not None and sel.any():
                if sensor not in self.sensors:
                    raise DemoDataError(f"{self.path}: token {tok} names sensor {sensor!r}, not in this file")
                out[sel] = get(sensor)[sel]
        return out

    def __len__(self) -> int:
        return self.n_steps

    def locate(self, i: int) -> tuple[int, int]:
        """(episode index, t) of flat step ``i``."""
        if not -self.n_steps <= i < self.n_steps:
            raise IndexError(f"step {i} out of range for {self.n_steps} steps")
        i %= self.n_steps
        e = int(np.searchsorted(self.episode_start, i, side="right") - 1)
        return e, i - int(self.episode_start[e])

    def _episode_arrays(self, e: int, keys: Sequence[str], action_key: str) -> dict[str, np.ndarray]:
        need = tuple(dict.fromkeys([*(k for k in keys if k != "instruction"), action_key]))
        if self._cache is None or self._cache[0] != e or any(k not in self._cache[1] for k in need):
            self._cache = (e, self.read_episode(e, need))
        return self._cache[1]

    def _read_step(self, ep: EpisodeMeta, name: str, rows: slice | int) -> np.ndarray:
        try:
            return self.f["episodes"][ep.key][name][rows]
        except (OSError, RuntimeError, KeyError) as e:
            raise DemoDataError(f"{self.path}: episode {ep.key}: dataset {name!r} cannot be read: the file is "
                                f"corrupt ({e}); collect it again") from e

    def sample(self, i: int, chunk: int | None = None, keys: Sequence[str] | None = None,
               action_key: str | None = None) -> dict[str, Any]:
        """The training sample of flat step ``i`` (see the class docstring). Reads only the chunks holding
        step t, unless :meth:`samples` has the episode in memory already."""
        chunk = self.chunk if chunk is None else int(chunk)
        keys = self.keys if keys is None else tuple(keys)
        action_key = action_key or self.action_key
        self._check_keys(keys)
        self._check_action_key(action_key)
        e, t = self.locate(i)
        ep = self.episodes[e]
        cached = self._cache[1] if self._cache is not None and self._cache[0] == e else {}
        out: dict[str, Any] = {}
        for k in keys:
            if k == "instruction":
                out[k] = ep.instruction
            elif k in cached:
                out[k] = cached[k][t]
            elif k == SENSOR_HEATMAP:
                sensor = TOKEN_SENSOR[SENSOR_TOKENS[int(self._read_step(ep, "token", t))]]
                out[k] = (np.zeros(self.image_size, np.float16) if sensor is None
                          else self._read_step(ep, sensor, t))
            elif k == "description":
                out[k] = self._read_step(ep, k, t).decode("ascii")
            else:
                out[k] = self._read_step(ep, k, t)
        end = min(t + chunk, ep.steps)
        acts = cached[action_key][t:end] if action_key in cached else self._read_step(ep, action_key, slice(t, end))
        out["actions"] = np.concatenate([acts, np.repeat(acts[-1:], chunk - len(acts), axis=0)])
        out["pad"] = np.arange(t, t + chunk) > ep.steps - 1
        out["episode"] = e
        out["t"] = t
        return out

    def __getitem__(self, i: int) -> dict[str, Any]:
        return self.sample(int(i))

    def samples(self, chunk: int | None = None, keys: Sequence[str] | None = None, action_key: str | None = None,
                shuffle: bool = False, seed: int = 0) -> Iterator[dict[str, Any]]:
        """Every sample once: in file order (each episode read once, whole) or shuffled (each sample read
        from the chunks holding it; for shuffled training :meth:`load_all` is far faster)."""
        keys = self.keys if keys is None else tuple(keys)
        action_key = action_key or self.action_key
        if shuffle:
            for i in np.random.default_rng(seed).permutation(self.n_steps):
                yield self.sample(int(i), chunk, keys, action_key)
            return
        try:
            for e, ep in enumerate(self.episodes):
                self._episode_arrays(e, keys, action_key)
                for t in range(ep.steps):
                    yield self.sample(ep.start + t, chunk, keys, action_key)
        finally:
            self._cache = None

    def load_all(self, keys: Sequence[str] | None = None, episodes: Sequence[int] | None = None
                 ) -> dict[str, np.ndarray]:
        """Every step of the chosen episodes (default all) stacked in flat order, each dataset read once per
        episode: ``keys`` (default: :attr:`keys` plus both action datasets) as (N, ...) arrays in their
        stored dtypes (``instruction`` and ``description``: object arrays of str), plus ``episode`` (N,) int32
        (index into :attr:`episodes`), ``t`` (N,) int32, and per selected episode ``episode_start`` /
        ``episode_len`` (int64, rows into these arrays) with ``episode_row`` (N,) int32 (each step's row in
        them: equal to ``episode`` only when all episodes are loaded) for :func:`chunk_index`::

            rows, pad = chunk_index(d["episode_start"], d["episode_len"], d["episode_row"][idx], idx, chunk)
            actions = d["expert_action"][rows]          # (B, chunk, 18)

        Memory at 64 px per step: rgb 12 KB, mask 4 KB, each heatmap (or ``sensor_heatmap``) 8 KB."""
        keys = tuple(dict.fromkeys(self.keys + ACTION_KEYS if keys is None else keys))
        self._check_keys([k for k in keys if k not in ACTION_KEYS])
        sel = list(range(len(self.episodes))) if episodes is None else [int(e) for e in episodes]
        lens = np.array([self.episodes[e].steps for e in sel], dtype=np.int64)
        N = int(lens.sum())
        starts = np.cumsum(lens) - lens
        out: dict[str, np.ndarray] = {}
        for k in keys:
            if k in ("instruction", "description"):
                out[k] = np.empty(N, dtype=object)
            else:
                shape, dtype = self.schema[k] if k in self.schema else (self.image_size, "float16")
                out[k] = np.empty((N, *shape), dtype=dtype)
        for e, s, n in zip(sel, starts, lens):
            arr = self.read_episode(e, keys)
            for k in keys:
                out[k][s:s + n] = self.episodes[e].instruction if k == "instruction" else arr[k]
        out["episode"] = np.repeat(np.asarray(sel, dtype=np.int32), lens)
        out["episode_row"] = np.repeat(np.arange(len(sel), dtype=np.int32), lens)
        out["t"] = (np.arange(N, dtype=np.int64) - np.repeat(starts, lens)).astype(np.int32)
        out["episode_start"] = starts
        out["episode_len"] = lens
        return out

    def close(self) -> None:
        if self.f.id.valid:
            self.f.close()

    def __enter__(self) -> "DemoDataset":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"DemoDataset({str(self.path)!r}: {len(self.episodes)} episodes, {self.n_steps} steps, "
                f"image_size {self.image_size}, sensors {self.sensors})")


def _decode(x: np.ndarray) -> np.ndarray:
    """|S bytes -> object array of str, one str object per distinct value."""
    uniq, inv = np.unique(x, return_inverse=True)
    strs = np.empty(len(uniq), dtype=object)
    strs[:] = [u.decode("ascii") for u in uniq]
    return strs[inv.reshape(x.shape)]


def data_hash(path: str | Path) -> str:
    """sha256 (hex) of a demonstration file's training data: per episode in key order, its attributes (but
    ``complete``) and, per dataset in name order, its name, dtype, shape and stored (compressed) chunk bytes.
    File attributes (creation time) and ``/attempts`` are left out, so appending an episode changes the
    hash and reopening or copying the file does not. The file is validated first (:class:`DemoDataset`)."""
    path = Path(path)
    with DemoDataset(path) as ds:
        keys = [e.key for e in ds.episodes]
    h = hashlib.sha256()
    h.update(f"{FORMAT}:{FORMAT_VERSION}".encode())
    with h5py.File(path, "r") as f, open(path, "rb") as raw:
        h.update(json.dumps([int(v) for v in f.attrs["image_size"]]).encode())
        h.update(_s(f.attrs["heatmap_quantum"]).encode())
        for key in keys:
            g = f["episodes"][key]
            attrs = {k: (_s(v) if isinstance(v, (bytes, str)) else np.asarray(v).tolist())
                     for k, v in sorted(g.attrs.items()) if k != "complete"}
            h.update(key.encode() + json.dumps(attrs, sort_keys=True).encode())
            for name in sorted(g):
                d = g[name]
                h.update(f"{name}|{d.dtype.str}|{d.shape}".encode())
                if d.chunks is None:
                    h.update(np.ascontiguousarray(d[()]).tobytes())
                    continue
                infos = sorted((d.id.get_chunk_info(i) for i in range(d.id.get_num_chunks())),
                               key=lambda c: c.chunk_offset)
                for c in infos:
                    raw.seek(c.byte_offset)
                    h.update(raw.read(c.size))
    return h.hexdigest()


def file_size_report(path: str | Path) -> dict[str, float]:
    """Stored bytes per step of each dataset over the file's episodes (and in total), for size estimates."""
    path = Path(path)
    with DemoDataset(path) as ds:
        per: dict[str, int] = {k: 0 for k in ds.schema}
        for e in ds.episodes:
            g = ds.f["episodes"][e.key]
            for k in per:
                per[k] += g[k].id.get_storage_size()
        n = max(ds.n_steps, 1)
        out = {k: v / n for k, v in per.items()}
        out["total"] = sum(per.values()) / n
        out["file"] = os.path.getsize(path) / n
        out["steps"] = ds.n_steps
        out["episodes"] = len(ds.episodes)
    return out
