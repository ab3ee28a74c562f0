"""The data synthesis pipeline (paper Sec. 3.4): RGB-only demo episodes -> grounded-sensor-image episodes.

For every RGB-only source episode (every step's token ``<None>``: PickPlace demos, any demo file's RGB
episodes) it makes ``per_episode`` *items*, each drawn from its own seeded generator
(``default_rng([seed, n, ...])``, n the item's global index), so the output does not depend on the number
of workers or on resuming:

- ``rgb`` (``keep_rgb_fraction``): the source episode as it is (token ``<None>``, the target noun in the
  singular as description, ``sensor_image`` = rgb), its instruction the source's or, half the time, a
  plain paraphrase (:func:`grammar.plain_instruction`);
- ``sense``: a modality and a target keyword drawn from the dictionary, injected into the instruction
  (:mod:`grammar`), the description from the generator (plural kind), the keyword's colour over the
  source's stored mask (:mod:`overlay`), a clone-shift negative in ``clone_fraction`` of them;
- ``compose`` (``compose_fraction``): a two-stage chain over this episode and a partner episode of the
  same source file, of two different modalities: TWO output episodes, stage 0 from this one's frames and
  stage 1 from the partner's, both with the composed instruction and each with its own stage index, token,
  keyword and description (frames are never concatenated).

Output: a synthetic demo file (``DemoWriter(..., sensors=(), synthetic=True)``). Item n's episodes have
seeds 2n (and 2n + 1 for a composition's second stage), env_id ``synth/<source env id>``; a resumed run
skips the seeds written (the run's settings are kept in the file's ``synthesis`` attribute and must
match). Workers (multiprocessing) synthesize; this process alone writes, in item order, with a bounded
number of items in flight (bounded memory).
"""

from __future__ import annotations

import json
import multiprocessing as mp
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from muse_envs.synthesis import grammar
from muse_envs.synthesis.describe import DescriptionGenerator, RuleDescriber, target_spec
from muse_envs.synthesis.dictionary import MODALITIES, Keyword, keywords, sample_colour, wrong_states
from muse_envs.synthesis.overlay import EDGE_DROP_MAX, find_shift, overlay
from muse_envs.episodes.demos import DESCRIPTION_DTYPE, EPISODE_ATTRS, EXPERT_PLAN, DemoDataset, DemoWriter
from muse_envs.episodes.labels import SENSOR_TOKENS, token_index, token_of

SOURCE_KEYS = ("rgb", "proprio", "action", "expert_action", "wrist_target", "mask", "target_px", "description",
               "token")
COPY_ATTRS = tuple(a for a in EPISODE_ATTRS if a not in ("env_id", "seed", "instruction", "steps")) + (
    "noise_on", "start_jitter", "start_offset")
RGB_TOKEN = token_index(SENSOR_TOKENS[0])


class SynthesisError(ValueError):
    """A synthesis run that cannot go on (no usable source episode, an output from other settings)."""


@dataclass(frozen=True)
class SynthConfig:
    """The settings that decide the output (kept in the file; a resume must use the same)."""

    per_episode: int = 4
    seed: int = 0
    keep_rgb_fraction: float = 0.2
    compose_fraction: float = 0.2
    clone_fraction: float = 0.3
    modalities: tuple[str, ...] = MODALITIES

    def __post_init__(self) -> None:
        if self.per_episode < 1:
            raise ValueError(f"per_episode must be >= 1, got {self.per_episode}")
        for name in ("keep_rgb_fraction", "compose_fraction", "clone_fraction"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v!r}")
        if self.keep_rgb_fraction + self.compose_fraction > 1.0:
            raise ValueError("keep_rgb_fraction + compose_fraction must be <= 1")
        bad = [m for m in self.modalities if m not in MODALITIES]
        if bad or not self.modalities:
            raise ValueError(f"modalities must be a non-empty subset of {MODALITIES}, got {self.modalities}")
        if self.compose_fraction > 0 and len(self.modalities) < 2:
            raise ValueError("compositions need at least two modalities")


@dataclass(frozen=True)
class Source:
    """One source file: its path and the indices (into its DemoDataset episodes) of RGB-only episodes."""

    path: str
    n_episodes: int
    eligible: tuple[int, ...]
    image_size: tuple[int, int]
    plan_chunk: int = 0  # steps of the expert's clean plan it records per step (0: none)


@dataclass(frozen=True)
class Item:
    n: int  # global item index
    src: int  # index into the sources
    episode: int  # source episode index
    kind: str  # "rgb" | "sense" | "compose"
    partner: int | None = None  # the composition's second-stage episode

    @property
    def seeds(self) -> tuple[int, ...]:
        return (2 * self.n, 2 * self.n + 1) if self.kind == "compose" else (2 * self.n,)


# ----------------------------------------------------------------------------------------------------
# sources and the plan
def scan_source(path: str | Path) -> Source:
    """Validate a source file (a clear error naming it if missing or corrupt) and list its RGB episodes."""
    path = Path(path)
    try:
        ds = DemoDataset(path, keys=("token",))
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such source demonstration file") from None
    with ds:
        if ds.synthetic:
            raise SynthesisError(f"{path}: is a synthetic file; synthesize from collected RGB demonstrations")
        eligible = tuple(e for e in range(len(ds.episodes))
                         if bool((ds.read_episode(e, ("token",))["token"] == RGB_TOKEN).all()))
        return Source(str(path), len(ds.episodes), eligible, tuple(ds.image_size), ds.plan_chunk)


def _kind(cfg: SynthConfig, n: int) -> str:
    r = np.random.default_rng([cfg.seed, n, 0]).random()
    return "rgb" if r < cfg.keep_rgb_fraction else "compose" if r < cfg.keep_rgb_fraction + cfg.compose_fraction \
        else "sense"


def plan(cfg: SynthConfig, sources: Sequence[Source]) -> Iterator[Item]:
    """Every item in order: per source (in the given order), per episode, ``per_episode`` items; item
    indices count every source episode (ineligible ones too), so they stay fixed for a source list."""
    offset = 0
    for i, s in enumerate(sources):
        for e in s.eligible:
            for j in range(cfg.per_episode):
                n = offset + e * cfg.per_episode + j
                kind = _kind(cfg, n)
                partner = None
                if kind == "compose":
                    others = [o for o in s.eligible if o != e]
                    if others:
                        partner = int(np.random.default_rng([cfg.seed, n, 1]).choice(others))
                    else:
                        kind = "sense"
                yield Item(n, i, e, kind, partner)
        offset += s.n_episodes * cfg.per_episode


# ----------------------------------------------------------------------------------------------------
# one item (runs in a worker)
_DATASETS: dict[str, DemoDataset] = {}


def _dataset(path: str) -> DemoDataset:
    if path not in _DATASETS:
        _DATASETS[path] = DemoDataset(path, keys=("token",))
    return _DATASETS[path]


def close_sources() -> None:
    for ds in _DATASETS.values():
        ds.close()
    _DATASETS.clear()


def _read(path: str, e: int) -> tuple[dict[str, np.ndarray], dict[str, Any], str]:
    ds = _dataset(path)
    arr = ds.read_episode(e, SOURCE_KEYS + ((EXPERT_PLAN,) if ds.plan_chunk else ()))
    key = ds.episodes[e].key
    raw = ds.f["episodes"][key].attrs
    attrs = {k: raw[k] for k in raw if k not in ("complete", "steps")}
    return arr, attrs, key


def _episode(arr, attrs, key, path, seed: int, instruction: str, description: str, modality: str,
             stage: int, n_stages: int, kind: str, sensor_image, mask, extras: dict) -> tuple[dict, dict]:
    T = len(arr["action"])
    steps = {k: arr[k] for k in ("rgb", "proprio", "action", "expert_action", "wrist_target", "target_px",
                                 EXPERT_PLAN) if k in arr}
    steps.update(mask=mask, sensor_image=sensor_image, stage=np.full(T, stage, np.int8),
                 token=np.full(T, token_index(token_of(modality)), np.int8),
                 description=np.full(T, description.encode("ascii"), dtype=DESCRIPTION_DTYPE))
    out = {k: attrs[k] for k in COPY_ATTRS if k in attrs}
    out.update(env_id=f"synth/{attrs['env_id']}", seed=int(seed), instruction=instruction, steps=T,
               modality=modality,
               stage_index=stage, n_stages=n_stages, synth_kind=kind, source_file=str(path),
               source_episode=key, source_seed=int(attrs["seed"]), **extras)
    return steps, out


def _sense_stage(rng, arr, kw: Keyword, clone_fraction: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """The stage's sensor_image, mask and extras (keyword, colour, clone_shift JSON)."""
    colour = sample_colour(rng, kw)
    colour["edge_drop"] = round(float(rng.uniform(0.0, EDGE_DROP_MAX)), 2)
    shift, clone = None, None
    if rng.random() < clone_fraction:
        shift = find_shift(arr["mask"], rng)
        if shift is not None:
            wrong = keywords(kw.modality, str(rng.choice(wrong_states(kw))))
            clone = {"dy": shift[0], "dx": shift[1], **sample_colour(rng, wrong[int(rng.integers(len(wrong)))])}
    img, mask = overlay(arr["rgb"], arr["mask"], kw.modality, colour["index"], colour["edge_drop"], shift,
                        clone["index"] if clone else None)
    return img, mask, {"keyword": kw.text, "colour": json.dumps(colour), "clone_shift": json.dumps(clone)}


def _pick_keyword(rng, modality: str) -> Keyword:
    kws = keywords(modality, target_only=True)
    return kws[int(rng.integers(len(kws)))]


def synthesize_item(item: Item, cfg: SynthConfig, sources: Sequence[Source],
                    describer: DescriptionGenerator | None = None) -> list[tuple[dict, dict]]:
    """The output episodes (steps, attrs) of one item."""
    describer = describer or RuleDescriber()
    src = sources[item.src]
    rng = np.random.default_rng([cfg.seed, item.n, 2])
    arr, attrs, key = _read(src.path, item.episode)
    try:
        spec = target_spec(str(attrs.get("subtask", "")), str(arr["description"][0]), attrs.get("env_kwargs"))
    except KeyError as e:
        raise SynthesisError(f"{src.path}: episode {key}: {e.args[0]}") from None
    seed = item.seeds[0]
    if item.kind == "rgb":
        instr = str(attrs["instruction"]) if rng.random() < 0.5 else grammar.plain_instruction(rng, spec)
        extras = {"keyword": "", "colour": "null", "clone_shift": "null"}
        return [_episode(arr, attrs, key, src.path, seed, instr, describer(spec, "rgb", instr), "rgb", 0, 1, "rgb",
                         arr["rgb"], arr["mask"], extras)]
    if item.kind == "sense":
        modality = cfg.modalities[int(rng.integers(len(cfg.modalities)))]
        kw = _pick_keyword(rng, modality)
        instr = grammar.sensing_instruction(rng, spec, kw)
        img, mask, extras = _sense_stage(rng, arr, kw, cfg.clone_fraction)
        return [_episode(arr, attrs, key, src.path, seed, instr, describer(spec, modality, instr), modality, 0, 1,
                         "sense", img, mask, extras)]
    # composition: this episode is stage 0, the partner stage 1, of two different modalities
    arr1, attrs1, key1 = _read(src.path, item.partner)
    try:
        spec1 = target_spec(str(attrs1.get("subtask", "")), str(arr1["description"][0]),
                            attrs1.get("env_kwargs"))
    except KeyError as e:
        raise SynthesisError(f"{src.path}: episode {key1}: {e.args[0]}") from None
    m0, m1 = (str(m) for m in rng.choice(list(cfg.modalities), size=2, replace=False))
    kw0, kw1 = _pick_keyword(rng, m0), _pick_keyword(rng, m1)
    instr = grammar.compose(rng, [(spec, kw0), (spec1, kw1)])
    out = []
    for stage, (a, at, k, sp, kw, s) in enumerate([(arr, attrs, key, spec, kw0, seed),
                                                    (arr1, attrs1, key1, spec1, kw1, item.seeds[1])]):
        img, mask, extras = _sense_stage(rng, a, kw, cfg.clone_fraction)
        out.append(_episode(a, at, k, src.path, s, instr, describer(sp, kw.modality, instr), kw.modality, stage, 2,
                            "compose", img, mask, extras))
    return out


# ----------------------------------------------------------------------------------------------------
# the run
_WORKER: dict[str, Any] = {}


def _init_worker(cfg: SynthConfig, sources: tuple[Source, ...]) -> None:
    _WORKER.update(cfg=cfg, sources=sources)


def _work(item: Item) -> tuple[Item, list[tuple[dict, dict]]]:
    return item, synthesize_item(item, _WORKER["cfg"], _WORKER["sources"])


@dataclass
class RunSummary:
    items: int = 0  # items synthesized in this run
    skipped: int = 0  # items already in the output (resume)
    episodes: int = 0  # episodes written in this run
    frames: int = 0  # frames written in this run
    sources: list = field(default_factory=list)


def run(sources: Sequence[str | Path], out: str | Path, cfg: SynthConfig = SynthConfig(), workers: int = 1,
        compression: str = "gzip", compression_level: int = 1, progress: bool = True,
        limit: int | None = None) -> RunSummary:
    """Synthesize ``sources`` into ``out`` (resumable). ``workers`` <= 1: in this process. ``limit``: at
    most that many items this run (benchmarks, tests)."""
    if not sources:
        raise SynthesisError("no source file given")
    srcs = tuple(scan_source(p) for p in sources)
    sizes = {s.image_size for s in srcs}
    if len(sizes) != 1:
        raise SynthesisError(f"source files have different image sizes {sorted(sizes)}; synthesize them apart")
    if not any(s.eligible for s in srcs):
        raise SynthesisError(f"no RGB-only episode (every step <None>) in {[s.path for s in srcs]}")
    settings = json.dumps({**asdict(cfg), "sources": [Path(s.path).name for s in srcs]}, sort_keys=True)
    summary = RunSummary(sources=[{"path": s.path, "episodes": s.n_episodes, "rgb_only": len(s.eligible)}
                                  for s in srcs])
    # The sources' expert plans (the chunk labels) are carried where every source has them, of one length.
    plans = {s.plan_chunk for s in srcs}
    plan_chunk = plans.pop() if len(plans) == 1 else 0
    pool = None
    if workers > 1:  # forked before any HDF5 file is open here
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        pool = ctx.Pool(workers, initializer=_init_worker, initargs=(cfg, srcs))
    else:
        _init_worker(cfg, srcs)
    try:
        with DemoWriter(out, sizes.pop(), sensors=(), synthetic=True, compression=compression,
                        compression_level=compression_level, plan_chunk=plan_chunk) as w:
            old = w.f.attrs.get("synthesis")
            if old is not None and (old.decode() if isinstance(old, bytes) else str(old)) != settings:
                raise SynthesisError(f"{out}: was synthesized with other settings ({old}); resume with those, or "
                                     f"choose another --out (asked: {settings})")
            w.f.attrs["synthesis"] = settings
            done = {s for _, s in w.done}
            todo = []
            for it in plan(cfg, srcs):
                if all(s in done for s in it.seeds):
                    summary.skipped += 1
                else:
                    todo.append(it)
            if limit is not None:
                todo = todo[:limit]
            bar = None
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(todo), unit="item", desc="synthesis", dynamic_ncols=True)
            for it, eps in _results(todo, pool, workers):
                for steps, attrs in eps:
                    if int(attrs["seed"]) in done:
                        continue  # the other stage of a composition a crash cut in half
                    w.write_episode(steps, attrs)
                    done.add(int(attrs["seed"]))
                    summary.episodes += 1
                    summary.frames += len(steps["action"])
                summary.items += 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(frames=summary.frames, refresh=False)
            if bar is not None:
                bar.close()
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        close_sources()
    return summary


def _results(todo: list[Item], pool, workers: int) -> Iterator[tuple[Item, list]]:
    """Results in item order; at most 2 x workers items in flight (bounded memory)."""
    if pool is None:
        for it in todo:
            yield _work(it)
        return
    inflight: deque = deque()
    it_iter = iter(todo)
    for it in it_iter:
        inflight.append(pool.apply_async(_work, (it,)))
        if len(inflight) >= 2 * workers:
            break
    while inflight:
        res = inflight.popleft().get()
        nxt = next(it_iter, None)
        if nxt is not None:
            inflight.append(pool.apply_async(_work, (nxt,)))
        yield res
