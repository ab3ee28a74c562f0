"""The base-VLM stand-in of Table 2 (issue 19): MuseVLA's encoder and backbone trained only to caption
PickPlace scenes, with no sensor tokens, no actions and no sensor images.

    python -m policies.musevla.caption --data data/pp_train.h5 --out runs/caption_vlm --steps 600

The paper's first Table 2 row is the base VLM (PaliGemma-2) before any MuseVLA training: it can describe
scenes but has never seen a sensor token. No pretrained VLM can be fetched here, so this one is trained from
scratch the same way, on what a base VLM learns from: images paired with captions. The prompt is the episode's
instruction (what MuseVLA gets), the caption names every placed object with its colour ("the red can and the
blue sponge"), and the loss is next-token cross entropy over the caption (teacher forced, after ``<sep>``).
The checkpoint is a MuseVLA checkpoint (the same architecture as the ``small`` MuseVLA row, with room for
``CAPTION_TOKENS`` generated tokens) whose action expert is untrained; :func:`caption` generates freely (any
token, not only the four sensor tokens), which is how Table 2 reads it.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from policies.musevla.tokenizer import EOS, PAD, SEP, TextTokenizer

CAPTION_TOKENS = 24  # generated positions: a three-object caption is 12-20 BPE tokens


def scene_caption(env) -> str:
    """Every placed object of ``env`` (a MuseEnv after reset) as "the <colour> <noun>", joined with "and"."""
    from muse_envs.objects import CATALOG

    u = env.unwrapped
    parts = []
    for inst in u.episode.placements:
        spec = u.scene.slots[inst]
        noun = spec.words[0] if spec.name in CATALOG or not spec.synonyms else spec.synonyms[0]
        colour = u.colours.get(inst, "")
        parts.append(f"the {colour} {noun}".replace("  ", " "))
    return " and ".join(parts)


def episode_captions(path: str | Path) -> list[str]:
    """One caption per episode of a demo file, from its env reset at the episode's seed (same scene)."""
    import gymnasium as gym

    import muse_envs  # noqa: F401
    from muse_envs.episodes.demos import DemoDataset

    with DemoDataset(path) as ds:
        metas = [(e.env_id, e.seed) for e in ds.episodes]
    envs: dict[str, object] = {}
    out = []
    for env_id, seed in metas:
        if env_id not in envs:
            envs[env_id] = gym.make(env_id, image_size=16)
        env = envs[env_id]
        env.reset(seed=seed)
        out.append(scene_caption(env))
    for env in envs.values():
        env.close()
    return out


def _lm_loss(model, batch: dict) -> torch.Tensor:
    h, g0, _ = model.forward_sequence(batch)
    gen = batch["gen_ids"]
    logits = h[:, g0:g0 + gen.shape[1] - 1] @ model.tok_emb.weight.T
    tgt = gen[:, 1:].masked_fill(~batch["gen_valid"][:, 1:], -100)
    return F.cross_entropy(logits.reshape(-1, logits.shape[-1]), tgt.reshape(-1), ignore_index=-100)


def train_caption(data: str | Path, out: str | Path, steps: int = 600, preset: str = "small", seed: int = 0,
                  progress: bool = True, **overrides):
    """Train the caption model on ``data``'s RGB frames (every step; the scene's caption of its episode) and
    save it to ``out`` (a MuseVLA checkpoint). Returns the policy."""
    from muse_envs.episodes.demos import DemoDataset
    from policies.musevla.config import make_config
    from policies.musevla.policy import MuseVLAPolicy, default_corpus, state_vector
    from policies.musevla.train import _pad, lr_at, make_optimizer, wrist_ranges

    cfg = make_config(preset, **({"sensor_input": "grounded_selected", "max_desc_tokens": CAPTION_TOKENS,
                                  "steps": steps, "seed": seed} | overrides))
    torch.set_num_threads(cfg.threads)
    caps = episode_captions(data)
    with DemoDataset(data, chunk=cfg.chunk) as ds:
        if ds.image_size != (cfg.image_size, cfg.image_size):
            raise ValueError(f"{data}: frames are {ds.image_size} px, the config wants {cfg.image_size}")
        a = ds.load_all(["rgb", "proprio", "instruction", "wrist_target"])
    tok = TextTokenizer.train(list(dict.fromkeys(caps + list(a["instruction"]))) + default_corpus(),
                              vocab_size=cfg.vocab_size)
    policy = MuseVLAPolicy(cfg, tokenizer=tok)
    model = policy.model
    instr = _pad([tok.encode(t) for t in a["instruction"]], cfg.max_instr_tokens)
    gen = _pad([[SEP] + tok.encode(caps[int(e)])[:cfg.max_desc_tokens + 1] + [EOS] for e in a["episode"]],
               cfg.max_desc_tokens + 3)
    state = state_vector(cfg, a["proprio"], a["wrist_target"])
    model.state_mean.copy_(torch.from_numpy(state.mean(0)))
    model.state_std.copy_(torch.from_numpy(np.maximum(state.std(0), 1e-3)))
    lo, hi = wrist_ranges()
    model.wrist_lo.copy_(torch.from_numpy(lo.astype(np.float32)))
    model.wrist_hi.copy_(torch.from_numpy(hi.astype(np.float32)))
    model.train()
    opt = make_optimizer(model, cfg)
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    H = cfg.image_size
    log, t0, losses = [], time.time(), []
    for step in tqdm(range(steps), desc="caption", disable=not progress):
        idx = rng.integers(0, len(instr), cfg.batch_size)
        batch = {"rgb": torch.from_numpy(a["rgb"][idx]), "instr_ids": torch.from_numpy(instr[idx]),
                 "instr_valid": torch.from_numpy(instr[idx] != PAD), "gen_ids": torch.from_numpy(gen[idx]),
                 "gen_valid": torch.from_numpy(gen[idx] != PAD),
                 "sensor_imgs": torch.zeros((len(idx), 0, H, H, 3), dtype=torch.uint8),
                 "sensor_types": torch.zeros((len(idx), 0), dtype=torch.long), "state": torch.from_numpy(state[idx])}
        for g in opt.param_groups:
            g["lr"] = lr_at(step, cfg)
        loss = _lm_loss(model, batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        losses.append(loss.item())
        if (step + 1) % 100 == 0 or step + 1 == steps:
            log.append({"step": step + 1, "caption_loss": float(np.mean(losses)), "wall_s": round(time.time() - t0, 1)})
            losses = []
    model.eval()
    policy.save(out, train_log=log)
    return policy


@torch.no_grad()
def caption(policy, rgb: np.ndarray, instruction: str, proprio: np.ndarray | None = None,
            max_tokens: int | None = None) -> tuple[int, str]:
    """Free greedy generation after ``<sep>`` (any token of the vocabulary): (first token id, decoded text)."""
    from muse_envs.robot.hand import HOME_WRIST

    m, cfg = policy.model, policy.cfg
    max_tokens = cfg.max_desc_tokens + 2 if max_tokens is None else max_tokens
    ids = policy.tokenizer.encode(instruction)[:cfg.max_instr_tokens] or [PAD]
    proprio = np.zeros(36, np.float32) if proprio is None else proprio
    state = torch.from_numpy(np.concatenate([proprio, HOME_WRIST]).astype(np.float32))[None]
    cache, _ = m.encode_prefix(torch.from_numpy(np.ascontiguousarray(rgb))[None], torch.tensor([ids]), state)
    out = [SEP]
    for j in range(max_tokens):
        x = m.tok_emb(torch.tensor([[out[-1]]])) + m.gen_pos[:, j:j + 1]
        h, cache = m._step(x, cache)
        logits = h[0, -1] @ m.tok_emb.weight.T
        logits[PAD] = -float("inf")
        nxt = int(torch.argmax(logits))
        if nxt == EOS:
            break
        out.append(nxt)
    first = out[1] if len(out) > 1 else EOS
    return first, policy.tokenizer.decode(out[1:])


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m policies.musevla.caption", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, type=Path, help="a demo file of PickPlace episodes")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    if not a.data.is_file():
        p.error(f"--data {a.data}: no such demonstration file")
    if a.steps < 1:
        p.error(f"--steps must be >= 1, got {a.steps}")
    try:
        policy = train_caption(a.data, a.out, a.steps, threads=a.threads)
    except (ValueError, OSError) as e:
        p.error(str(e))
    from policies.checkpoint import read_checkpoint

    print(json.dumps(read_checkpoint(a.out).train_log[-1]))


if __name__ == "__main__":
    main()
