"""MuseVLA configuration: one dataclass for the model and its training, presets by name.

The paper's rows are one model class with switches (DESIGN.md, "Policies"):

| row                  | sensor_input        | action_head | generates                |
|----------------------|---------------------|-------------|--------------------------|
| MuseVLA              | grounded_selected   | dit         | sensor token + description |
| MuseVLA-RawAdapt     | raw_selected        | dit         | sensor token             |
| MuseVLA-Raw          | raw_all             | dit         | nothing                  |
| MuseVLA-RGB          | none                | dit         | nothing                  |
| pi0-RGB / pi0-Raw    | none / raw_all      | flow        | nothing                  |
| pi0.5-RGB / -Raw     | none / raw_all      | flow_ki     | nothing (+ discrete action tokens, proprio in the prompt) |

Presets: ``tiny`` (tests, seconds), ``small`` (each variant <= 60 min on 2 CPU cores), ``base`` (an
accelerator). Fairness: the hyperparameters are the same for every variant (chosen on PickPlace-v0 with
MuseVLA-RGB, then frozen); only ``sensor_input`` and ``action_head`` differ between rows.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

SENSOR_INPUTS = ("none", "raw_all", "raw_selected", "grounded_selected")
ACTION_HEADS = ("dit", "flow", "flow_ki")
ACTING_FIELDS = ("exec_steps", "infer_steps", "anchor_snap")
"""Config fields that only acting reads: ``python -m policies.musevla.acting`` may change them on a trained
checkpoint (every other field is what the weights were trained with)."""
WRIST_TARGETS = ("absolute", "relative", "measured", "target", "target_start")
STATE_INPUTS = ("full", "no_velocity", "positions")
ACTION_NORMS = ("dim", "step")
CHUNK_LABELS = ("path", "plan")
SENSORS = ("thermal", "acoustic", "mmwave")

# The named variants the benchmark reports (registry name -> switches).
VARIANTS: dict[str, dict[str, str]] = {
    "musevla": {"sensor_input": "grounded_selected", "action_head": "dit"},
    "musevla-rawadapt": {"sensor_input": "raw_selected", "action_head": "dit"},
    "musevla-raw": {"sensor_input": "raw_all", "action_head": "dit"},
    "musevla-rgb": {"sensor_input": "none", "action_head": "dit"},
    "pi0-rgb": {"sensor_input": "none", "action_head": "flow"},
    "pi0-raw": {"sensor_input": "raw_all", "action_head": "flow"},
    "pi05-rgb": {"sensor_input": "none", "action_head": "flow_ki"},
    "pi05-raw": {"sensor_input": "raw_all", "action_head": "flow_ki"},
}


@dataclass
class MuseVLAConfig:
    # --- the switches ---------------------------------------------------------------------------------
    sensor_input: str = "grounded_selected"
    """none | raw_all | raw_selected | grounded_selected (see the module table)."""
    action_head: str = "dit"
    """dit (DDPM on a DiT with adaLN) | flow (pi0 flow matching) | flow_ki (pi0.5 knowledge insulation)."""
    # --- sizes ----------------------------------------------------------------------------------------
    image_size: int = 64
    """Square input images (px); the demos must be collected at this size."""
    enc_channels: tuple[int, ...] = (32, 64, 128)
    """Conv encoder widths; each stage halves the image (64 px -> an 8 x 8 token grid)."""
    token_merge: int = 2
    """Each token merges a token_merge x token_merge block of the encoder's grid (64 px: 8 x 8 -> 16 tokens)."""
    d_model: int = 128
    n_layers: int = 4
    n_heads: int = 4
    mlp_ratio: int = 4
    vocab_size: int = 384
    """Byte-level BPE vocabulary trained on the demos' instructions and descriptions."""
    max_instr_tokens: int = 24
    max_desc_tokens: int = 10
    chunk: int = 16
    """Action chunk length (control steps) predicted per inference."""
    exec_steps: int = 8
    """Steps of each chunk executed before the policy observes and plans again."""
    wrist_targets: str = "absolute"
    """The frame of the chunk's wrist targets: "absolute" (the commanded wrist pose in the world / joint
    frame), "relative" (offsets from the commanded pose at planning time, which the policy adds back) or
    "measured" (offsets from the measured wrist pose at planning time, proprio[:6]: with
    ``state_input="positions"`` the model never needs the commanded pose) or "target" (x and y offsets from the
    stage target's table point, ``policies.musevla.anchor``: in training that of the demo's target pixel, in
    acting that of the aux head's estimate, which the model adds back, so the chunk moves with the estimate;
    z and the angles offsets from the commanded pose; needs expert_target, whose input is then the state's
    wrist offset from that point) or "target_start" (the same from the point where the stage's target stood
    when the stage began: the demo's first visible target pixel of the stage in training, the estimate at
    the stage's first chunk, kept for its later chunks, in acting; a hand over the target hides part of it
    and moves its visible centre a median 2.7 px by the grasp in the thermal demos). Finger targets are
    absolute in
    all. A hyperparameter of the recipe, the same for every row. Checkpoints written before this switch
    (no key in config.json) are "absolute": the dataclass default."""
    state_input: str = "full"
    """What of the robot's state the model sees (42 numbers either way, ``state_vector``): "full" (the 18
    joint positions, their 18 velocities, the commanded wrist pose), "no_velocity" (velocities zeroed) or
    "positions" (the joint positions only: velocities zeroed, the commanded wrist pose replaced by the
    measured one). The velocities and the servo
    lag (commanded minus measured) tell the last action, which an expert holds for 10-16 steps: a model can
    fit its labels by repeating it without looking at the scene (issue 28 item 3). Checkpoints without the
    key are "full"."""
    chunk_labels: str = "path"
    """What chunk step k > 0 is labelled with: "path" (``wrist_target[t + k]`` plus the clean delta at t + k:
    the commanded path as executed, which carries the DART noise in demos and the policy's own motion in
    DAgger files) or "plan" (the expert's clean plan from the state at t, ``expert_plan``: what the expert
    would command over the next steps from that state; needs a file collected with ``--plan-chunk`` >=
    ``chunk``). Step 0 is the same in both. Checkpoints without the key are "path" (the dataclass default;
    the shipped suite)."""
    action_norm: str = "dim"
    """How the chunk's targets are scaled to [-1, 1]: "dim" (one min-max range per action dimension over
    every chunk step, ``act_lo``/``act_hi`` of shape (18,)) or "step" (one range per chunk step and
    dimension, shape (chunk, 18)). With relative wrist targets on the PickPlace-v0 demos, step 0's position
    offsets span 4.2 cm (one step's +-2 cm) and step 15's 45-65 cm, the chunk-wide range: under "dim" a
    normalised error of 0.1 at step 0 is ~3 cm, under "step" ~0.2 cm. Checkpoints without the key are "dim"
    (the dataclass default; the shipped suite)."""
    dit_layers: int = 3
    dit_prediction: str = "sample"
    """What the DiT outputs: "epsilon" (the paper's noise prediction) or "sample" (the clean chunk, the
    loss then an MSE on it). Chosen on the overfit check (tests/policies/test_musevla.py): at this model
    size and budget the noise-predicting head's sampled chunks stayed 0.34 off 16 memorised samples after
    400 steps, the clean-chunk head's came within 0.05 (normalised units)."""
    diffusion_steps: int = 100
    """Training noise levels (DDPM, cosine schedule)."""
    infer_steps: int = 10
    """Denoising steps at inference (DDIM, deterministic) or Euler steps for flow matching."""
    ki_bins: int = 16
    """pi0.5 (flow_ki): bins of the discrete action tokens the backbone learns and of the prompt's proprio."""
    ki_steps: int = 2
    """pi0.5 (flow_ki): chunk steps the backbone predicts as discrete tokens."""
    # --- loss -----------------------------------------------------------------------------------------
    lambda_diffusion: float = 1e-2
    """Weight of the action loss: L = L_sensor + L_target + lambda * L_diffusion (the paper's 1e-2, the
    dataclass default and the shipped suite's; ``small`` uses 1.0, see PRESETS; the paper's value stays an
    option: ``make_config("small", lambda_diffusion=1e-2)``). Measured with ``benchmarks.studies.loss_mix`` (the
    gradient of each term on the shared encoder + backbone, 4 batches of 32): at 1e-2 with aux_weight 0.1 the
    action term is 0.2-0.6% of the shared gradient (MuseVLA-RGB after 400 and 2000 steps, MuseVLA after 2000,
    whose text losses are then ~1e-5 and ~0% of it), 4.5-7% at 1e-1, 53-66% at 1. Under AdamW only the ratio
    lambda / aux_weight matters (the update is invariant to the loss scale and the clip at 1.0 is not reached:
    total norms 0.1-0.5), and the action expert's own weights train the same at any lambda."""
    aux_weight: float = 0.1
    """Weight of the auxiliary loss on the current target's pixel position (training-only label, same for
    every variant): the from-scratch encoder must learn where objects are (DESIGN.md, the BC probe)."""
    pointer_weight: float = 0.0
    """Weight of the pointer loss (issue 28, the thermal choice; 0: off, the shipped recipes): the cognition
    token's query against the backbone's outputs at every cell of the sensor slot's image(s) (the RGB tokens
    when a variant has no sensor slot), a softmax over the cells (an image's cells pooled by logsumexp over
    the slot's images), cross-entropy to the cell holding the current target's pixel (the aux label). The aux
    regression can settle between two candidates when unsure (the hand then drifts between them); this asks
    for one cell, and trains the sensor tokens, which see the generated description, to mark it. Same label
    and head for every variant; 0.1, the aux weight, when on (not tuned)."""
    expert_target: bool = False
    """Condition the action expert on the aux head's estimate of the current target's pixel (issue 28; off: the
    shipped recipes). The cognition feature carries the target (target_probe: the aux head 2-3 px right on
    held-out scenes) but the expert added it to the state only as one more summed embedding, and the hand
    ended 4-9 cm off (failures: "reach" and "toppled"). On, a second state embedding reads the normalised
    state joined with the estimate, so the expert can form wrist-to-target offsets. The estimate is detached
    (the action loss does not move the aux head) and is the same in training and acting: the head's output on
    the row, mapped back to the unshifted camera frame where a training row was shifted. Its last layer
    starts at zero, so a run initialised from a checkpoint without it starts from that checkpoint's outputs.
    Needs aux_weight > 0 (else the head is untrained). With wrist_targets="target" the embedding reads the
    state's wrist (x, y) minus the target's table point instead (the demo's point in training, the estimate's
    in acting): the chunk's own frame then carries the estimate."""
    expert_cog_dropout: float = 0.0
    """With expert_target: the fraction of training rows whose action expert gets no cognition feature (its
    embedding of zeros), only the state and the target estimate (0: none). Measured on the 4000-step
    snapshot of a run with expert_target alone, the expert had learnt to ignore the estimate (a 3 px move of it
    moved the chunk's wrist by under 0.1 cm): the cognition feature already fits the demos, so the new
    embedding gets no pull. Rows without the feature must reach from the estimate and the state; the
    embeddings are summed, so on the other rows the feature adds what they cannot tell (the basket, the
    neighbours). Acting always gives the feature."""
    place_input: bool = False
    """With wrist_targets "target" or "target_start": the action expert also reads where the basket is, as the
    basket's table point minus the target's, in ANCHOR_SCALE units (``policies.musevla.anchor``). Its pixel is
    the centroid of the basket's visible pixels at the episode's first recorded step in training (demo files
    with ``place_px``: ``muse-bench collect`` writes it) and of the segmenter's "the basket" mask at the
    episode's first chunk in acting (a fixture that does not move). Why: in the target's frame the carry's x
    and y are the basket's offset from the target, which varies by up to 24 cm across scenes
    (``muse_envs.tasks.layout.BASKET_X``) and which the expert otherwise has to read from a 64 px frame; the
    AcousticSearch videos at 4000 steps release the covering over the basket's far rim (RESULTS.md, "The other
    two base tasks in the target's frame"). Every row gets it alike: it is where the basket is, not which
    object to take. Checkpoints without the key: false."""
    anchor_snap: bool = False
    """Acting only, with wrist_targets "target" or "target_start": the aux head's estimate is moved to the centre of the
    grounding mask's connected region nearest it before it becomes the chunk's anchor
    (``policies.musevla.anchor.snap_pixel``; the masks are the segmenter's of the model's own description,
    one per described object where the tools give instances (``SensorTools.segment_instances``), else the
    connected regions of the mask its grounded image is composed with, which join objects touching in the
    image: ``benchmarks.studies.snap_regions``). The mask holds the described candidates' visible pixels, so the
    estimate picks a candidate and the image says where its centre is: the anchor of the training labels is
    the demo target's visible-pixel centroid, which a regression reaches only to a few pixels (target_probe:
    3.7 px median at 2000 steps). Training does not read it; ``python -m policies.musevla.acting`` sets it on
    a trained checkpoint (off: the shipped recipes)."""
    describe_target: bool = False
    """Variants whose sensor input generates no description (sensor_input "none", "raw_all",
    "raw_selected") generate the sensor token and the target description too, as text only: no sensor is read
    because of them (the sensor input stays what sensor_input says). With anchor_snap such a row then snaps its
    estimate to the segmenter's mask of its own description (the segmenter is an RGB tool: the mask is every
    described candidate, never which one is hot or ringing). Why: the snap is part of the hand, not of the
    sensing; an RGB row without it would lose the hand as well as the sensor, and Table 1 would then measure
    both at once. On for every row of a table where MuseVLA acts with the snap (off: the shipped recipes)."""
    # --- encoder pretraining (issue 18 item 7, policies.musevla.pretrain) --------------------------------
    encoder_init: str = ""
    """A pretrained encoder (``python -m policies.musevla.pretrain fit``: ``encoder.safetensors``) loaded
    into the vision encoder before training ("" = from scratch). Only training reads it; the trained weights,
    encoder included, are in the checkpoint. Its sha256 joins the checkpoint's data_hash."""
    init_weights: str = ""
    """A checkpoint folder of the same variant and architecture (``muse-bench train`` or ``python -m
    benchmarks.studies.choice_learn --save``) whose weights and tokenizer start this training ("" = none):
    a two-phase recipe, the choice trained alone first, then the whole recipe from that backbone (issue 28).
    Only the weights carry over: the optimizer, the schedule and the EMA start afresh, the normalisation is
    this data's, and ``encoder_init`` (when set) still loads the encoder on top, so a frozen encoder's tokens
    are every row's. The file's sha256 joins the checkpoint's data_hash."""
    freeze_encoder: bool = False
    """Keep the (pretrained) encoder fixed and cache every training image's tokens once: no encoder forward
    or backward per step. The cached tokens are of the unshifted images, so ``shift_px`` does not apply."""
    # --- training -------------------------------------------------------------------------------------
    batch_size: int = 64
    lr: float = 3e-4
    weight_decay: float = 1e-4
    steps: int = 6000
    warmup_steps: int = 200
    shift_px: int = 4
    """Random-shift augmentation of all images of a sample (pixels, replicate padding)."""
    shift_copies: int = 1
    """With a frozen encoder (its tokens cached once): how many versions of each sample's images are cached,
    the first unshifted, each other shifted by its own draw within ``shift_px``; a batch takes one at random
    per sample, which restores the shift augmentation a per-batch encoder gets (1: the unshifted tokens
    only, as before; memory grows with it: 16 tokens x 128 floats = 8 KB per image and version)."""
    choice_rows: int = 0
    """Scene prefixes (``muse-bench collect --prefix-steps``) as choice-only samples (issue 28): with N > 0
    every batch holds ``batch_size`` rows of the full demos, as a file without prefixes gives, plus N prefix
    rows that train the text and aux losses only (the action loss skips them), so many scenes can teach the
    choice of target without taking the demos' share of the action loss (mixed in as ordinary rows they
    cost AcousticSearch its manipulation, RESULTS.md). 0: prefix rows are ordinary rows."""
    checkpoint_every: int = 500
    snapshot_every: int = 0
    """Keep a copy of the policy checkpoint every this many steps in ``<out>.snapshots/step_N/`` (0: none):
    the points of one schedule's closed-loop learning curve. How a run is executed, like ``threads``."""
    seed: int = 0
    threads: int = 2
    """torch intra-op threads for training (the machine has 2 cores)."""

    def __post_init__(self) -> None:
        if self.sensor_input not in SENSOR_INPUTS:
            raise ValueError(f"sensor_input must be one of {SENSOR_INPUTS}, got {self.sensor_input!r}")
        if self.action_head not in ACTION_HEADS:
            raise ValueError(f"action_head must be one of {ACTION_HEADS}, got {self.action_head!r}")
        self.enc_channels = tuple(int(c) for c in self.enc_channels)
        if self.image_size % (2 ** len(self.enc_channels)):
            raise ValueError(f"image_size {self.image_size} must be divisible by 2**{len(self.enc_channels)}")
        if self.grid % self.token_merge:
            raise ValueError(f"token_merge {self.token_merge} must divide the encoder grid {self.grid}")
        if not isinstance(self.expert_target, bool):
            raise ValueError(f"expert_target must be true or false, got {self.expert_target!r}")
        if self.expert_target and not self.aux_weight > 0:
            raise ValueError("expert_target needs aux_weight > 0: the expert reads the aux head's estimate")
        if not 0.0 <= self.expert_cog_dropout < 1.0:
            raise ValueError(f"expert_cog_dropout must be in [0, 1), got {self.expert_cog_dropout}")
        if self.anchored and not self.expert_target:
            raise ValueError(f"wrist_targets={self.wrist_targets!r} needs expert_target: the expert reads the wrist's "
                             "offset from the target's table point")
        if not isinstance(self.anchor_snap, bool):
            raise ValueError(f"anchor_snap must be true or false, got {self.anchor_snap!r}")
        if not isinstance(self.describe_target, bool):
            raise ValueError(f"describe_target must be true or false, got {self.describe_target!r}")
        if not isinstance(self.place_input, bool):
            raise ValueError(f"place_input must be true or false, got {self.place_input!r}")
        if self.place_input and not self.anchored:
            raise ValueError("place_input needs wrist_targets 'target' or 'target_start': the basket is read "
                             "relative to the target's table point")
        if self.anchor_snap and not self.anchored:
            raise ValueError("anchor_snap needs wrist_targets 'target' or 'target_start': it moves the chunk's anchor")
        if self.expert_cog_dropout and not self.expert_target:
            raise ValueError("expert_cog_dropout needs expert_target: without the estimate a row would have no scene")
        if not self.pointer_weight >= 0:
            raise ValueError(f"pointer_weight must be >= 0, got {self.pointer_weight}")
        if self.d_model % self.n_heads:
            raise ValueError(f"d_model {self.d_model} must be divisible by n_heads {self.n_heads}")
        if not 1 <= self.exec_steps <= self.chunk:
            raise ValueError(f"exec_steps must be in 1..chunk={self.chunk}, got {self.exec_steps}")
        if self.wrist_targets not in WRIST_TARGETS:
            raise ValueError(f"wrist_targets must be one of {WRIST_TARGETS}, got {self.wrist_targets!r}")
        if self.state_input not in STATE_INPUTS:
            raise ValueError(f"state_input must be one of {STATE_INPUTS}, got {self.state_input!r}")
        if self.chunk_labels not in CHUNK_LABELS:
            raise ValueError(f"chunk_labels must be one of {CHUNK_LABELS}, got {self.chunk_labels!r}")
        if self.action_norm not in ACTION_NORMS:
            raise ValueError(f"action_norm must be one of {ACTION_NORMS}, got {self.action_norm!r}")
        if self.dit_prediction not in ("epsilon", "sample"):
            raise ValueError(f"dit_prediction must be 'epsilon' or 'sample', got {self.dit_prediction!r}")
        if self.freeze_encoder and not self.encoder_init:
            raise ValueError("freeze_encoder needs a pretrained encoder (encoder_init): a frozen random encoder "
                             "would be a handicap, not a recipe")
        if self.choice_rows < 0:
            raise ValueError(f"choice_rows must be >= 0 (0: prefixes are ordinary rows), got {self.choice_rows}")
        if self.shift_copies < 1:
            raise ValueError(f"shift_copies must be >= 1 (1: the unshifted tokens only), got {self.shift_copies}")
        if self.ki_steps > self.chunk:
            raise ValueError(f"ki_steps {self.ki_steps} exceeds chunk {self.chunk}")

    # --- derived --------------------------------------------------------------------------------------
    @property
    def generates_token(self) -> bool:
        return self.sensor_input in ("raw_selected", "grounded_selected") or self.describe_target

    @property
    def generates_description(self) -> bool:
        return self.sensor_input == "grounded_selected" or self.describe_target

    @property
    def grid(self) -> int:
        return self.image_size // 2 ** len(self.enc_channels)

    @property
    def tokens_per_image(self) -> int:
        return (self.grid // self.token_merge) ** 2

    @property
    def anchored(self) -> bool:
        """The chunk's x, y are offsets from the target's table point (wrist_targets "target" or
        "target_start")."""
        return self.wrist_targets in ("target", "target_start")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["enc_channels"] = list(self.enc_channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "MuseVLAConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"MuseVLAConfig: unknown keys {unknown}")
        return cls(**d)


PRESETS: dict[str, dict] = {
    # seconds on a laptop core: for tests
    "tiny": dict(image_size=32, enc_channels=(8, 16), token_merge=1, d_model=32, n_layers=1, n_heads=2, mlp_ratio=2,
                 vocab_size=300, max_instr_tokens=20, max_desc_tokens=8, chunk=4, exec_steps=2, dit_layers=1,
                 diffusion_steps=20, infer_steps=4, batch_size=16, steps=60, warmup_steps=5, lr=3e-3,
                 checkpoint_every=20, shift_px=0),
    # The shipped checkpoints (assets/checkpoints, benchmarks/train_suite.sh): all 8 variants train two at a
    # time, one torch thread each, on the 2 cores. 2000 steps of 64 samples at 1 thread, two runs side by
    # side (train_log.jsonl wall_s, data/demos_v2.h5), took 15.7-23.1 min (RGB rows), 22.2-23.9 min
    # (MuseVLA, RawAdapt: two images per sample) and 41.4-52.3 min (Raw rows: four images per sample), so
    # the costliest row stays inside the 60 min budget. With the frozen pretrained encoder (the issue 18
    # suite, data/demos_v3.h5) the same steps took 9.3-27.3 min plus 1-4.5 min of token caching. Why 2000
    # and not more: the held-out base-task success of the suite was 0/72 for every row at 1000 steps and
    # 7-8/72 for the sensing rows at 2000 (RESULTS.md), so steps are what the rows lack; 2000 is what the
    # Raw rows fit in 60 min. The budget is the machine's limit, and the same for every row.
    # wrist_targets="relative" (issue 18 item 3), chosen per the fairness rule on MuseVLA-RGB / PickPlace-v0:
    # 400 steps at batch 32, seed 0, one thread, the same 112 demos (120 seeds from 100000, noise 0.2), then
    # benchmarks.studies.offline_error on 8 training-seed and 8 unseen-seed (900000+) episodes: first-step wrist
    # error 12.4 / 13.1 cm (absolute) -> 6.4 / 6.1 cm (relative), step 7 11.1 / 11.0 -> 7.9 / 7.7 cm (hold
    # still: 1.6 / 1.6 and 9.2 / 9.5 cm), yaw 42-47 -> 1.6-1.8 deg at step 0. The shipped suite
    # (assets/checkpoints) predates the switch: its config.json files have no wrist_targets key and load
    # as "absolute"; a retrain with this preset is a new suite, not comparable row for row.
    # lambda_diffusion=1.0 (issue 18 item 4; the paper's 1e-2 is the override lambda_diffusion=1e-2), chosen the
    # same way (MuseVLA-RGB, PickPlace-v0, 400 steps at batch 32, one thread, only lambda changes, relative
    # targets): it moves the action term's share of the shared-weight gradient from 0.5% to 61%
    # (benchmarks.studies.loss_mix on the 400-step model); offline, with action_norm "step" (the recipe), mean of
    # seeds 0 and 1, train / unseen, lambda 1e-2 -> 1: wrist step 0 1.44 / 1.40 ->
    # 1.42 / 1.39 cm, step 7 7.37 / 7.31 -> 7.31 / 7.27 cm (seed-to-seed spread 0.3 cm: a tie), yaw equal,
    # finger step 0 0.197 / 0.176 -> 0.175 / 0.166, step 7 0.135 / 0.142 -> 0.121 / 0.123 (better in 12 of
    # 12 paired seed x file x step comparisons, including "dim" at seed 0), val action loss 5-7% lower, val
    # aux loss 4-6% higher. Under "dim" (seed 0) lambda 1 was 0.3 cm worse at step 0 (6.67 / 6.49 vs 6.39 /
    # 6.14) and 0.05-0.1 cm better at step 7; 1e-1 no better than 1e-2 (6.61 / 6.30 at step 0). The wrist
    # error is a tie at 400 steps; the fingers and the action loss decide it.
    # action_norm="step" (issue 18): a (chunk, 18) min-max range; wrist step-0 error 6.39 / 6.14 -> 1.43 /
    # 1.39 cm (under hold still, 1.63 / 1.58), step 7 7.85 / 7.65 -> 7.24 / 7.13 (seed 0, lambda 1e-2).
    # RESULTS.md "Recipe ablation" has every row and its command.
    # max_instr_tokens=96 (issue 19): the prompt must hold the data, not a tuned lever. 24 held every templated
    # instruction (base-task demos: at most 15 tokens) but cut 83% of the synthesized sensing instructions
    # (median 30 tokens, max 52), every two-stage composition (median 59, max 87) and 16 of Table 2's 30 plain
    # instructions (up to 43): their keyword or second stage fell off the end. The text is trimmed to each
    # batch's longest sequence (SpeedLevers.trim_text), so a templated batch costs what it did.
    "small": dict(steps=2000, threads=1, checkpoint_every=250, wrist_targets="relative", lambda_diffusion=1.0,
                  action_norm="step", max_instr_tokens=96),
    # an accelerator: 96 px, a wider and deeper model
    "base": dict(image_size=96, enc_channels=(32, 64, 128, 256), d_model=256, n_layers=6, n_heads=8,
                 dit_layers=4, batch_size=128, steps=30000, threads=8),
}


def make_config(preset: str = "small", **overrides) -> MuseVLAConfig:
    if preset not in PRESETS:
        raise ValueError(f"unknown config preset {preset!r}; choose from {sorted(PRESETS)}")
    return MuseVLAConfig(**(PRESETS[preset] | overrides))


def variant_switches(name: str) -> dict[str, str]:
    if name not in VARIANTS:
        raise ValueError(f"unknown MuseVLA variant {name!r}; choose from {sorted(VARIANTS)}")
    return dict(VARIANTS[name])

