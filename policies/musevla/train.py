"""Training MuseVLA and its baselines on collected demonstrations (one loop, top to bottom).

    muse-bench train --policy musevla-rgb --config small --data data/demos.h5 --out runs/musevla_rgb

- Data: the demo file (``muse_envs.episodes.demos``) loaded into memory; labels are the expert's clean actions (the DART
  label when the demos were collected with noise) turned into absolute targets: the commanded wrist pose
  after the action (``wrist_target`` + the clean delta, clipped to the joint ranges) and the finger
  targets, chunked over ``chunk`` steps; with ``wrist_targets="relative"`` the chunk's wrist targets are
  offsets from the commanded pose at the sample (:func:`chunk_targets`). Token / description labels come from the task's stages (stored per
  step). The current target's pixel position is an auxiliary label (training only).
- Episodes are split once, by episode, into training and validation (``val_fraction``); the validation
  figures in the log are measured on episodes the model never trains on.
- Every variant gets the same data, steps, batch size, seed and hyperparameters; only its switches differ.
- How a step runs (``SpeedLevers``, all on by default, none changes what is computed beyond float32
  rounding): text padding trimmed to the batch's longest sequence, sensor images built once in
  :func:`prepare`, fused AdamW, a foreach EMA update; one torch thread in ``small``.
- Resumable: every ``checkpoint_every`` steps the policy checkpoint (``<out>/``, what ``policies.load``
  takes: EMA weights, config, tokenizer, loss log) and the training state (``<out>.train/step_N/``: raw
  weights, optimizer, RNG states) are written, each atomically, the training state first; a killed run
  started again with the same command continues from the last step both agree on.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import shutil
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from policies.checkpoint import CheckpointError, config_from_dict, read_checkpoint
from muse_envs.episodes.demos import EXPERT_PLAN, PLACE_PX, DemoDataset, chunk_index, data_hash
from muse_envs.episodes.labels import SENSOR_TOKENS, TOKEN_SENSOR
from policies.musevla.anchor import filled_pixels, pixel_anchor, pixel_to_unit, stage_start_pixels
from policies.musevla.config import SENSORS, VARIANTS, MuseVLAConfig, make_config
from policies.musevla.model import IMAGE_TYPES
from policies.musevla.policy import (WRIST_SCALE, MuseVLAPolicy, default_corpus, sensor_images, state_vector,
                                     variant_name)
from policies.musevla.tokenizer import EOS, PAD, SENSOR_IDS, SEP, TextTokenizer

TOKEN_SENSOR_OF = [TOKEN_SENSOR[t] for t in SENSOR_TOKENS]  # token index -> sensor name (None for <None>)
STATE_FILE = "state.json"
OPT_FILE = "train_state.safetensors"


@dataclass
class TrainData:
    """Everything the loop indexes, as in-memory arrays (N steps)."""

    arrays: dict[str, np.ndarray]
    actions: np.ndarray  # (N, 18) absolute targets
    state: np.ndarray  # (N, 42) proprio + commanded wrist
    instr_ids: np.ndarray  # (N, Li) int64, PAD-padded
    gen_ids: np.ndarray  # (N, Lg) int64: <sep> token desc... <eos>, PAD-padded
    train_idx: np.ndarray
    val_idx: np.ndarray
    wrist_lo: np.ndarray
    wrist_hi: np.ndarray
    sensor_imgs: np.ndarray | None = None  # (N, S, H, W, 3) uint8, precomputed in prepare (cache_images)
    sensor_types: np.ndarray | None = None  # (N, S) int64
    synth_idx: np.ndarray | None = None  # training rows from a synthetic file (empty without one)
    rgb_tokens: np.ndarray | None = None  # (K, N, T, d) float32: a frozen encoder's tokens (cache_tokens)
    sensor_tokens: np.ndarray | None = None  # (K, N, S, T, d) float32
    token_shifts: np.ndarray | None = None  # (K, N, 2) int64 (dx, dy) of each cached version (copy 0: none)
    plan: np.ndarray | None = None  # (N, chunk, 18) float32: the expert's clean plan (chunk_labels="plan")
    choice_idx: np.ndarray | None = None  # choice-only training rows (scene prefixes with choice_rows > 0)
    choice_only: np.ndarray | None = None  # (N,) bool: rows that train no action term (choice_rows > 0)
    anchor: np.ndarray | None = None  # (N, 2) float32: the target's table point (wrist_targets="target")
    anchor_ok: np.ndarray | None = None  # (N,) bool: rows whose episode shows its target (others: no action term)
    place: np.ndarray | None = None  # (N, 2) float32: the basket's table point (config place_input)


@dataclass(frozen=True)
class SpeedLevers:
    """How a training step is executed, not what it computes (issue 18 item 5; each is tested to give the
    same loss with and without it, tests/policies/test_train_speed.py; benchmarks/studies/train_speed.py times them):

    - ``trim_text``: a batch's instruction / generated-text columns are cut to its longest sequence instead of
      the config's maximum. Padding keys are masked out of every query, so the result is the same up to
      float32 summation order (the kernels' reductions run over fewer keys).
    - ``cache_images``: the sensor images are built once in :func:`prepare` instead of per batch (they are a
      function of the stored step alone; the random shift is applied per batch afterwards): identical. The
      heatmaps and masks are then dropped from memory (the images replace them).
    - ``fused_adamw``: ``torch.optim.AdamW(fused=True)`` where this torch build has it (else the default
      foreach one): the same update up to float32 rounding.
    - ``foreach_ema``: the EMA update as one ``torch._foreach_lerp_`` over all parameters: identical.
    - ``outputs_only``: the last transformer block computes only the outputs a loss reads (the generated
      positions and the cognition token; :meth:`MuseVLAModel.forward_sequence`), not those of the image and
      instruction tokens, which only the earlier blocks' keys and values need: the same loss and gradients
      up to float32 summation order (issue 28 item 4: the step's cost is its matrix products).
    """

    trim_text: bool = True
    cache_images: bool = True
    fused_adamw: bool = True
    foreach_ema: bool = True
    outputs_only: bool = True


SLOW = SpeedLevers(False, False, False, False, False)
"""The loop as it was before issue 18 item 5 (benchmarks/studies/train_speed.py's baseline)."""


def wrist_ranges() -> tuple[np.ndarray, np.ndarray]:
    """The wrist joints' ranges from the hand model (robot constants the policy's integrator needs)."""
    import gymnasium as gym

    import muse_envs  # noqa: F401  (registers the IDs)

    env = gym.make("MuseEnvs/PickPlace-v0", image_size=16)
    r = env.unwrapped.hand.ranges[:6].copy()
    env.close()
    return r[:, 0], r[:, 1]


def absolute_targets(wrist_target: np.ndarray, expert_action: np.ndarray, lo: np.ndarray, hi: np.ndarray
                     ) -> np.ndarray:
    """(N, 18): the wrist pose the clean action commands (the env's integration rule) + finger targets."""
    wrist = np.clip(wrist_target + np.clip(expert_action[:, :6], -1, 1) * WRIST_SCALE, lo, hi)
    return np.concatenate([wrist, np.clip(expert_action[:, 6:], -1, 1)], 1).astype(np.float32)


def chunk_targets(cfg: MuseVLAConfig, data: "TrainData", idx: np.ndarray, rows: np.ndarray | None = None
                  ) -> np.ndarray:
    """(B, chunk, 18) float32 training labels of the samples ``idx`` in the config's frame: with
    ``chunk_labels="plan"`` the expert's clean plan from each sample's state (``data.plan``), with "path" the
    absolute targets of the chunk's rows (the commanded path as executed); with ``wrist_targets="relative"``
    the wrist part minus the commanded pose at planning time (``wrist_target`` at the sample, the state the
    policy sees; fingers stay absolute)."""
    a = data.arrays
    idx = np.asarray(idx)
    if idx.dtype.kind not in "iu":  # a cast would turn a boolean mask into rows 0 and 1 without a word
        raise TypeError(f"chunk_targets takes integer sample rows (the indexing below copies), got {idx.dtype}")
    if cfg.chunk_labels == "plan":
        out = data.plan[idx]
    else:
        if rows is None:
            rows, _ = chunk_index(a["episode_start"], a["episode_len"], a["episode_row"][idx], idx, cfg.chunk)
        out = data.actions[rows]
    if cfg.wrist_targets != "absolute":  # out is a copy (integer-array indexing): edit in place
        origin = a["proprio"][idx, :6] if cfg.wrist_targets == "measured" else a["wrist_target"][idx]
        origin = origin.astype(np.float32)  # a copy
        if cfg.anchored:  # x, y from the target's table point
            origin[:, :2] = data.anchor[idx]
        out[..., :6] -= origin[:, None, :]
    return out


def _check_plans(path: Path, ds: DemoDataset, cfg: MuseVLAConfig, eps: list[int] | None = None) -> None:
    """chunk_labels="plan" needs the file's expert plans, at least ``chunk`` steps of them; "path" labels
    refuse scene prefixes (``collect --prefix-steps``) among the episodes that train (``eps``, default all):
    their rows end before the chunks they would label. Prefixes of IDs the selection leaves out are no bar."""
    chosen = set(range(len(ds.episodes)) if eps is None else eps)
    prefixes = sum(e.prefix_steps > 0 for i, e in enumerate(ds.episodes) if i in chosen)
    if cfg.chunk_labels != "plan" and prefixes:
        raise ValueError(f"{path}: holds {prefixes} scene prefixes (collect --prefix-steps), whose chunks run past "
                         "their last row; train them with chunk_labels='plan'")
    if cfg.chunk_labels == "plan" and ds.plan_chunk < cfg.chunk:
        have = f"plans of {ds.plan_chunk} steps" if ds.plan_chunk else "no expert plans"
        raise ValueError(f"{path}: has {have}; chunk_labels='plan' needs {cfg.chunk} (collect with "
                         f"--plan-chunk {cfg.chunk}, or train with chunk_labels='path')")


def _init_checkpoint(cfg: MuseVLAConfig, variant: str):
    """The checkpoint ``init_weights`` names, read whole and checked (a missing or corrupt folder, another
    variant or a checkpoint without a tokenizer is refused with its name) before any data loads."""
    try:
        ck = read_checkpoint(cfg.init_weights)
    except CheckpointError as e:
        raise CheckpointError(f"init_weights: {e}") from None
    # every MuseVLA row saves as policy "musevla"; the row (musevla-rgb, pi0-raw, ...) is its config's switches
    row = ck.policy
    if ck.policy == "musevla":
        row = variant_name(config_from_dict(MuseVLAConfig, ck.config, cfg.init_weights))
    if row != variant:
        raise CheckpointError(f"init_weights {cfg.init_weights}: is a {row!r} checkpoint; this run trains "
                              f"{variant!r}")
    if ck.tokenizer_json is None:
        raise CheckpointError(f"init_weights {cfg.init_weights}: holds no tokenizer")
    return ck


def _pad(seqs: list[list[int]], length: int) -> np.ndarray:
    out = np.full((len(seqs), length), PAD, dtype=np.int64)
    for i, s in enumerate(seqs):
        s = s[:length]
        out[i, :len(s)] = s
    return out


# Synthetic episodes' rows get episode numbers from here on in the merged arrays (they never enter validation).
SYNTH_EPISODE_BASE = 1_000_000


def _load_synthetic(path: Path, cfg: MuseVLAConfig) -> tuple[dict[str, np.ndarray], DemoDataset]:
    """A synthetic file's steps (``muse_envs.episodes.demos``, "Synthetic files") with their sensor images already made
    (``sensor_imgs`` / ``sensor_types``): the synthesized grounded image for MuseVLA, none for the RGB rows."""
    from muse_envs.episodes.demos import SENSOR_IMAGE

    ds = DemoDataset(path, chunk=cfg.chunk)
    if not ds.synthetic:
        raise ValueError(f"{path}: is not a synthetic demo file (write one with `python -m muse_envs.synthesis`)")
    if ds.image_size != (cfg.image_size, cfg.image_size):
        raise ValueError(f"{path}: synthetic episodes are {ds.image_size} px, the config wants {cfg.image_size}")
    if cfg.wrist_targets == "target_start":
        raise ValueError(f"{path}: synthetic episodes are not read with wrist_targets='target_start' (their stage "
                         "starts are not kept); use 'target'")
    if cfg.place_input:
        raise ValueError(f"{path}: synthetic episodes carry no basket pixel (place_px), which place_input reads")
    if cfg.sensor_input not in ("none", "grounded_selected"):
        raise ValueError(f"{path}: synthetic episodes carry grounded sensor images only, which sensor_input "
                         f"{cfg.sensor_input!r} does not take (its rows read raw heatmaps)")
    keys = ["rgb", "proprio", "instruction", "token", "description", "target_px", "wrist_target", "expert_action",
            SENSOR_IMAGE]
    _check_plans(path, ds, cfg)
    if cfg.chunk_labels == "plan":
        keys.append(EXPERT_PLAN)
    a = ds.load_all(keys)
    if EXPERT_PLAN in a:
        a[EXPERT_PLAN] = a[EXPERT_PLAN][:, :cfg.chunk]
    N, H = len(a["token"]), cfg.image_size
    if cfg.sensor_input == "none":
        a["sensor_imgs"], a["sensor_types"] = np.zeros((N, 0, H, H, 3), np.uint8), np.zeros((N, 0), np.int64)
    else:
        sensor = [TOKEN_SENSOR_OF[int(k)] for k in a["token"]]
        a["sensor_imgs"] = a.pop(SENSOR_IMAGE)[:, None]
        a["sensor_types"] = np.array([[IMAGE_TYPES[s or "rgb"]] for s in sensor], dtype=np.int64)
    a.pop(SENSOR_IMAGE, None)
    return a, ds


def _merge(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Rows of ``b`` appended to ``a`` (the keys both have), chunk bookkeeping and episode numbers offset."""
    n_rows, n_eps = len(a["token"]), len(a["episode_len"])
    out = {}
    for k in a:
        if k not in b:
            continue
        v = b[k]
        if k == "episode_start":
            v = v + n_rows
        elif k == "episode_row":
            v = v + n_eps
        elif k == "episode":
            v = v + SYNTH_EPISODE_BASE
        out[k] = np.concatenate([a[k], v])
    return out


def prepare(path: Path, cfg: MuseVLAConfig, tokenizer: TextTokenizer | None, ids: list[str] | None = None,
            val_fraction: float = 0.05, seed: int = 0, cache_images: bool = False, synth_path: Path | None = None
            ) -> tuple[TrainData, TextTokenizer, DemoDataset]:
    """Load the demos into memory (see the module docstring). ``cache_images``: build every step's sensor
    images now (:class:`SpeedLevers`) and drop the heatmaps and masks they were made from. ``synth_path``: a
    synthetic file (``muse_envs.synthesis``) whose steps join the training split (``data.synth_idx``; the
    validation split stays collected episodes only); it needs ``cache_images``."""
    ds = DemoDataset(path, chunk=cfg.chunk)
    if ds.synthetic:
        raise ValueError(f"{path}: is a synthetic demo file; pass it as the synthetic data (--synth), the "
                         "collected demos as --data")
    if ds.image_size != (cfg.image_size, cfg.image_size):
        raise ValueError(f"{path}: demos are {ds.image_size} px, the config wants {cfg.image_size}; collect "
                         f"with --image-size {cfg.image_size}")
    if synth_path is not None and not cache_images:
        raise ValueError("synthetic data needs the cached sensor images (SpeedLevers.cache_images)")
    eps = [i for i, e in enumerate(ds.episodes) if ids is None or e.env_id in ids]
    if not eps:
        raise ValueError(f"{path}: no episodes of {ids}")
    keys = ["rgb", "proprio", "instruction", "token", "description", "mask", "target_px", "wrist_target",
            "expert_action"]
    _check_plans(path, ds, cfg, eps)
    if cfg.chunk_labels == "plan":
        keys.append(EXPERT_PLAN)
    if cfg.wrist_targets == "target_start":
        keys.append("stage")
    if cfg.place_input:
        if not ds.place:
            raise ValueError(f"{path}: place_input needs the basket's pixel at every step (place_px), which this "
                             "file does not record: collect it again with this version of muse-bench collect")
        keys.append(PLACE_PX)
    if cfg.sensor_input != "none":
        keys += list(SENSORS)
    a = ds.load_all(keys, episodes=eps)
    if EXPERT_PLAN in a:  # a file's plans may run longer than the chunk
        a[EXPERT_PLAN] = a[EXPERT_PLAN][:, :cfg.chunk]
    syn = None
    if synth_path is not None:
        syn, sds = _load_synthetic(Path(synth_path), cfg)
        sds.close()
    if tokenizer is None:
        texts = list(a["instruction"]) + list(a["description"])
        if syn is not None:
            texts += list(syn["instruction"]) + list(syn["description"])
        texts = list(dict.fromkeys(texts)) + default_corpus()
        tokenizer = TextTokenizer.train(texts, vocab_size=cfg.vocab_size)
    cache: dict[str, list[int]] = {}

    def enc(t: str) -> list[int]:
        if t not in cache:
            cache[t] = tokenizer.encode(t)
        return cache[t]

    n_real = len(a["token"])
    if syn is not None:
        a["sensor_imgs"], a["sensor_types"] = _sensor_images_of(cfg, a, np.arange(n_real))
        for k in (*SENSORS, "mask"):
            a.pop(k, None)
        a = _merge(a, syn)
    instr = _pad([enc(t) for t in a["instruction"]], cfg.max_instr_tokens)
    tok_ids = [SENSOR_IDS[SENSOR_TOKENS[int(k)]] for k in a["token"]]
    if cfg.generates_description:
        gen = [[SEP, k] + enc(d)[:cfg.max_desc_tokens] + [EOS] for k, d in zip(tok_ids, a["description"])]
        glen = cfg.max_desc_tokens + 3
    elif cfg.generates_token:
        gen, glen = [[SEP, k, EOS] for k in tok_ids], 3
    else:
        gen, glen = [[SEP] for _ in tok_ids], 1
    lo, hi = wrist_ranges()
    actions = absolute_targets(a["wrist_target"], a["expert_action"], lo, hi)
    state = state_vector(cfg, a["proprio"], a["wrist_target"])
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(eps))
    n_val = max(1, int(round(val_fraction * len(eps)))) if len(eps) > 1 else 0
    val_eps = set(np.asarray(eps)[order[:n_val]].tolist())
    is_val = np.isin(a["episode"], list(val_eps))
    is_syn = np.arange(len(a["token"])) >= n_real
    data = TrainData(a, actions, state, instr, _pad(gen, glen), np.flatnonzero(~is_val), np.flatnonzero(is_val),
                     lo.astype(np.float32), hi.astype(np.float32))
    if cfg.chunk_labels == "plan":
        data.plan = np.ascontiguousarray(a.pop(EXPERT_PLAN), dtype=np.float32)
    data.synth_idx = np.flatnonzero(is_syn & ~is_val)
    data.train_idx = np.flatnonzero(~is_syn & ~is_val)
    if cfg.choice_rows > 0:  # scene prefixes become choice-only rows drawn on top of every batch
        chosen = set(eps)
        prefix_eps = [e.index for e in ds.episodes if e.prefix_steps > 0 and e.index in chosen]
        if not prefix_eps:
            raise ValueError(f"{path}: choice_rows={cfg.choice_rows} needs scene prefixes (muse-bench collect "
                             "--prefix-steps), and the file holds none of the chosen IDs")
        is_pre = np.isin(a["episode"], prefix_eps) & ~is_syn
        data.choice_only = is_pre
        data.choice_idx = np.flatnonzero(is_pre & ~is_val)
        data.train_idx = np.flatnonzero(~is_syn & ~is_val & ~is_pre)
    if cfg.anchored:  # the table point of each row's target pixel (a hidden one: its neighbour's), or of the
        # pixel its stage began with (target_start)
        if cfg.wrist_targets == "target_start":
            px, data.anchor_ok = stage_start_pixels(a["target_px"], a["episode"], a["stage"])
        else:
            px, data.anchor_ok = filled_pixels(a["target_px"], a["episode"])
        data.anchor = np.where(data.anchor_ok[:, None], pixel_anchor(px, cfg.image_size), 0.0).astype(np.float32)
    if cfg.place_input:  # the basket where the episode first shows it (acting: the first chunk's mask); an
        # episode that never shows it reads a zero offset, as acting does
        ppx, pok = stage_start_pixels(a.pop(PLACE_PX), a["episode"], np.zeros(len(a["episode"]), np.int64))
        data.place = np.where(pok[:, None], pixel_anchor(ppx, cfg.image_size), data.anchor).astype(np.float32)
    if syn is not None:
        data.sensor_imgs, data.sensor_types = a.pop("sensor_imgs"), a.pop("sensor_types")
    elif cache_images:
        data.sensor_imgs, data.sensor_types = _sensor_images_of(cfg, a, np.arange(len(actions)))
        for k in (*SENSORS, "mask"):
            a.pop(k, None)
    return data, tokenizer, ds


def _sensor_images_of(cfg: MuseVLAConfig, a: dict[str, np.ndarray], idx: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(B, S, H, W, 3) uint8 sensor images and (B, S) types of the steps ``idx`` from the stored pieces."""
    imgs, types = [], []
    for i in idx:
        token = SENSOR_TOKENS[int(a["token"][i])]
        heat = {s: a[s][i].astype(np.float32) for s in SENSORS if s in a}
        im, ty = sensor_images(cfg, a["rgb"][i], token, heat, a["mask"][i])
        imgs.append(im)
        types.append(ty)
    return np.stack(imgs), np.stack(types)


def set_normalisation(model, data: TrainData) -> None:
    """Action range (min-max to [-1, 1], 2 % margin, per dimension over every chunk step (over the training
    rows of both the collected and any synthetic file: the model emits both); with
    ``action_norm="step"`` per chunk step and dimension, over the same chunks) and state
    mean/std from the training split. The range is that of the labels in the config's frame (absolute
    targets: the training rows' own targets, as before the switch; relative: the chunks' offsets)."""
    rows = data.train_idx if data.synth_idx is None else np.concatenate([data.train_idx, data.synth_idx])
    if model.cfg.action_norm == "step":  # one range per chunk step and dimension: (chunk, 18)
        acts = chunk_targets(model.cfg, data, rows)
    elif model.cfg.wrist_targets != "absolute":
        acts = chunk_targets(model.cfg, data, rows).reshape(-1, data.actions.shape[1])
    else:  # a chunk's rows are rows of its own (training) episode: the same set as the rows themselves
        acts = data.actions[rows]
    lo, hi = acts.min(0), acts.max(0)
    span = np.maximum(hi - lo, 1e-3)
    model.act_lo.copy_(torch.from_numpy(lo - 0.02 * span))
    model.act_hi.copy_(torch.from_numpy(hi + 0.02 * span))
    st = data.state[data.train_idx]
    model.state_mean.copy_(torch.from_numpy(st.mean(0)))
    model.state_std.copy_(torch.from_numpy(np.maximum(st.std(0), 1e-3)))
    model.wrist_lo.copy_(torch.from_numpy(data.wrist_lo))
    model.wrist_hi.copy_(torch.from_numpy(data.wrist_hi))


def make_batch(cfg: MuseVLAConfig, data: TrainData, idx: np.ndarray, rng: np.random.Generator,
               augment: bool, trim_text: bool = True) -> dict[str, torch.Tensor]:
    """One batch of the steps ``idx``. Sensor images come from ``data.sensor_imgs`` when :func:`prepare`
    cached them, else are built here; ``trim_text`` cuts the text columns to the batch's longest sequence
    (:class:`SpeedLevers`)."""
    a = data.arrays
    rows, _pad_mask = chunk_index(a["episode_start"], a["episode_len"], a["episode_row"][idx], idx, cfg.chunk)
    rgb = a["rgb"][idx]
    if data.sensor_imgs is not None:
        imgs, types = data.sensor_imgs[idx], data.sensor_types[idx]
    else:
        imgs, types = _sensor_images_of(cfg, a, idx)
    instr, gen = data.instr_ids[idx], data.gen_ids[idx]
    if trim_text:  # padding is masked out of every query: only the kernels' summation order changes
        instr = instr[:, :max(1, int((instr != PAD).sum(1).max()))]
        gen = gen[:, :max(1, int((gen != PAD).sum(1).max()))]
    txy = a["target_px"][idx].astype(np.float32)
    H = cfg.image_size
    tokens = data.rgb_tokens is not None  # a frozen encoder's cached tokens (cache_tokens)
    version = np.zeros(len(idx), np.int64)
    shift = np.zeros((len(idx), 2), np.float32)  # each sample's augmentation shift (px), for expert_target
    if tokens and augment and len(data.rgb_tokens) > 1:  # one cached version per sample, its shift with it
        version = rng.integers(0, len(data.rgb_tokens), len(idx))
        shift = data.token_shifts[version, idx].astype(np.float32)
        txy = txy + shift
    if augment and cfg.shift_px > 0 and not tokens:
        # one random shift per sample, the same for all of its images (replicate padding)
        s = cfg.shift_px
        dx, dy = rng.integers(-s, s + 1, len(idx)), rng.integers(-s, s + 1, len(idx))
        rgb = _shift(rgb, dx, dy, s)
        if imgs.shape[1]:
            imgs = np.stack([_shift(imgs[:, k], dx, dy, s) for k in range(imgs.shape[1])], 1)
        shift = shift + np.stack([dx, dy], 1).astype(np.float32)
        txy = txy + np.stack([dx, dy], 1)
    valid = np.isfinite(txy).all(1)
    txy = np.where(valid[:, None], pixel_to_unit(txy, H), 0.0).astype(np.float32)
    extra = {} if data.choice_only is None else {"action_valid": torch.from_numpy(~data.choice_only[idx])}
    if cfg.anchored:  # rows with no table point to label them in train no action term
        extra["anchor"] = torch.from_numpy(data.anchor[idx])
        if cfg.place_input:
            extra["place"] = torch.from_numpy(data.place[idx])
        ok = data.anchor_ok[idx] if data.choice_only is None else data.anchor_ok[idx] & ~data.choice_only[idx]
        extra["action_valid"] = torch.from_numpy(ok)
    if cfg.expert_target:  # the shift in the aux label's [-1, 1] units: the expert reads the unshifted estimate
        extra["shift_xy"] = torch.from_numpy(shift * (2.0 / H))
    return extra | {
        "rgb": torch.from_numpy(rgb), "sensor_imgs": torch.from_numpy(imgs), "sensor_types": torch.from_numpy(types),
        "instr_ids": torch.from_numpy(instr), "instr_valid": torch.from_numpy(instr != PAD),
        "gen_ids": torch.from_numpy(gen), "gen_valid": torch.from_numpy(gen != PAD),
        "state": torch.from_numpy(data.state[idx]), "actions": torch.from_numpy(chunk_targets(cfg, data, idx, rows)),
        "target_xy": torch.from_numpy(txy), "target_valid": torch.from_numpy(valid),
    } | ({"rgb_tokens": torch.from_numpy(data.rgb_tokens[version, idx]),
          "sensor_tokens": torch.from_numpy(data.sensor_tokens[version, idx])} if tokens else {})


def init_encoder(model, cfg: MuseVLAConfig, data: TrainData, progress: bool = False) -> None:
    """The encoder as the config asks: the pretrained weights loaded (``encoder_init``: the same for every
    row, policies.musevla.pretrain) and, with ``freeze_encoder``, kept fixed with every image's tokens cached
    into ``data`` (:func:`cache_tokens`). ``train()`` and benchmarks.studies.train_speed share it."""
    if cfg.encoder_init:
        from policies.musevla.pretrain import load_encoder

        load_encoder(cfg.encoder_init, model.encoder)
    if cfg.freeze_encoder:
        for prm in model.encoder.parameters():
            prm.requires_grad_(False)
        cache_tokens(model.encoder, data, progress=progress, copies=cfg.shift_copies, shift_px=cfg.shift_px,
                     seed=cfg.seed)


@torch.no_grad()
def cache_tokens(encoder, data: TrainData, chunk: int = 256, progress: bool = False, copies: int = 1,
                 shift_px: int = 0, seed: int = 0) -> None:
    """A frozen encoder's tokens of every RGB frame and cached sensor image, computed once (``freeze_encoder``):
    :func:`make_batch` then hands them to the model, which skips its encoder; equal to running it per batch
    on the same images (tests/policies/test_pretrain.py). ``copies`` versions of each sample (config
    ``shift_copies``): version 0 unshifted, each other one with all of the sample's images shifted by one
    draw of (dx, dy) within ``shift_px`` (seeded by ``seed``), as :func:`make_batch` shifts them per batch."""
    if data.sensor_imgs is None:
        raise ValueError("freeze_encoder needs the cached sensor images (SpeedLevers.cache_images)")
    rgb = data.arrays["rgb"]
    N, S = len(rgb), data.sensor_imgs.shape[1]
    rng = np.random.default_rng([int(seed), 11])
    shifts = np.zeros((copies, N, 2), np.int64)
    if copies > 1:
        shifts[1:] = rng.integers(-shift_px, shift_px + 1, (copies - 1, N, 2))
    was = encoder.training
    encoder.eval()
    rgb_tok, sens_tok = None, None
    for c in range(copies):
        desc = "cache encoder tokens" + (f" ({c + 1}/{copies})" if copies > 1 else "")
        for k in tqdm(range(0, N, chunk), desc=desc, disable=not progress, dynamic_ncols=True):
            sl = slice(k, k + chunk)
            x = rgb[sl]
            im = data.sensor_imgs[sl]
            if c:
                dx, dy = shifts[c, sl, 0], shifts[c, sl, 1]
                x = _shift(x, dx, dy, shift_px)
                if S:
                    im = np.stack([_shift(im[:, j], dx, dy, shift_px) for j in range(S)], 1)
            t = encoder(torch.from_numpy(np.ascontiguousarray(x))).numpy()
            if rgb_tok is None:
                rgb_tok = np.empty((copies, N, *t.shape[1:]), np.float32)
                sens_tok = np.empty((copies, N, S, *t.shape[1:]), np.float32)
            rgb_tok[c, sl] = t
            if S:
                sens_tok[c, sl] = encoder(torch.from_numpy(np.ascontiguousarray(im.reshape(-1, *im.shape[2:]))))\
                    .numpy().reshape(len(im), S, *t.shape[1:])
    encoder.train(was)
    data.rgb_tokens, data.sensor_tokens, data.token_shifts = rgb_tok, sens_tok, shifts


def _shift(x: np.ndarray, dx: np.ndarray, dy: np.ndarray, s: int) -> np.ndarray:
    """Shift each image (B, H, W, C) by (dx, dy) pixels, replicating the border."""
    B, H, W = x.shape[:3]
    p = np.pad(x, ((0, 0), (s, s), (s, s), (0, 0)), mode="edge")
    out = np.empty_like(x)
    for b in range(B):
        y0, x0 = s - int(dy[b]), s - int(dx[b])
        out[b] = p[b, y0:y0 + H, x0:x0 + W]
    return out


@torch.no_grad()
def evaluate(model, cfg: MuseVLAConfig, data: TrainData, n: int = 256, seed: int = 1, trim_text: bool = True
             ) -> dict[str, float]:
    """Validation figures on held-out episodes: the action loss, the sensor-token accuracy (teacher-forced
    first generated position) and the auxiliary target error in pixels."""
    if len(data.val_idx) == 0:
        return {}
    rng = np.random.default_rng(seed)
    idx = rng.choice(data.val_idx, size=min(n, len(data.val_idx)), replace=False)
    was_training = model.training
    model.eval()
    torch.manual_seed(seed)
    out: dict[str, list[float]] = {}
    for k in range(0, len(idx), cfg.batch_size):
        b = make_batch(cfg, data, idx[k:k + cfg.batch_size], rng, augment=False, trim_text=trim_text)
        _, logs = model.loss(b)
        for key, v in logs.items():
            out.setdefault(f"val_{key}", []).append(v)
    model.train(was_training)
    return {k: float(np.mean(v)) for k, v in out.items()}


def _save_train_state(folder: Path, step: int, model, opt, np_rng: np.random.Generator, extra: dict) -> None:
    from safetensors.torch import save_file

    tmp = folder.parent / f".{folder.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    tensors = {f"model.{k}": v.detach().contiguous() for k, v in model.state_dict().items()}
    osd = opt.state_dict()
    scalars = {}
    for pid, st in osd["state"].items():
        for k, v in st.items():
            if torch.is_tensor(v):
                tensors[f"opt.{pid}.{k}"] = v.contiguous()
            else:
                scalars[f"{pid}.{k}"] = v
    tensors["torch_rng"] = torch.get_rng_state()
    save_file(tensors, str(tmp / OPT_FILE))
    state = {"step": step, "param_groups": osd["param_groups"], "opt_scalars": scalars,
             "np_rng": np_rng.bit_generator.state} | extra
    (tmp / STATE_FILE).write_text(json.dumps(state))
    if folder.exists():
        shutil.rmtree(folder)
    os.replace(tmp, folder)


def _load_train_state(folder: Path, model, opt) -> dict:
    from safetensors.torch import load_file

    try:
        state = json.loads((folder / STATE_FILE).read_text())
        tensors = load_file(str(folder / OPT_FILE))
    except (OSError, ValueError) as e:
        raise CheckpointError(f"{folder}: training state unreadable ({e}); delete it to restart") from None
    model.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
    osd = opt.state_dict()
    new_state: dict = {}
    for pid in (q for g in osd["param_groups"] for q in g["params"]):
        st = {k.split(".", 2)[2]: v for k, v in tensors.items() if k.startswith(f"opt.{pid}.")}
        st |= {k.split(".", 1)[1]: v for k, v in state["opt_scalars"].items() if k.split(".")[0] == str(pid)}
        if st:
            new_state[pid] = st
    opt.load_state_dict({"state": new_state, "param_groups": state["param_groups"]})
    torch.set_rng_state(tensors["torch_rng"])
    return state


def lr_at(step: int, cfg: MuseVLAConfig) -> float:
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    p = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return cfg.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, p)))


def make_optimizer(model, cfg: MuseVLAConfig, fused: bool = True) -> torch.optim.AdamW:
    """AdamW, weight decay on matrices only; ``fused`` where this torch build has a fused CPU kernel (else
    the default implementation: the same update up to float32 rounding)."""
    trained = [p for p in model.parameters() if p.requires_grad]  # a frozen encoder's weights are not
    decay = [p for p in trained if p.ndim >= 2]
    no_decay = [p for p in trained if p.ndim < 2]
    groups = [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
    if fused:
        try:
            return torch.optim.AdamW(groups, lr=cfg.lr, betas=(0.9, 0.99), fused=True)
        except (RuntimeError, TypeError, ValueError):  # no fused kernel for this build or device
            pass
    return torch.optim.AdamW(groups, lr=cfg.lr, betas=(0.9, 0.99))


EMA_DECAY = 0.995


def make_ema(model):
    """The EMA copy of ``model``: eval mode, no gradients (``ema_update`` moves it after each step)."""
    ema = copy.deepcopy(model).eval()
    for p in ema.parameters():
        p.requires_grad_(False)
    return ema


@torch.no_grad()
def ema_update(ema, model, step: int, foreach: bool = True) -> None:
    """ema <- lerp(ema, model, 1 - d) with the warmed-up decay d; buffers copied."""
    d = min(EMA_DECAY, (1 + step) / (10 + step))
    if foreach:
        torch._foreach_lerp_(list(ema.parameters()), list(model.parameters()), 1 - d)
        torch._foreach_copy_(list(ema.buffers()), list(model.buffers()))
        return
    for pe, pm in zip(ema.parameters(), model.parameters()):
        pe.lerp_(pm, 1 - d)
    for be, bm in zip(ema.buffers(), model.buffers()):
        be.copy_(bm)


def optimizer_step(model, opt, ema, batch: dict, step: int, foreach_ema: bool = True, outputs_only: bool = True
                   ) -> tuple[torch.Tensor, dict]:
    """One training step on ``batch`` (the learning rate already set): loss, backward, clip at 1.0, AdamW,
    EMA (none when ``ema`` is None); returns the loss and its logged terms. The training loop, the speed-lever
    tests and ``benchmarks.studies.choice_learn`` share it."""
    loss, logs = model.loss(batch, outputs_only)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
    opt.step()
    if ema is not None:
        ema_update(ema, model, step, foreach=foreach_ema)
    return loss, logs


def batch_rows(data: TrainData, batch_size: int, rng: np.random.Generator, synth_fraction: float,
               choice_rows: int = 0) -> np.ndarray:
    """A batch's training rows: ``round(synth_fraction * batch_size)`` from the synthetic file's rows, the rest
    from the collected ones (all collected without a synthetic file: the draw is then what it always was);
    with ``choice_rows`` N > 0 and choice-only rows in ``data`` (config ``choice_rows``), N of them after
    those, on top of ``batch_size``."""
    if data.synth_idx is None or len(data.synth_idx) == 0:
        rows = rng.choice(data.train_idx, size=batch_size)
    else:
        n_syn = int(round(synth_fraction * batch_size))
        rows = np.concatenate([rng.choice(data.train_idx, size=batch_size - n_syn),
                               rng.choice(data.synth_idx, size=n_syn)])
    if choice_rows and data.choice_idx is not None and len(data.choice_idx):
        rows = np.concatenate([rows, rng.choice(data.choice_idx, size=choice_rows)])
    return rows


def run_data_hash(data_path, synth_path=None, synth_fraction: float = 0.0, encoder_sha: str = "",
                  init_sha: str = "") -> str:
    """What a checkpoint's ``data_hash`` names: the demo file's hash, then (where used) the synthesized file
    and its mix, the pretrained encoder's sha and the sha of the weights the run started from. A resumed
    run must match it; every writer of training checkpoints composes it here, so the two cannot drift."""
    dhash = data_hash(data_path)
    if synth_path is not None:  # the checkpoint names both files' data and the mix
        dhash = f"{dhash}+synth:{data_hash(synth_path)}@{synth_fraction}"
    if encoder_sha:  # the pretrained encoder is part of what the run trains on
        dhash = f"{dhash}+encoder:{encoder_sha}"
    if init_sha:  # so are the weights it starts from
        dhash = f"{dhash}+init:{init_sha}"
    return dhash


def train(variant: str, data_path: str | Path, out: str | Path, preset: str = "small", ids: list[str] | None = None,
          progress: bool = True, levers: SpeedLevers = SpeedLevers(), synth_path: str | Path | None = None,
          synth_fraction: float = 0.5, stop_at: int | None = None, **overrides) -> MuseVLAPolicy:
    """Train ``variant`` (a name in ``config.VARIANTS``) and return the EMA policy; see the module docstring.

    ``stop_at``: end the run at that step of the ``steps`` schedule (the learning rate still follows the
    cosine over ``steps``; issue 28's recipe trains 4000 steps of an 8000-step schedule), saving a checkpoint
    there. How far a run goes, not what it trains: a run stopped early resumes to a later ``stop_at`` or to
    the schedule's end (with the same weights as a run never stopped when ``stop_at`` is a multiple of
    ``checkpoint_every``: a checkpoint's validation pass draws from torch's generator).

    ``synth_path``: co-train on a synthetic file as well (the paper's pretraining on synthesized data mixed with
    the collected demos, issue 19): ``synth_fraction`` of every batch comes from it, the same steps and recipe
    otherwise. 0.5 is our choice, not the paper's (it mixes the datasets without stating a ratio): half keeps
    the collected tasks' action signal at half the rate of a collected-only run of the same steps."""
    if synth_path is not None and not 0.0 < synth_fraction < 1.0:
        raise ValueError(f"synth_fraction must be in (0, 1), got {synth_fraction!r}")
    if variant not in VARIANTS:
        raise ValueError(f"unknown policy {variant!r}; choose from {sorted(VARIANTS)}")
    out = Path(out)
    state_root = out.parent / f"{out.name}.train"
    cfg = make_config(preset, **(VARIANTS[variant] | overrides))
    if stop_at is not None and not 1 <= stop_at <= cfg.steps:  # before any data loads
        raise ValueError(f"stop_at must be in 1..steps ({cfg.steps}), got {stop_at}")
    torch.set_num_threads(cfg.threads)
    resume_ckpt = None
    if (out / "config.json").exists():
        resume_ckpt = read_checkpoint(out)
        # how the run is executed (threads, checkpoint cadence) may change on resume; what it trains may not.
        # Keys the checkpoint predates take their defaults (wrist_targets: "absolute", what it trained with).
        runtime = ("threads", "checkpoint_every", "snapshot_every")
        saved = config_from_dict(MuseVLAConfig, resume_ckpt.config, out / "config.json").to_dict()
        same = {k: v for k, v in saved.items() if k not in runtime}
        if same != {k: v for k, v in cfg.to_dict().items() if k not in runtime}:
            raise ValueError(f"{out}: holds a checkpoint of another config; choose another --out or delete it")
    encoder_sha = ""
    if cfg.encoder_init:  # checked (an existing .safetensors file) before the data is loaded
        from policies.musevla.pretrain import encoder_file_sha256

        encoder_sha = encoder_file_sha256(cfg.encoder_init)
    init_ckpt = _init_checkpoint(cfg, variant) if cfg.init_weights else None
    tokenizer = (TextTokenizer.from_json(resume_ckpt.tokenizer_json) if resume_ckpt else
                 TextTokenizer.from_json(init_ckpt.tokenizer_json) if init_ckpt else None)
    data, tokenizer, ds = prepare(Path(data_path), cfg, tokenizer, ids, seed=cfg.seed,
                                  cache_images=levers.cache_images, synth_path=synth_path)
    dhash = run_data_hash(data_path, synth_path, synth_fraction, encoder_sha,
                          init_ckpt.manifest["files"]["model.safetensors"]["sha256"] if init_ckpt else "")
    if resume_ckpt is not None and resume_ckpt.data_hash not in (None, dhash):
        raise ValueError(f"{out}: was trained on other data (data_hash {resume_ckpt.data_hash[:16]}..., this run's "
                         f"{dhash[:16]}...); choose another --out or delete it")
    policy = MuseVLAPolicy(cfg, tokenizer=tokenizer)
    model = policy.model
    if init_ckpt is not None and resume_ckpt is None:  # a resumed run has its own weights in its train state
        from policies.checkpoint import assign_tensors

        tensors = dict(init_ckpt.tensors)
        own = model.state_dict()
        fresh = {k: own[k] for k in model.optional_init_keys()}
        if fresh and not any(k in tensors for k in fresh):  # weights from before expert_target: the new
            tensors |= fresh  # embedding keeps its init (a zero output), every other key is loaded strictly
        assign_tensors(model, tensors, Path(cfg.init_weights) / "model.safetensors")
    init_encoder(model, cfg, data, progress)
    set_normalisation(model, data)
    model.train()
    ema = make_ema(model)
    opt = make_optimizer(model, cfg, fused=levers.fused_adamw)
    np_rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    step, log = 0, []
    if resume_ckpt is not None:
        log = list(resume_ckpt.train_log)
        done = log[-1]["step"] if log else 0
        folder = state_root / f"step_{done:07d}"
        if not folder.exists():
            raise CheckpointError(f"{out}: its log ends at step {done} but {folder} is missing; delete {out} to restart")
        st = _load_train_state(folder, model, opt)
        np_rng.bit_generator.state = st["np_rng"]
        from policies.checkpoint import assign_tensors

        assign_tensors(ema, resume_ckpt.tensors, out / "model.safetensors")
        step = done
    end = cfg.steps if stop_at is None else stop_at
    bar = tqdm(total=end, initial=min(step, end), desc=f"train {variant}", disable=not progress, dynamic_ncols=True)
    run_logs: dict[str, list[float]] = {}
    t0 = time.time() - (log[-1]["wall_s"] if log else 0.0)  # wall_s counts the training time of every session
    while step < end:
        idx = batch_rows(data, cfg.batch_size, np_rng, synth_fraction, cfg.choice_rows)
        batch = make_batch(cfg, data, idx, np_rng, augment=True, trim_text=levers.trim_text)
        for g in opt.param_groups:
            g["lr"] = lr_at(step, cfg)
        loss, logs = optimizer_step(model, opt, ema, batch, step, levers.foreach_ema, levers.outputs_only)
        step += 1
        for k, v in logs.items():
            run_logs.setdefault(k, []).append(v)
        bar.update(1)
        if step % 50 == 0:
            bar.set_postfix({k: f"{np.mean(v[-50:]):.3f}" for k, v in run_logs.items() if k in ("loss", "action", "aux", "pointer", "sensor")})
        if step % cfg.checkpoint_every == 0 or step == end or (cfg.snapshot_every and
                                                                      step % cfg.snapshot_every == 0):
            rec = {"step": step, "lr": lr_at(step - 1, cfg), "wall_s": round(time.time() - t0, 1)}
            rec |= {k: float(np.mean(v)) for k, v in run_logs.items()}
            rec |= evaluate(ema, cfg, data, trim_text=levers.trim_text)
            log.append(rec)
            run_logs = {}
            _save_train_state(state_root / f"step_{step:07d}", step, model, opt, np_rng, {"variant": variant})
            policy.model = ema
            policy.save(out, train_log=log, data_hash=dhash)
            if cfg.snapshot_every and step % cfg.snapshot_every == 0:
                policy.save(out.parent / f"{out.name}.snapshots" / f"step_{step:07d}", train_log=log,
                            data_hash=dhash)
            policy.model = model
            for old in sorted(state_root.glob("step_*"))[:-2]:
                shutil.rmtree(old)
            bar.write(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in rec.items()}))
    bar.close()
    ds.close()
    policy.model = ema.eval()
    return policy


def _config_override(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` for ``--set``: KEY a MuseVLAConfig field, VALUE JSON (a bare word is a string)."""
    import dataclasses

    key, eq, raw = text.partition("=")
    fields = {f.name for f in dataclasses.fields(MuseVLAConfig)}
    if not eq or key not in fields:
        raise argparse.ArgumentTypeError(f"--set {text!r}: expected KEY=VALUE with KEY one of {sorted(fields)}")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key, value


def main(argv: list[str] | None = None) -> None:
    """``muse-bench train``: a bad preset, a missing or corrupt demo file or a clashing ``--out`` is a usage
    error (one line, exit 2)."""
    from policies.musevla.config import PRESETS

    p = argparse.ArgumentParser(prog="muse-bench train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True, choices=sorted(VARIANTS))
    p.add_argument("--config", default="small", choices=sorted(PRESETS), help="preset (default small)")
    p.add_argument("--data", required=True, type=Path, help="demo file written by muse-bench collect")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--ids", nargs="*", default=None, help="train on these env IDs' episodes only")
    p.add_argument("--synth", type=Path, default=None,
                   help="a synthetic demo file (python -m muse_envs.synthesis) to co-train on (MuseVLA / RGB rows)")
    p.add_argument("--synth-fraction", type=float, default=0.5,
                   help="share of every batch drawn from --synth (default 0.5)")
    p.add_argument("--steps", type=int, default=None, help="override the preset's step count")
    p.add_argument("--stop-at", type=int, default=None,
                   help="end the run at this step of the --steps schedule (its cosine unchanged); resumable")
    p.add_argument("--snapshot-every", type=int, default=None,
                   help="also keep the checkpoint every N steps in OUT.snapshots/step_N (a learning curve)")
    p.add_argument("--seed", type=int, default=None,
                   help="training seed (default: the preset's, 0): the episode split, the initial weights and "
                        "the batch order; a second seed measures how much one training of a recipe varies")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: the preset's; 1 is faster when other jobs share the cores)")
    p.add_argument("--encoder", type=Path, default=None,
                   help="a pretrained encoder.safetensors (python -m policies.musevla.pretrain fit) to start from")
    p.add_argument("--freeze-encoder", action="store_true",
                   help="keep the --encoder fixed and cache its tokens (no encoder cost per step, no shift augmentation)")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", type=_config_override,
                   help="override preset fields (a recipe lever), e.g. --set chunk_labels=plan batch_size=32; the "
                        "value is JSON (strings may be bare); recorded in the checkpoint's config")
    a = p.parse_args(argv)
    if a.freeze_encoder and a.encoder is None:
        p.error("--freeze-encoder needs --encoder")
    if not a.data.is_file():
        p.error(f"--data {a.data}: no such demonstration file; collect one with `muse-bench collect`")
    for name in ("steps", "threads", "snapshot_every", "stop_at"):
        v = getattr(a, name)
        if v is not None and v < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {v}")
    if a.synth is not None and not a.synth.is_file():
        p.error(f"--synth {a.synth}: no such synthetic demo file; write one with `python -m muse_envs.synthesis`")
    if a.out.exists() and not a.out.is_dir():
        p.error(f"--out {a.out}: is a file, expected a checkpoint folder")
    if a.seed is not None and a.seed < 0:
        p.error(f"--seed must be >= 0, got {a.seed}")
    over = dict(kv for kv in a.set)
    over |= {k: v for k, v in (("steps", a.steps), ("threads", a.threads), ("seed", a.seed),
                               ("snapshot_every", a.snapshot_every)) if v is not None}
    if a.encoder is not None:
        over |= {"encoder_init": str(a.encoder), "freeze_encoder": a.freeze_encoder}
    try:  # a --set value of the wrong kind is a usage error, before any data loads
        make_config(a.config, **(VARIANTS[a.policy] | over))
    except (ValueError, TypeError) as e:
        p.error(f"config: {e}")
    try:
        train(a.policy, a.data, a.out, a.config, a.ids, synth_path=a.synth, synth_fraction=a.synth_fraction,
              stop_at=a.stop_at, **over)
    except (ValueError, OSError) as e:  # DemoDataError / CheckpointError are ValueErrors; a missing file
        p.error(str(e))


if __name__ == "__main__":
    main()
