"""MuseVLA (and every baseline row) behind the policy interface: two passes per action chunk.

Per chunk (every ``exec_steps`` control steps), from the current observation only:

1. **Pass 1** (variants that generate): the backbone reads the RGB frame and the instruction and generates
   the sensor token and, for MuseVLA, the target description.
2. The sensor image(s): MuseVLA asks ``tools.grounded_image(sensor, description)`` (the RGB frame itself for
   ``<None>``); RawAdapt colorizes the raw heatmap of the chosen sensor; Raw colorizes every sensor; RGB none.
   A description the segmenter cannot ground (it describes nothing in view) falls back to the RGB frame and
   is counted in ``stats["fallbacks"]``.
3. **Pass 2**: sensor-image tokens and the cognition token run through the backbone on top of pass 1's KV
   cache; the action expert denoises the chunk of position targets.

The token is regenerated at every chunk from what the camera sees (never read from the env's stage), so a
radar -> RGB task switches from ``<mmWave>`` to ``<None>`` once the lid is seen open.

Targets -> the env's delta interface: the policy keeps the commanded wrist pose it has sent (it
starts at the robot's home pose, ``HOME_WRIST``, and integrates its own actions with the hand's rule and
joint ranges, so it equals the controller's target exactly); each step's wrist action is the remaining
difference to the chunk's target over the per-step limit, clipped to [-1, 1]. With
``wrist_targets="relative"`` the chunk's wrist targets are offsets from the commanded pose at planning time,
which :meth:`MuseVLAPolicy._plan` adds back once per chunk (the same rule the labels were made with,
``train.chunk_targets``). Finger targets are absolute in both.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from muse_envs.perception import grounded_image as compose_grounded, mask_centroid
from policies.musevla.anchor import pixel_to_unit, snap_pixel, unit_to_pixel
from muse_envs.robot.hand import HOME_WRIST, MAX_DPOS, MAX_DROT
from muse_envs.sensors.colormap import colorize
from policies.base import TrainablePolicy
from policies.checkpoint import Checkpoint, CheckpointError, assign_tensors, config_from_dict
from policies.musevla.config import SENSORS, VARIANTS, MuseVLAConfig, make_config
from policies.musevla.model import IMAGE_TYPES, MuseVLAModel
from policies.musevla.tokenizer import EOS, ID_TOKEN, SENSOR_IDS, SEP, TOKEN_SENSOR, TextTokenizer

WRIST_SCALE = np.array([MAX_DPOS] * 3 + [MAX_DROT] * 3)


def variant_name(cfg: MuseVLAConfig) -> str:
    """The paper row a config is (``musevla``, ``musevla-rgb``, ``pi0-raw``, ...)."""
    for name, sw in VARIANTS.items():
        if sw == {"sensor_input": cfg.sensor_input, "action_head": cfg.action_head}:
            return name
    return f"musevla[{cfg.sensor_input},{cfg.action_head}]"


def default_corpus(n_per_task: int = 60, seed: int = 0) -> list[str]:
    """Instructions and descriptions of every registered training task (sampled from the task hooks, no scene
    built): the tokenizer's corpus besides the training data's. The unseen tasks (``split == "unseen"``)
    are left out: their words must stay unseen."""
    from muse_envs.tasks.registry import TASKS
    from muse_envs.episodes.labels import stage_labels

    rng = np.random.default_rng(seed)
    out: list[str] = []
    for cls in TASKS.values():
        if cls.split == "unseen":
            continue
        task = cls()
        for _ in range(n_per_task):
            ep = task.sample(rng)
            out.append(ep.instruction)
            out += [stage_labels(ep, k)[1] for k in range(len(ep.stages))]
    return out


def sensor_images(cfg: MuseVLAConfig, rgb: np.ndarray, token: str | None, heat: dict[str, np.ndarray] | None,
                  mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The variant's sensor images (S, H, W, 3) uint8 and their image types (S,) from raw pieces.

    Shared by training (heatmaps and masks from the demo file) and by :func:`MuseVLAPolicy`; the grounded
    image is the composition ``tools.grounded_image`` uses (``muse_envs.perception.grounded_image``), so
    training and inference build the same pictures: m = M * colorize(s) + (1 - M) * rgb; raw = colorize(s).
    """
    H, W = rgb.shape[:2]
    if cfg.sensor_input == "none":
        return np.zeros((0, H, W, 3), np.uint8), np.zeros(0, np.int64)
    if cfg.sensor_input == "raw_all":
        imgs = [colorize(s, heat[s]) for s in SENSORS]
        return np.stack(imgs), np.array([IMAGE_TYPES[s] for s in SENSORS])
    sensor = TOKEN_SENSOR[token]
    if sensor is None:
        return rgb[None].copy(), np.array([IMAGE_TYPES["rgb"]])
    if cfg.sensor_input == "grounded_selected" and mask is None:  # nothing grounded: the RGB frame
        return rgb[None].copy(), np.array([IMAGE_TYPES["rgb"]])
    col = colorize(sensor, heat[sensor])
    if cfg.sensor_input == "grounded_selected":
        col = compose_grounded(rgb, mask, col)
    return col[None], np.array([IMAGE_TYPES[sensor]])


def state_vector(cfg: MuseVLAConfig, proprio: np.ndarray, wrist_cmd: np.ndarray) -> np.ndarray:
    """(..., 42) float32: the robot state the model is conditioned on (``cfg.state_input``) from proprio
    (..., 36: joint positions, then velocities) and the commanded wrist pose (..., 6). "full": all of it;
    "no_velocity": zeros for the velocities; "positions": the joint positions, zeros for the velocities, the
    measured wrist pose where the commanded one was (nothing left that tells the last action)."""
    proprio = np.asarray(proprio, dtype=np.float32)
    cmd = np.asarray(wrist_cmd, dtype=np.float32)
    if cfg.state_input == "full":
        return np.concatenate([proprio, cmd], -1)
    cmd = proprio[..., :6] if cfg.state_input == "positions" else np.broadcast_to(cmd, proprio[..., :6].shape)
    return np.concatenate([proprio[..., :18], np.zeros_like(proprio[..., 18:36]), cmd], -1)


class MuseVLAPolicy(TrainablePolicy):
    """MuseVLA and its baselines (the config's switches pick the row)."""

    name = "musevla"

    def __init__(self, config: MuseVLAConfig | dict | None = None, tokenizer: TextTokenizer | None = None,
                 preset: str = "small", variant: str | None = None, seed: int = 0, **overrides: Any):
        if isinstance(config, dict):
            config = MuseVLAConfig.from_dict(config)
        if config is None:
            sw = VARIANTS[variant] if variant is not None else {}
            if variant is not None and variant not in VARIANTS:
                raise ValueError(f"unknown variant {variant!r}; choose from {sorted(VARIANTS)}")
            config = make_config(preset, **(sw | overrides))
        self.cfg = config
        self.tokenizer = tokenizer or TextTokenizer.train(default_corpus(), vocab_size=config.vocab_size)
        if self.tokenizer.vocab_size > config.vocab_size:
            raise ValueError(f"tokenizer has {self.tokenizer.vocab_size} tokens, the model's vocab_size is "
                             f"{config.vocab_size}")
        torch.manual_seed(config.seed)
        self.model = MuseVLAModel(config).eval()
        self.generator = torch.Generator().manual_seed(seed)
        self.seed = seed
        self._stats: dict[str, Any] = {}
        self.tools = None
        self._mask: np.ndarray | None = None
        self._latched = None

    # --- checkpoint ----------------------------------------------------------------------------------
    def config_dict(self) -> dict:
        return self.cfg.to_dict()

    def tensors(self) -> dict[str, torch.Tensor]:
        return {k: v.detach().cpu().contiguous() for k, v in self.model.state_dict().items()}

    def tokenizer_json(self) -> str:
        return self.tokenizer.to_json()

    @classmethod
    def from_checkpoint(cls, ckpt: Checkpoint) -> "MuseVLAPolicy":
        cfg = config_from_dict(MuseVLAConfig, ckpt.config)
        if ckpt.tokenizer_json is None:
            raise CheckpointError(f"{ckpt.folder}/tokenizer.json: MuseVLA needs its tokenizer; the checkpoint has none")
        try:
            tok = TextTokenizer.from_json(ckpt.tokenizer_json)
        except ImportError as e:  # a missing package, not a bad file: say which install fixes it
            raise ImportError(f"loading {ckpt.folder} needs the policies' packages ({e}); install them with "
                              "pip install -e \".[train]\" (after torch==2.13.0)") from None
        except Exception as e:  # tokenizers raises its own exception types
            raise CheckpointError(f"{ckpt.folder}/tokenizer.json: not a valid tokenizer ({e})") from None
        if tok.vocab_size > cfg.vocab_size:
            raise CheckpointError(f"{ckpt.folder}/tokenizer.json: {tok.vocab_size} tokens do not fit the model's "
                                  f"vocab_size {cfg.vocab_size} in config.json (files from different runs?)")
        p = cls(cfg, tokenizer=tok)
        assign_tensors(p.model, ckpt.tensors, f"{ckpt.folder}/model.safetensors")
        return p

    @property
    def variant(self) -> str:
        return variant_name(self.cfg)

    # --- acting --------------------------------------------------------------------------------------
    @property
    def stats(self) -> dict[str, Any]:
        return dict(self._stats)

    def reseed(self, seed: int) -> None:
        """The sampler's noise (the DiT's / flow head's initial chunk) restarts from ``seed``."""
        self.generator.manual_seed(int(seed))

    def reset(self, instruction: str, tools: Any) -> None:
        ids = self.tokenizer.encode(instruction)[:self.cfg.max_instr_tokens]
        self.instr_ids = torch.tensor([ids or [0]])
        self.tools = tools
        self.queue: list[np.ndarray] = []
        self._mask: np.ndarray | None = None  # this chunk's snap candidates (config anchor_snap): masks (K, H, W) or (H, W)
        self._latched = None  # (stage key, estimate) of target_start's stage (anchor_fn)
        self._place: np.ndarray | None = None  # the basket's pixel, from the episode's first chunk (place_input)
        self.wrist_cmd = HOME_WRIST.astype(np.float64).copy()
        self.last_plan: dict[str, Any] | None = None
        self._stats = {"chunks": 0, "fallbacks": 0, "tokens": [], "descriptions": [], "sensor_calls": 0,
                       "plan_ms": []}

    def _grounding(self, cache):
        """Pass 1: (token, description, cache) from the backbone's generation."""
        m = self.model
        if not self.cfg.generates_token:
            return None, None, m.teacher_force(cache, [SEP])
        tok_id, desc_ids, cache = m.generate(cache)
        desc = self.tokenizer.decode(desc_ids) if self.cfg.generates_description else None
        return ID_TOKEN[tok_id], desc, cache

    def _plan(self, obs: dict) -> None:
        t0 = time.perf_counter()
        m, cfg = self.model, self.cfg
        rgb = obs["rgb"]
        if rgb.shape[:2] != (cfg.image_size, cfg.image_size):
            raise ValueError(f"MuseVLA ({self.variant}) was trained on {cfg.image_size} px images; the env gives "
                             f"{rgb.shape[:2]}: make the env with image_size={cfg.image_size}")
        state = torch.from_numpy(state_vector(cfg, obs["proprio"], self.wrist_cmd))[None]
        # inference_mode, not just no_grad: the same kernels and the same numbers, without autograd's
        # version counting, 6-8% of a MuseVLA chunk at these tensor sizes (benchmarks.studies.policy_efficiency
        # --grad-mode no_grad vs inference)
        with torch.inference_mode():
            cache, state_n = m.encode_prefix(torch.from_numpy(rgb)[None], self.instr_ids, state)
            token, desc, cache = self._grounding(cache)
            self._mask = None
            imgs, types = self._sensor_input(rgb, token, desc)
            fn = self.anchor_fn((token, desc))  # passed only when there is one: act_chunk's older signature
            kw = {} if fn is None else {"anchor_fn": fn}
            if cfg.place_input:
                kw["place_px"] = torch.from_numpy(self.place_pixel())[None]
            chunk = m.act_chunk(cache, torch.from_numpy(imgs)[None], torch.from_numpy(types)[None], state_n,
                                generator=self.generator, **kw).numpy()
        chunk = self.world_targets(chunk, obs["proprio"])
        self.queue = list(chunk[:cfg.exec_steps])
        # what pass 2 saw, for rollout videos (benchmarks.harness --videos): never read by the policy itself
        self.last_plan = {"token": token, "description": desc, "images": imgs, "types": types}
        s = self._stats
        s["chunks"] += 1
        if token is not None:
            s["tokens"].append(token)
        if desc is not None:
            s["descriptions"].append(desc)
        s["plan_ms"].append(round(1000 * (time.perf_counter() - t0), 2))

    def place_pixel(self) -> np.ndarray:
        """(2,) float32: the basket's pixel (column, row) for config place_input, the centroid of the tools'
        "the basket" mask at the episode's first chunk, kept for the episode (the basket does not move; later
        frames have the hand or the carried object over it). NaN when the segmenter finds none: the expert
        then reads a zero offset, as a training episode that never shows it."""
        if self._place is None:
            try:
                m = np.asarray(self.tools.segment("the basket"), dtype=bool)
            except (ValueError, AttributeError):
                m = np.zeros((1, 1), bool)
            self._place = mask_centroid(m)
        return self._place

    def world_targets(self, chunk: np.ndarray, proprio: np.ndarray) -> np.ndarray:
        """A chunk (K, 18) as :meth:`MuseVLAModel.act_chunk` returns it, its wrist targets in the config's frame,
        with them in the world frame the env commands (float64, a copy)."""
        out = np.array(chunk, dtype=np.float64)
        if self.cfg.wrist_targets == "relative":  # offsets from the commanded pose the state carried
            out[:, :6] += self.wrist_cmd
        elif self.cfg.wrist_targets == "measured":  # offsets from the measured wrist pose
            out[:, :6] += np.asarray(proprio[:6], dtype=np.float64)
        elif self.cfg.anchored:  # x, y came back absolute (act_chunk added the target's point)
            out[:, 2:6] += self.wrist_cmd[2:6]
        return out

    def anchor_fn(self, stage_key=None):
        """The function act_chunk applies to the target estimate ((1, 2), [-1, 1]) before it anchors the chunk,
        or None for the estimate as it is. With config anchor_snap and a grounding mask from this chunk's
        sensor input it moves the estimate to the centre of the mask's region nearest it; with
        wrist_targets="target_start" the first chunk of a stage keeps its (snapped) estimate for the stage's
        later chunks. A stage is told by ``stage_key``, the chunk's (sensor token, description): a new one
        starts a new stage."""
        cfg = self.cfg
        snap = cfg.anchor_snap and self._mask is not None
        latch = cfg.wrist_targets == "target_start"
        if not (snap or latch):
            return None
        mask, size = self._mask, cfg.image_size

        def fn(xy: torch.Tensor) -> torch.Tensor:
            if latch and self._latched is not None and self._latched[0] == stage_key:
                return self._latched[1]
            out = xy
            if snap:
                px = unit_to_pixel(xy[0].double().numpy(), size)
                moved = pixel_to_unit(snap_pixel(px, mask).astype(np.float64), size)
                out = torch.from_numpy(moved[None]).to(xy.dtype)
            if latch:
                self._latched = (stage_key, out.clone())
            return out
        return fn

    def _described_mask(self, desc: str | None) -> None:
        """A row that reads no grounded image (config describe_target) takes the segmenter's mask of its own
        description for anchor_snap; none when it describes nothing the segmenter finds."""
        if not (self.cfg.anchor_snap and desc and hasattr(self.tools, "segment")):
            return
        try:
            self._mask = self._instances(desc, None)
        except ValueError:
            self._mask = None

    def _instances(self, desc: str, mask: np.ndarray | None) -> np.ndarray:
        """The snap's candidates: the tools' instance masks of ``desc`` (K, H, W) where they have them, else
        ``mask`` (or the tools' union mask), whose connected regions snap_pixel then splits."""
        tools = self.tools
        if hasattr(tools, "segment_instances"):
            return tools.segment_instances(desc)
        return tools.segment(desc) if mask is None else mask

    def _sensor_input(self, rgb: np.ndarray, token: str | None, desc: str | None):
        cfg, tools = self.cfg, self.tools
        if cfg.sensor_input != "grounded_selected":
            self._described_mask(desc)
        if cfg.sensor_input == "none":
            return sensor_images(cfg, rgb, None, None, None)
        if cfg.sensor_input == "raw_all":
            heat = {s: tools.read(s) for s in SENSORS}
            self._stats["sensor_calls"] += len(SENSORS)
            return sensor_images(cfg, rgb, None, heat, None)
        sensor = TOKEN_SENSOR[token]
        if sensor is None:
            return sensor_images(cfg, rgb, token, None, None)
        self._stats["sensor_calls"] += 1
        if cfg.sensor_input == "raw_selected":
            return sensor_images(cfg, rgb, token, {sensor: tools.read(sensor)}, None)
        try:
            if cfg.anchor_snap and hasattr(tools, "grounding"):  # the mask too, from the same segmentation
                img, mask = tools.grounding(sensor, desc)
                self._mask = self._instances(desc, mask)
            else:
                img = tools.grounded_image(sensor, desc)
        except ValueError:  # the description grounds nothing the segmenter can find
            self._stats["fallbacks"] += 1
            return sensor_images(cfg, rgb, token, None, None)
        return img[None], np.array([IMAGE_TYPES[sensor]])

    def act(self, obs: dict) -> np.ndarray:
        if self.tools is None:
            raise RuntimeError("MuseVLAPolicy.act before reset(instruction, tools)")
        if not self.queue:
            self._plan(obs)
        target = self.queue.pop(0)
        wrist = np.clip((target[:6] - self.wrist_cmd) / WRIST_SCALE, -1.0, 1.0)
        lo, hi = self.model.wrist_lo.numpy(), self.model.wrist_hi.numpy()
        self.wrist_cmd = np.clip(self.wrist_cmd + wrist * WRIST_SCALE, lo, hi)
        return np.concatenate([wrist, np.clip(target[6:], -1.0, 1.0)]).astype(np.float32)

    def __repr__(self) -> str:
        n = sum(p.numel() for p in self.model.parameters())
        return f"MuseVLAPolicy({self.variant}, {n / 1e6:.2f}M params, {self.cfg.image_size} px)"



class OracleGroundingPolicy(MuseVLAPolicy):
    """Diagnostic: a trained MuseVLA (or RawAdapt) checkpoint fed the TRUE sensor token and description of
    the env's current stage instead of generating them (privileged: it reads the episode and the scorer's
    stage). The gap between it and the same checkpoint's own rollouts separates sensing errors (pass 1)
    from action errors (pass 2).

        policies.make("musevla-oracle", checkpoint="runs/musevla_small", env=env)
    """

    name = "musevla-oracle"
    privileged = True

    def __init__(self, checkpoint: str | Path | None = None, env: Any = None, policy: MuseVLAPolicy | None = None,
                 seed: int = 0):
        if env is None or not hasattr(env, "unwrapped"):
            raise ValueError("musevla-oracle needs the env it acts in (env=...): it reads the true stage labels")
        if policy is None:
            if checkpoint is None:
                raise ValueError("musevla-oracle needs checkpoint=<folder> (or policy=<MuseVLAPolicy>)")
            import policies

            policy = policies.load(checkpoint)
        if not policy.cfg.generates_token:
            raise ValueError(f"musevla-oracle grounds with the true token: {policy.variant} takes no token")
        self.__dict__.update(policy.__dict__)
        self.generator = torch.Generator().manual_seed(seed)
        self.env = env

    def config_dict(self) -> dict:
        raise TypeError("musevla-oracle is a diagnostic mode of a checkpoint; save the underlying MuseVLAPolicy")

    def _grounding(self, cache):
        from muse_envs.episodes.labels import stage_labels

        u = self.env.unwrapped
        token, desc = stage_labels(u.episode, min(u.scorer.stage, len(u.episode.stages) - 1))
        return given_grounding(self, cache, token, desc)


def given_grounding(policy: MuseVLAPolicy, cache, token: str, desc: str):
    """Pass 1 with a given (true) sensor token and description teacher-forced into the cache instead of
    generated: what the oracle diagnostic and ``benchmarks.studies.offline_error`` feed the grounded rows. Returns
    what :meth:`MuseVLAPolicy._grounding` returns; a row that takes no token gets ``<sep>`` alone."""
    if not policy.cfg.generates_token:
        return None, None, policy.model.teacher_force(cache, [SEP])
    ids = [SEP, SENSOR_IDS[token]]
    if policy.cfg.generates_description:
        ids += policy.tokenizer.encode(desc)[:policy.cfg.max_desc_tokens]
    ids.append(EOS)
    cache = policy.model.teacher_force(cache, ids)
    return token, (desc if policy.cfg.generates_description else None), cache
