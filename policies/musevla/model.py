"""MuseVLA at laptop scale: shared vision encoder, transformer backbone with sensor tokens, DiT action expert.

Following the paper (Section 4) with every pretrained part replaced by one trained here:

- **Vision encoder** (:class:`ConvEncoder`): a small CNN (with coordinate channels, so positions are easy
  to read out) turns a 64 px image into an 8 x 8 grid of tokens. The *same* encoder embeds the RGB frame and
  the sensor image(s): grounded sensor images live in RGB space, so no per-sensor encoder is needed.
- **Backbone** (:class:`Backbone`): a pre-norm transformer over
  ``[RGB tokens | instruction tokens | generated tokens | sensor-image tokens | cognition token]``.
  The prefix (RGB + instruction) attends bidirectionally, the generated part causally (a prefix LM, as in
  PaliGemma); sensor-image tokens and the cognition token see everything before them. Attention layers keep
  a KV cache so inference runs the prefix once, then one token per generated step, then the sensor image.
- **Generation**: the backbone's tied LM head generates the sensor token (one of ``<None> <Thermal>
  <Acoustic> <mmWave>``, the first generated position is restricted to them) and the target description,
  trained with cross-entropy (``L_sensor + L_target``).
- **Action expert** (:class:`ActionExpert`): a DiT over the action chunk with adaLN-Zero conditioning on the
  cognition feature, the robot state and the diffusion step. ``dit``: DDPM epsilon prediction (cosine
  schedule), DDIM sampling. ``flow``: pi0's flow matching (velocity of the straight noise-to-action path,
  Euler sampling). ``flow_ki``: pi0.5's knowledge insulation: the action expert's loss does not reach the
  backbone (the cognition feature is detached), the backbone instead learns discretised action tokens, and
  the discretised robot state is part of the prompt.

Actions are predicted as normalised *position targets* (the commanded wrist pose and the finger targets,
scaled to [-1, 1] by the training labels' range,
per dimension or, with ``action_norm="step"``, per chunk step and dimension); :mod:`policies.musevla.policy` converts them to the env's
delta interface. Diffusion Policy found position targets far easier to learn than velocities, and here the
expert's wrist deltas are mostly saturated at +-1, so a delta target says little about where to go. The
wrist targets are absolute or, with ``wrist_targets="relative"``, offsets from the commanded pose at
planning time (one chunk-wide frame, not per-step deltas); the model is the same either way, only the
labels, their normalisation range and the policy's conversion differ.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from policies.musevla.anchor import ANCHOR_SCALE, anchor_homography, pixel_to_unit, unit_to_pixel
from policies.musevla.config import MuseVLAConfig
from policies.musevla.tokenizer import EOS, PAD, SENSOR_IDS, SEP

ACTION_DIM = 18
STATE_DIM = 36 + 6  # proprio + the controller's commanded wrist pose
# Image-slot types: what an image token's picture is (the RGB frame, or a sensor image of that sensor).
IMAGE_TYPES = {"rgb": 0, "thermal": 1, "acoustic": 2, "mmwave": 3}
SEG_PREFIX, SEG_GEN, SEG_SENSOR, SEG_COG = 0, 1, 2, 3


class ConvEncoder(nn.Module):
    """(B, H, W, 3) uint8 -> (B, g*g, d) tokens with learned positions."""

    def __init__(self, cfg: MuseVLAConfig):
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 5  # RGB + x, y coordinate channels
        for i, c in enumerate(cfg.enc_channels):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2), nn.GroupNorm(min(8, c), c), nn.GELU()]
            if i > 0:  # a second conv at each coarser scale (the first, at full width, is the costly one)
                layers += [nn.Conv2d(c, c, 3, padding=1), nn.GroupNorm(min(8, c), c), nn.GELU()]
            c_in = c
        self.net = nn.Sequential(*layers)
        # Patch merging: each 2 x 2 block of the last feature map becomes one token (its four feature vectors
        # concatenated), so a 64 px image costs the backbone 16 tokens, not 64, and keeps its fine detail.
        self.merge = cfg.token_merge
        self.proj = nn.Linear(c_in * self.merge ** 2, cfg.d_model)
        n = cfg.tokens_per_image
        self.pos = nn.Parameter(torch.randn(1, n, cfg.d_model) * 0.02)
        s = cfg.image_size
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, s), torch.linspace(-1, 1, s), indexing="ij")
        self.register_buffer("coords", torch.stack([xs, ys])[None], persistent=False)

    def forward(self, img: torch.Tensor) -> torch.Tensor:
        x = img.permute(0, 3, 1, 2).float() / 127.5 - 1.0
        x = torch.cat([x, self.coords.expand(x.shape[0], -1, -1, -1)], 1)
        f = self.net(x)  # (B, C, g, g)
        f = F.pixel_unshuffle(f, self.merge) if self.merge > 1 else f  # (B, C*m*m, g/m, g/m)
        return self.proj(f.flatten(2).transpose(1, 2)) + self.pos


class Block(nn.Module):
    """Pre-norm transformer block with an optional KV cache."""

    def __init__(self, d: int, heads: int, ratio: int):
        super().__init__()
        self.heads = heads
        self.ln1 = nn.LayerNorm(d)
        self.qkv = nn.Linear(d, 3 * d)
        self.proj = nn.Linear(d, d)
        self.ln2 = nn.LayerNorm(d)
        self.mlp = nn.Sequential(nn.Linear(d, ratio * d), nn.GELU(), nn.Linear(ratio * d, d))

    def forward(self, x, mask, past=None, keep=None):
        """``keep`` (a LongTensor of positions, training only): every position is a key and a value, but only
        these are queries, so the block returns (B, len(keep), d): the outputs a loss reads, without the
        attention output, projection and MLP of the rest (the same numbers up to float32 summation order)."""
        B, L, d = x.shape
        q, k, v = self.qkv(self.ln1(x)).view(B, L, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        if past is not None:
            k = torch.cat([past[0], k], 2)
            v = torch.cat([past[1], v], 2)
        if keep is not None:
            q, x, mask = q[:, :, keep], x[:, keep], mask[:, :, keep]
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        x = x + self.proj(y.transpose(1, 2).reshape(B, x.shape[1], d))
        return x + self.mlp(self.ln2(x)), (k, v)


def attention_mask(seg: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """(B, 1, L, L) bool: which key each query may attend to.

    seg: (B, L) segment id per position (prefix, generated, sensor image, cognition); valid: (B, L) bool
    (False for padding). Prefix keys are seen by all; generated keys causally by generated queries and by
    everything after; sensor-image keys by sensor-image and cognition queries; the cognition key by itself.
    """
    L = seg.shape[1]
    sq, sk = seg[:, :, None], seg[:, None, :]
    idx = torch.arange(L, device=seg.device)
    causal = idx[None, :, None] >= idx[None, None, :]
    allowed = (sk == SEG_PREFIX) | ((sk == SEG_GEN) & (((sq == SEG_GEN) & causal) | (sq > SEG_GEN)))
    allowed |= (sk == SEG_SENSOR) & (sq >= SEG_SENSOR)
    allowed |= (sk == SEG_COG) & (sq == SEG_COG)
    allowed &= valid[:, None, :]
    return allowed[:, None]


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of (B,) float steps."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / half)
    a = t.float()[:, None] * freqs[None]
    return torch.cat([torch.cos(a), torch.sin(a)], 1)


class DiTBlock(nn.Module):
    """DiT block with adaLN-Zero: the condition sets shift, scale and gate of attention and MLP."""

    def __init__(self, d: int, heads: int, ratio: int):
        super().__init__()
        self.ln1 = nn.LayerNorm(d, elementwise_affine=False)
        self.attn = nn.MultiheadAttention(d, heads, batch_first=True)
        self.ln2 = nn.LayerNorm(d, elementwise_affine=False)
        self.mlp = nn.Sequential(nn.Linear(d, ratio * d), nn.GELU(), nn.Linear(ratio * d, d))
        self.ada = nn.Linear(d, 6 * d)
        nn.init.zeros_(self.ada.weight)
        nn.init.zeros_(self.ada.bias)

    def forward(self, x, c):
        s1, g1, b1, s2, g2, b2 = self.ada(F.silu(c))[:, None].chunk(6, dim=-1)
        h = self.ln1(x) * (1 + s1) + b1
        x = x + g1 * self.attn(h, h, h, need_weights=False)[0]
        h = self.ln2(x) * (1 + s2) + b2
        return x + g2 * self.mlp(h)


class ActionExpert(nn.Module):
    """Denoises an action chunk (B, K, 18) given the cognition feature, the robot state and the step."""

    def __init__(self, cfg: MuseVLAConfig):
        super().__init__()
        d = cfg.d_model
        self.inp = nn.Linear(ACTION_DIM, d)
        self.pos = nn.Parameter(torch.randn(1, cfg.chunk, d) * 0.02)
        self.cond_cog = nn.Linear(d, d)
        self.cond_state = nn.Sequential(nn.Linear(STATE_DIM, d), nn.GELU(), nn.Linear(d, d))
        self.cond_t = nn.Sequential(nn.Linear(d, d), nn.GELU(), nn.Linear(d, d))
        if cfg.expert_target:  # the state joined with the target estimate (config expert_target)
            self.cond_target = nn.Sequential(nn.Linear(STATE_DIM + 2, d), nn.GELU(), nn.Linear(d, d))
            nn.init.zeros_(self.cond_target[2].weight)  # starts as the model without it
            nn.init.zeros_(self.cond_target[2].bias)
        if cfg.place_input:  # the basket's offset from the target's table point (config place_input)
            self.cond_place = nn.Sequential(nn.Linear(STATE_DIM + 4, d), nn.GELU(), nn.Linear(d, d))
            nn.init.zeros_(self.cond_place[2].weight)  # starts as the model without it
            nn.init.zeros_(self.cond_place[2].bias)
        self.blocks = nn.ModuleList(DiTBlock(d, cfg.n_heads, cfg.mlp_ratio) for _ in range(cfg.dit_layers))
        self.ln = nn.LayerNorm(d, elementwise_affine=False)
        self.ada = nn.Linear(d, 2 * d)
        self.out = nn.Linear(d, ACTION_DIM)
        for m in (self.ada, self.out):
            nn.init.zeros_(m.weight)
            nn.init.zeros_(m.bias)
        self.d = d

    def forward(self, x, t, cog, state, target=None, place=None):
        """``target`` (B, 2): the target estimate in [-1, 1] image coordinates, when config expert_target (with an
        anchored frame: the wrist's offset from the target's table point); ``place`` (B, 2): the basket's offset
        from the target's table point, when config place_input."""
        c = self.cond_cog(cog) + self.cond_state(state) + self.cond_t(timestep_embedding(t, self.d))
        if hasattr(self, "cond_target"):
            if target is None:
                raise ValueError("ActionExpert: this expert conditions on the target estimate (expert_target); "
                                 "pass target")
            c = c + self.cond_target(torch.cat([state, target], -1))
        if hasattr(self, "cond_place"):
            if place is None:
                raise ValueError("ActionExpert: this expert conditions on the basket's offset (place_input); pass place")
            c = c + self.cond_place(torch.cat([state, target, place], -1))
        h = self.inp(x) + self.pos
        for b in self.blocks:
            h = b(h, c)
        s, b = self.ada(F.silu(c))[:, None].chunk(2, dim=-1)
        return self.out(self.ln(h) * (1 + s) + b)


def cosine_alpha_bar(T: int) -> torch.Tensor:
    s = 0.008
    x = torch.linspace(0, T, T + 1, dtype=torch.float64)
    f = torch.cos((x / T + s) / (1 + s) * math.pi / 2) ** 2
    ab = (f / f[0])[1:]
    return ab.clamp(1e-5, 1.0).float()


class MuseVLAModel(nn.Module):
    """The network; :class:`policies.musevla.policy.MuseVLAPolicy` runs it against an env."""

    def __init__(self, cfg: MuseVLAConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.encoder = ConvEncoder(cfg)
        self.tok_emb = nn.Embedding(cfg.vocab_size, d)
        nn.init.normal_(self.tok_emb.weight, std=0.02)  # tied LM head: unit-variance rows would give huge logits
        self.text_pos = nn.Parameter(torch.randn(1, cfg.max_instr_tokens, d) * 0.02)
        self.gen_pos = nn.Parameter(torch.randn(1, cfg.max_desc_tokens + 3, d) * 0.02)
        self.img_type = nn.Embedding(len(IMAGE_TYPES), d)
        self.cog = nn.Parameter(torch.randn(1, 1, d) * 0.02)
        self.blocks = nn.ModuleList(Block(d, cfg.n_heads, cfg.mlp_ratio) for _ in range(cfg.n_layers))
        self.ln_f = nn.LayerNorm(d)
        self.aux = nn.Sequential(nn.Linear(d, d), nn.GELU(), nn.Linear(d, 2))
        if cfg.pointer_weight > 0:  # only then: checkpoints without the pointer keep their state dict
            self.pointer_q, self.pointer_k = nn.Linear(d, d), nn.Linear(d, d)
        self.expert = ActionExpert(cfg)
        if cfg.action_head == "flow_ki":
            self.state_bins = nn.Embedding(STATE_DIM * cfg.ki_bins, d)  # discretised state in the prompt
            self.ki_head = nn.Linear(d, cfg.ki_steps * ACTION_DIM * cfg.ki_bins)
        self.register_buffer("alpha_bar", cosine_alpha_bar(cfg.diffusion_steps))
        # Normalisation, set from the training data (saved with the weights).
        # (18,) with action_norm "dim", (chunk, 18) with "step": both broadcast over (B, chunk, 18)
        act_shape = (ACTION_DIM,) if cfg.action_norm == "dim" else (cfg.chunk, ACTION_DIM)
        self.register_buffer("act_lo", -torch.ones(act_shape))
        self.register_buffer("act_hi", torch.ones(act_shape))
        self.register_buffer("state_mean", torch.zeros(STATE_DIM))
        self.register_buffer("state_std", torch.ones(STATE_DIM))
        self.register_buffer("wrist_lo", -torch.ones(6))
        self.register_buffer("wrist_hi", torch.ones(6))
        if cfg.anchored:  # pixel -> the target's table point (policies.musevla.anchor); not
            # saved: the compiled scene's camera is its one truth, and a float16 export would round it
            h = torch.from_numpy(anchor_homography(cfg.image_size)).float()
            self.register_buffer("anchor_h", h, persistent=False)

    # --- normalisation ------------------------------------------------------------------------------
    def norm_actions(self, a: torch.Tensor) -> torch.Tensor:
        """(..., chunk, 18) targets -> [-1, 1] by the training labels' range (per dimension, or per chunk step
        and dimension with ``action_norm="step"``); :meth:`denorm_actions` inverts it inside the range."""
        return (2 * (a - self.act_lo) / (self.act_hi - self.act_lo) - 1).clamp(-1.5, 1.5)

    def denorm_actions(self, a: torch.Tensor) -> torch.Tensor:
        return self.act_lo + (a.clamp(-1, 1) + 1) * 0.5 * (self.act_hi - self.act_lo)

    def norm_state(self, s: torch.Tensor) -> torch.Tensor:
        return ((s - self.state_mean) / self.state_std).clamp(-10, 10)

    # --- sequence pieces ----------------------------------------------------------------------------
    def _prefix(self, rgb, instr_ids, instr_valid, state_n, rgb_tokens=None):
        """Embeddings, segment ids and validity of [RGB tokens | instruction (| discretised state)].
        ``rgb_tokens``: the encoder's output for ``rgb`` when it was computed once (a frozen encoder)."""
        B = rgb.shape[0]
        img = (self.encoder(rgb) if rgb_tokens is None else rgb_tokens) + self.img_type.weight[IMAGE_TYPES["rgb"]]
        txt = self.tok_emb(instr_ids) + self.text_pos[:, :instr_ids.shape[1]]
        parts, valid = [img, txt], [torch.ones(B, img.shape[1], dtype=torch.bool, device=rgb.device), instr_valid]
        if self.cfg.action_head == "flow_ki":
            bins = self.cfg.ki_bins
            q = ((state_n.clamp(-3, 3) + 3) / 6 * (bins - 1)).round().long()
            ids = q + torch.arange(STATE_DIM, device=q.device)[None] * bins
            parts.append(self.state_bins(ids))
            valid.append(torch.ones(B, STATE_DIM, dtype=torch.bool, device=rgb.device))
        x = torch.cat(parts, 1)
        return x, torch.cat(valid, 1)

    def _sensor_tokens(self, imgs, types, tokens=None):
        """(B, S, H, W, 3) images and (B, S) image-type ids -> (B, S*g*g, d); ``tokens`` (B, S, g*g, d): the
        encoder's output for ``imgs`` when it was computed once (a frozen encoder)."""
        B, S = types.shape
        if S == 0:
            return imgs.new_zeros((B, 0, self.cfg.d_model), dtype=torch.float32)
        tok = self.encoder(imgs.flatten(0, 1)).view(B, S, -1, self.cfg.d_model) if tokens is None else tokens
        tok = tok + self.img_type(types)[:, :, None]
        return tok.flatten(1, 2)

    def _run(self, x, seg, valid, cache=None, keep=None):
        """``keep``: the positions the last block computes outputs for (:meth:`Block.forward`); None: all."""
        mask = attention_mask(seg, valid)
        new = []
        last = len(self.blocks) - 1
        for i, b in enumerate(self.blocks):
            x, kv = b(x, mask, None if cache is None else cache[i], keep if i == last else None)
            new.append(kv)
        return x, new

    # --- training -----------------------------------------------------------------------------------
    def forward_sequence(self, batch: dict, outputs_only: bool = False) -> tuple[torch.Tensor, int, torch.Tensor]:
        """The whole training sequence in one pass (teacher forcing): the final hidden states (B, L, d), the
        prefix length and the normalised state. The cognition token's output is ``h[:, -1]``.

        ``outputs_only``: the last block computes only the outputs a loss reads (the generated positions that
        predict a next token, when the variant generates, and the cognition token): h is then (B, Lg - 1 + 1,
        d) or (B, 1, d) and the returned prefix length 0, so ``h[:, g0:g0 + Lg - 1]`` and ``h[:, -1]`` index
        the same outputs either way (``SpeedLevers.outputs_only``)."""
        state_n = self.norm_state(batch["state"])
        pre, pre_valid = self._prefix(batch["rgb"], batch["instr_ids"], batch["instr_valid"], state_n,
                                      batch.get("rgb_tokens"))
        gen_ids, gen_valid = batch["gen_ids"], batch["gen_valid"]
        gen = self.tok_emb(gen_ids) + self.gen_pos[:, :gen_ids.shape[1]]
        sens = self._sensor_tokens(batch["sensor_imgs"], batch["sensor_types"], batch.get("sensor_tokens"))
        B = pre.shape[0]
        x = torch.cat([pre, gen, sens, self.cog.expand(B, -1, -1)], 1)
        dev = x.device
        seg = torch.cat([torch.full((B, pre.shape[1]), SEG_PREFIX, device=dev),
                         torch.full((B, gen.shape[1]), SEG_GEN, device=dev),
                         torch.full((B, sens.shape[1]), SEG_SENSOR, device=dev),
                         torch.full((B, 1), SEG_COG, device=dev)], 1)
        valid = torch.cat([pre_valid, gen_valid, torch.ones(B, sens.shape[1] + 1, dtype=torch.bool, device=dev)], 1)
        if not outputs_only:
            h, _ = self._run(x, seg, valid)
            return self.ln_f(h), pre.shape[1], state_n
        g0, lg = pre.shape[1], gen.shape[1]
        gen_out = range(g0, g0 + lg - 1) if self.cfg.generates_token else range(0)
        keep = torch.tensor([*gen_out, *self._pointer_positions(g0, lg, sens.shape[1]), x.shape[1] - 1],
                            device=dev)
        h, _ = self._run(x, seg, valid, keep=keep)
        return self.ln_f(h), 0, state_n

    def _pointer_positions(self, prefix_len: int, gen_len: int, n_sensor: int) -> range:
        """Positions in the training sequence of the tokens the pointer loss scores (config
        ``pointer_weight``): the sensor slot's image tokens, else the RGB tokens (the prefix's first); none
        when the pointer is off."""
        if self.cfg.pointer_weight <= 0:
            return range(0)
        if n_sensor:
            return range(prefix_len + gen_len, prefix_len + gen_len + n_sensor)
        return range(self.cfg.tokens_per_image)

    def _pointer_loss(self, cog: torch.Tensor, vis: torch.Tensor, target_xy: torch.Tensor) -> torch.Tensor:
        """Cross-entropy of the cognition token's pointer over the image cells. cog (B, d); vis (B, S*T, d) the
        backbone's outputs at the scored tokens (S images of T cells each, row-major); target_xy (B, 2) in
        [-1, 1] (the aux label, rows with a target only)."""
        n = math.isqrt(self.cfg.tokens_per_image)
        cx, cy = (((target_xy + 1) / 2 * n).floor().long().clamp(0, n - 1)).unbind(1)
        return F.cross_entropy(self._pointer_logits(cog, vis), cy * n + cx)

    def _pointer_logits(self, cog: torch.Tensor, vis: torch.Tensor) -> torch.Tensor:
        """(B, T) each cell's score: the query's dot product with its token's key, pooled over the images."""
        B, d = cog.shape
        q = self.pointer_q(cog)[:, None, None]  # (B, 1, 1, d)
        k = self.pointer_k(vis).view(B, -1, self.cfg.tokens_per_image, d)  # (B, S, T, d)
        return torch.logsumexp((k * q).sum(-1) / math.sqrt(d), 1)

    def loss(self, batch: dict, outputs_only: bool = False) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: rgb (B,H,W,3) u8, instr_ids/instr_valid (B,Li), gen_ids/gen_valid (B,Lg) starting with
        <sep>, sensor_imgs (B,S,H,W,3) u8, sensor_types (B,S), state (B,42), actions (B,K,18) targets (wrist in the config's frame),
        target_xy (B,2) in [-1,1] with target_valid (B,).

        L = L_sensor + L_target + aux_weight * L_aux + lambda_diffusion * L_action (+ L_ki for flow_ki), summed in
        that order from :meth:`loss_terms`."""
        terms = self.loss_terms(batch, outputs_only)
        total = next(iter(terms.values()))[1].new_zeros(())
        logs: dict[str, float] = {}
        for name, (w, t) in terms.items():
            total = total + (t if w == 1.0 else w * t)
            logs[name] = t.item()
        logs["loss"] = total.item()
        return total, logs

    def loss_terms(self, batch: dict, outputs_only: bool = False) -> dict[str, tuple[float, torch.Tensor]]:
        """Each loss term unweighted with its weight in L, in summation order: ``sensor``, ``target`` (the
        text losses, weight 1, variants that generate), ``aux`` (``aux_weight``), ``pointer``
        (``pointer_weight``, when on), ``action``
        (``lambda_diffusion``), ``ki_tokens`` (flow_ki, weight 1). :meth:`loss` sums them;
        ``benchmarks.studies.loss_mix`` takes each term's gradient on the shared weights separately."""
        cfg = self.cfg
        h, prefix_len, state_n = self.forward_sequence(batch, outputs_only)
        gen_ids, gen_valid = batch["gen_ids"], batch["gen_valid"]
        dev = h.device
        terms: dict[str, tuple[float, torch.Tensor]] = {}
        # sensor token and description: output at generated position j predicts token j+1
        if cfg.generates_token:
            g0 = prefix_len
            logits = h[:, g0:g0 + gen_ids.shape[1] - 1] @ self.tok_emb.weight.T  # (B, Lg-1, V)
            tgt = gen_ids[:, 1:].masked_fill(~gen_valid[:, 1:], -100)
            sensor_ids = torch.tensor(sorted(SENSOR_IDS.values()), device=dev)
            terms["sensor"] = (1.0, F.cross_entropy(logits[:, 0][:, sensor_ids],
                                                     torch.searchsorted(sensor_ids, tgt[:, 0].contiguous())))
            if cfg.generates_description and tgt.shape[1] > 1:
                terms["target"] = (1.0, F.cross_entropy(logits[:, 1:].reshape(-1, logits.shape[-1]),
                                                         tgt[:, 1:].reshape(-1), ignore_index=-100))
        cog = h[:, -1]
        # auxiliary: where the current target is in the image (training-only label)
        tv = batch["target_valid"]
        if cfg.aux_weight > 0 and bool(tv.any()):
            terms["aux"] = (cfg.aux_weight, F.smooth_l1_loss(self.aux(cog)[tv], batch["target_xy"][tv], beta=0.05))
        if cfg.pointer_weight > 0:
            S = batch["sensor_types"].shape[1]
            pos = self._pointer_positions(prefix_len, gen_ids.shape[1], S * cfg.tokens_per_image)
            if prefix_len == 0:  # outputs_only: h holds the generated outputs, then these, then the cognition token
                n_gen = gen_ids.shape[1] - 1 if cfg.generates_token else 0
                pos = range(n_gen, n_gen + len(pos))
            vis = h[:, pos.start:pos.stop]
            terms["pointer"] = (cfg.pointer_weight, self._pointer_loss(cog[tv], vis[tv], batch["target_xy"][tv])
                                if bool(tv.any()) else cog.sum() * 0.0)
        a0 = self.norm_actions(batch["actions"])
        place_a = None
        if cfg.anchored:  # the demo's own target point: the labels' origin (train.chunk_targets)
            tgt_a = self.anchor_offset(batch["state"], batch["anchor"])
            if cfg.place_input:
                place_a = (batch["place"] - batch["anchor"]) / ANCHOR_SCALE
        else:
            tgt_a = self.expert_target(cog, batch.get("shift_xy")) if cfg.expert_target else None
        cog_a, state_a = cog, state_n
        av = batch.get("action_valid")  # choice-only rows (config choice_rows) train no action term
        if av is not None and not bool(av.all()):
            a0, cog_a, state_a = a0[av], cog[av], state_n[av]
            tgt_a = None if tgt_a is None else tgt_a[av]
            place_a = None if place_a is None else place_a[av]
        if cfg.expert_cog_dropout and self.training and a0.shape[0]:  # rows that reach from the estimate alone
            keep = torch.rand(a0.shape[0], device=dev) >= cfg.expert_cog_dropout
            cog_a = cog_a * keep[:, None].to(cog_a.dtype)
        if a0.shape[0] == 0:
            terms["action"] = (cfg.lambda_diffusion, cog.sum() * 0.0)
        else:
            terms["action"] = (cfg.lambda_diffusion, self._action_loss(
                a0, cog_a.detach() if cfg.action_head == "flow_ki" else cog_a, state_a, tgt_a, place_a))
        if cfg.action_head == "flow_ki" and a0.shape[0]:
            bins = cfg.ki_bins
            q = ((a0[:, :cfg.ki_steps].clamp(-1, 1) + 1) / 2 * (bins - 1)).round().long()
            logits = self.ki_head(cog_a).view(a0.shape[0], cfg.ki_steps, ACTION_DIM, bins)
            terms["ki_tokens"] = (1.0, F.cross_entropy(logits.reshape(-1, bins), q.reshape(-1)))
        return terms

    def expert_target(self, cog: torch.Tensor, shift_xy: torch.Tensor | None = None) -> torch.Tensor:
        """(B, 2) what the expert reads with config expert_target: the aux head's estimate, detached, in the
        unshifted camera frame (``shift_xy`` (B, 2): a training row's augmentation shift in the same [-1, 1]
        units, subtracted; none when acting)."""
        xy = self.aux(cog).detach()
        return xy if shift_xy is None else xy - shift_xy

    def optional_init_keys(self) -> list[str]:
        """The weights an ``init_weights`` checkpoint may lack, all together or none: parts a recipe adds to
        an earlier model (the target embedding of expert_target), which then keep their init (a zero
        output). Every other key loads strictly."""
        return [k for k in self.state_dict() if k.startswith(("expert.cond_target.", "expert.cond_place."))]

    def target_anchor(self, xy: torch.Tensor) -> torch.Tensor:
        """(B, 2) aux-head coordinates ([-1, 1], as the aux label) -> (B, 2) the wrist slides' (x, y) of the
        table point that pixel sees (wrist_targets="target")."""
        px = unit_to_pixel(xy, self.cfg.image_size)
        q = px @ self.anchor_h[:, :2].T + self.anchor_h[:, 2]
        return q[:, :2] / q[:, 2:]

    def anchor_offset(self, state: torch.Tensor, anchor: torch.Tensor) -> torch.Tensor:
        """(B, 2) what the expert reads with wrist_targets="target": the state's wrist (x, y) (the commanded
        pose, or the measured one with state_input="positions") minus the target's table point, in
        ANCHOR_SCALE units."""
        return (state[:, STATE_DIM - 6:STATE_DIM - 4] - anchor) / ANCHOR_SCALE

    def _action_loss(self, a0, cog, state_n, target=None, place=None):
        B = a0.shape[0]
        eps = torch.randn_like(a0)
        if self.cfg.action_head == "dit":
            t = torch.randint(0, self.cfg.diffusion_steps, (B,), device=a0.device)
            ab = self.alpha_bar[t][:, None, None]
            xt = ab.sqrt() * a0 + (1 - ab).sqrt() * eps
            goal = eps if self.cfg.dit_prediction == "epsilon" else a0
            return F.mse_loss(self.expert(xt, t.float(), cog, state_n, target, place), goal)
        # flow matching (pi0): x_t = t * eps + (1 - t) * a, target velocity eps - a; t ~ Beta(1.5, 1)
        t = torch.distributions.Beta(1.5, 1.0).sample((B,)).to(a0.device) * 0.999 + 0.001
        tt = t[:, None, None]
        xt = tt * eps + (1 - tt) * a0
        return F.mse_loss(self.expert(xt, t * 1000.0, cog, state_n, target, place), eps - a0)

    # --- inference ----------------------------------------------------------------------------------
    @torch.no_grad()
    def encode_prefix(self, rgb, instr_ids, state):
        """Run [RGB | instruction] once; returns the KV cache and the normalised state.

        Later steps append to the cache; their positions are explicit (``gen_pos``, image token positions),
        so nothing but the cache itself needs to be carried between them."""
        state_n = self.norm_state(state)
        valid = torch.ones(1, instr_ids.shape[1], dtype=torch.bool)
        x, v = self._prefix(rgb, instr_ids, valid, state_n)
        seg = torch.full(x.shape[:2], SEG_PREFIX)
        _, cache = self._run(x, seg, v)
        return cache, state_n

    def _step(self, x, cache):
        """Append positions ``x`` after the cached ones; returns the outputs and the grown cache.

        At inference every appended block may see all cached positions and itself: one generated token at a
        time (so causality holds by construction), then the sensor image (bidirectional within, as in
        training), then the cognition token: exactly :func:`attention_mask`'s rules, with no mask needed."""
        new = []
        for i, b in enumerate(self.blocks):
            x, kv = b(x, None, cache[i])
            new.append(kv)
        return self.ln_f(x), new

    @torch.no_grad()
    def generate(self, cache, max_desc: int | None = None) -> tuple[int, list[int], list]:
        """Greedy generation after <sep>: the sensor token (restricted to the four), then (if this variant
        describes) description tokens until <eos>. Returns (sensor id, description ids, cache)."""
        cfg = self.cfg
        max_desc = cfg.max_desc_tokens if max_desc is None else max_desc
        ids = [SEP]
        sensor_ids = sorted(SENSOR_IDS.values())
        desc: list[int] = []
        for j in range(cfg.max_desc_tokens + 2):
            x = self.tok_emb(torch.tensor([[ids[-1]]])) + self.gen_pos[:, j:j + 1]
            h, cache = self._step(x, cache)
            logits = h[0, -1] @ self.tok_emb.weight.T
            if j == 0:
                nxt = sensor_ids[int(torch.argmax(logits[sensor_ids]))]
                if not cfg.generates_description:
                    ids.append(nxt)
                    break
            else:
                logits[PAD] = -float("inf")
                nxt = int(torch.argmax(logits))
                if nxt == EOS or len(desc) >= max_desc:
                    ids.append(EOS)
                    break
                desc.append(nxt)
            ids.append(nxt)
        # feed the last token so later positions see the whole generated text
        x = self.tok_emb(torch.tensor([[ids[-1]]])) + self.gen_pos[:, len(ids) - 1:len(ids)]
        _, cache = self._step(x, cache)
        return ids[1], desc, cache

    @torch.no_grad()
    def teacher_force(self, cache, gen_ids: list[int]):
        """Feed given generated tokens (from <sep> on: the oracle's, or <sep> alone) into the cache."""
        if not gen_ids:
            return cache
        x = self.tok_emb(torch.tensor([gen_ids])) + self.gen_pos[:, :len(gen_ids)]
        _, cache = self._step(x, cache)
        return cache

    @torch.no_grad()
    def cognition(self, cache, sensor_imgs, sensor_types) -> torch.Tensor:
        """Pass 2's backbone part: sensor image(s) then the cognition token on top of the cache -> (1, d)."""
        sens = self._sensor_tokens(sensor_imgs, sensor_types)
        if sens.shape[1]:
            _, cache = self._step(sens, cache)
        h, _ = self._step(self.cog, cache)
        return h[:, -1]

    @torch.no_grad()
    def pointer_cell(self, cache, sensor_imgs, sensor_types) -> int:
        """The cell (row-major over the image's tokens) the pointer head names from pass 2's inputs, as
        :meth:`cognition` runs them: what a checkpoint trained with ``pointer_weight`` thinks holds the
        target (a probe; acting never reads it). Needs the head and a sensor slot."""
        if not hasattr(self, "pointer_q"):
            raise ValueError("pointer_cell: this checkpoint has no pointer head (trained with pointer_weight 0)")
        sens = self._sensor_tokens(sensor_imgs, sensor_types)
        if not sens.shape[1]:
            raise ValueError("pointer_cell: this variant has no sensor slot (its pointer scores the RGB tokens)")
        h_s, cache = self._step(sens, cache)
        h_c, _ = self._step(self.cog, cache)
        return int(self._pointer_logits(h_c[:, -1], h_s).argmax(1)[0])

    @torch.no_grad()
    def act_chunk(self, cache, sensor_imgs, sensor_types, state_n, generator=None,
                  target_offset: torch.Tensor | None = None, drop_cog: bool = False,
                  anchor_fn=None, place_px: torch.Tensor | None = None) -> torch.Tensor:
        """Pass 2: sensor image(s) + cognition token -> the denoised target chunk (K, 18), in the config's wrist
        frame (with wrist_targets="target", x and y come back absolute: the estimate's table point is added
        here, where the estimate is). Probes of how the chunk follows the expert's target estimate (config expert_target;
        benchmarks.studies.target_probe --follow): ``target_offset`` (1, 2) is added to the estimate, in its
        [-1, 1] units; ``drop_cog`` gives the expert no cognition feature, as a training row dropped by
        expert_cog_dropout (the estimate still comes from it). ``anchor_fn``: a function of the estimate (1, 2)
        that returns the one to anchor the chunk at (the policy's: config anchor_snap, target_start). ``place_px``
        (1, 2): the basket's pixel (column, row), with config place_input (NaN or None: not seen, the expert
        reads a zero offset)."""
        cog = self.cognition(cache, sensor_imgs, sensor_types)
        cfg = self.cfg
        tgt = self.expert_target(cog) if cfg.expert_target else None
        if (target_offset is not None or drop_cog) and tgt is None:
            raise ValueError("act_chunk: target_offset and drop_cog need an expert that reads the estimate "
                             "(expert_target)")
        if target_offset is not None:
            tgt = tgt + target_offset
        anchor = None
        if cfg.anchored:  # the estimate's table point: the chunk's x, y origin
            anchor = self.target_anchor(tgt if anchor_fn is None else anchor_fn(tgt))
            tgt = self.anchor_offset(state_n * self.state_std + self.state_mean, anchor)
        place = None
        if cfg.place_input:
            place = torch.zeros(1, 2)
            if place_px is not None and bool(torch.isfinite(place_px).all()):
                place = (self.target_anchor(pixel_to_unit(place_px.float(), cfg.image_size)) - anchor) / ANCHOR_SCALE
        if drop_cog:
            cog = torch.zeros_like(cog)
        x = torch.randn((1, cfg.chunk, ACTION_DIM), generator=generator)
        n = cfg.infer_steps
        if cfg.action_head == "dit":
            ts = torch.linspace(cfg.diffusion_steps - 1, 0, n).round().long()
            for i, t in enumerate(ts):
                ab = self.alpha_bar[t]
                out = self.expert(x, t.float().view(1), cog, state_n, tgt, place)
                if cfg.dit_prediction == "epsilon":
                    x0 = ((x - (1 - ab).sqrt() * out) / ab.sqrt()).clamp(-1, 1)
                else:
                    x0 = out.clamp(-1, 1)
                eps = (x - ab.sqrt() * x0) / (1 - ab).sqrt()
                ab_prev = self.alpha_bar[ts[i + 1]] if i + 1 < n else torch.tensor(1.0)
                x = ab_prev.sqrt() * x0 + (1 - ab_prev).sqrt() * eps
        else:
            for i in range(n):
                t = 1.0 - i / n
                v = self.expert(x, torch.tensor([t * 1000.0]), cog, state_n, tgt, place)
                x = x - v / n
        out = self.denorm_actions(x)[0]
        if anchor is not None:  # x, y back from the target's table point (z and the angles stay relative)
            out = torch.cat([out[:, :2] + anchor, out[:, 2:]], 1)
        return out

    @torch.no_grad()
    def aux_target(self, cog: torch.Tensor) -> torch.Tensor:
        return self.aux(cog)
