"""Does an image token carry the target drink's temperature? A linear probe on the tokens MuseVLA's backbone
reads (issue 28 item 6: where is the thermal choice lost?).

    python -m benchmarks.studies.token_probe --data data/demos_v5_prefix.h5
    python -m benchmarks.studies.token_probe --data data/demos_v5_prefix.h5 \\
        --policy runs/levers_base/plan+finetune/s0.snapshots/step_0002000

For every ThermalPickPlace episode of the demo file (its first step: the scene the first chunk chooses
in), the grounded thermal image is built as the policy builds it (``policies.musevla.policy.sensor_images``)
and the token whose 16 px cell holds the target's centroid (``target_px``) is labelled with the target's
temperature class, read off the episode's subtask (``hot_can`` -> hot): the instruction's word, the thing the
policy must match in the image. A multinomial logistic regression (standardised inputs, L2, full batch) is
fitted on the episodes of even seeds and scored on those of odd seeds, for each input:

- ``pixels``: the grounded image's own 16 x 16 x 3 cell (what any encoder could at most recover);
- ``rgb pixels``: the RGB frame's cell (a control: the drinks' colours do not tell their temperature, so
  this one should stay near the majority class);
- ``encoder``: the token the frozen pretrained encoder (``--encoder``, the shipped one by default) makes of
  that cell, the input of every frozen-encoder row;
- each ``--policy`` checkpoint's own encoder (a fine-tuned one's).

Printed: held-out accuracy per input with its Wilson 95 % interval, the majority class's share, and the
accuracy per class. A probe that reads the class from pixels but not from the tokens locates the loss in the
encoder; one that reads it from both leaves it to the backbone's matching of word and colour.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from benchmarks.stats import wilson_interval

CLASSES = ("cold", "room", "hot")
THERMAL_ID = "MuseEnvs/ThermalPickPlace-v0"


def scenes(path: Path, cfg, env_id: str = THERMAL_ID, limit: int | None = None) -> dict[str, np.ndarray]:
    """The first step of every ``env_id`` episode: RGB frame, grounded sensor image, target pixel, class
    index (``CLASSES``) and seed. Episodes whose target shows no pixel are left out."""
    from muse_envs.episodes.demos import DemoDataset
    from muse_envs.episodes.labels import SENSOR_TOKENS
    from policies.musevla.policy import sensor_images

    out: dict[str, list] = {k: [] for k in ("rgb", "sensor", "target_px", "label", "seed")}
    with DemoDataset(path) as ds:
        eps = [e for e in ds.episodes if e.env_id == env_id][:limit]
        if not eps:
            raise ValueError(f"{path}: no {env_id} episodes")
        for e in tqdm(eps, desc="scenes", dynamic_ncols=True):
            cls = e.subtask.split("_")[0]
            if cls not in CLASSES:
                raise ValueError(f"{path}: episode {e.key} has subtask {e.subtask!r}, not one of a temperature "
                                 f"class {CLASSES}")
            a = ds.sample(e.start, chunk=1, keys=["rgb", "token", "mask", "target_px", "thermal", "acoustic",
                                                  "mmwave"])  # step 0 alone, not the whole episode
            if not np.all(np.isfinite(a["target_px"])):
                continue
            heat = {s: a[s].astype(np.float32) for s in ("thermal", "acoustic", "mmwave")}
            im, _ = sensor_images(cfg, a["rgb"], SENSOR_TOKENS[int(a["token"])], heat, a["mask"])
            out["rgb"].append(a["rgb"])
            out["sensor"].append(im[0])
            out["target_px"].append(a["target_px"])
            out["label"].append(CLASSES.index(cls))
            out["seed"].append(e.seed)
    return {k: np.stack(v) for k, v in out.items()}


def target_token(target_px: np.ndarray, image_size: int, grid: int) -> np.ndarray:
    """(N,) index of the token (row-major over the grid x grid cells) holding each target pixel (x, y)."""
    cell = image_size / grid
    col = np.clip((target_px[:, 0] // cell).astype(int), 0, grid - 1)
    row = np.clip((target_px[:, 1] // cell).astype(int), 0, grid - 1)
    return row * grid + col


def cell_pixels(images: np.ndarray, token: np.ndarray, grid: int) -> np.ndarray:
    """(N, cell * cell * 3) float32: each image's pixels of its token's cell."""
    n, size = len(images), images.shape[1]
    c = size // grid
    rows, cols = token // grid, token % grid
    return np.stack([images[i, rows[i] * c:(rows[i] + 1) * c, cols[i] * c:(cols[i] + 1) * c].reshape(-1)
                     for i in range(n)]).astype(np.float32)


@torch.no_grad()
def encoder_tokens(encoder, images: np.ndarray, token: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(N, d) float32: the encoder's token at each image's ``token``."""
    encoder.eval()
    out = []
    for k in range(0, len(images), chunk):
        t = encoder(torch.from_numpy(np.ascontiguousarray(images[k:k + chunk]))).numpy()
        out.append(t[np.arange(len(t)), token[k:k + chunk]])
    return np.concatenate(out).astype(np.float32)


def fit_probe(x: np.ndarray, y: np.ndarray, x_test: np.ndarray, n_classes: int = len(CLASSES),
              weight_decay: float = 1e-2, iters: int = 500, seed: int = 0) -> np.ndarray:
    """Predicted classes of ``x_test`` by a multinomial logistic regression fitted on (x, y): inputs
    standardised with the training split's mean and std, L2 ``weight_decay`` on the weights, full-batch
    L-BFGS (deterministic for a seed)."""
    mu, sd = x.mean(0), x.std(0) + 1e-6
    xt = torch.from_numpy((x - mu) / sd)
    yt = torch.from_numpy(y.astype(np.int64))
    g = torch.Generator().manual_seed(seed)
    lin = torch.nn.Linear(x.shape[1], n_classes)
    with torch.no_grad():
        lin.weight.copy_(torch.randn(lin.weight.shape, generator=g) * 0.01)
        lin.bias.zero_()
    opt = torch.optim.LBFGS(lin.parameters(), lr=1.0, max_iter=iters, history_size=20,
                            line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(lin(xt), yt) + weight_decay * lin.weight.pow(2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():
        return lin(torch.from_numpy((x_test - mu) / sd)).argmax(1).numpy()


def probe_table(features: dict[str, np.ndarray], label: np.ndarray, train: np.ndarray, weight_decay: float
                ) -> list[dict]:
    """One row per input: held-out right / n, accuracy per class, and the majority class's share."""
    test = ~train
    rows = []
    for name, x in features.items():
        pred = fit_probe(x[train], label[train], x[test], weight_decay=weight_decay)
        yt = label[test]
        per = {c: (int(((pred == k) & (yt == k)).sum()), int((yt == k).sum())) for k, c in enumerate(CLASSES)}
        rows.append({"input": name, "right": int((pred == yt).sum()), "n": int(len(yt)), "per_class": per,
                     "majority": float(np.bincount(yt, minlength=len(CLASSES)).max() / max(len(yt), 1))})
    return rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.token_probe", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, required=True, help="a demo file with ThermalPickPlace episodes")
    p.add_argument("--encoder", type=Path, default=Path("assets/encoder/encoder.safetensors"),
                   help="the frozen pretrained encoder (default: the shipped one)")
    p.add_argument("--policy", nargs="*", default=[], help="MuseVLA checkpoints whose own encoders to probe too")
    p.add_argument("--limit", type=int, default=None, help="at most this many episodes (default: all)")
    p.add_argument("--weight-decay", type=float, default=1e-2, help="the probe's L2 (default 1e-2)")
    a = p.parse_args(argv)
    if not a.data.is_file():
        p.error(f"--data {a.data}: no such demo file")
    if not a.encoder.is_file():
        p.error(f"--encoder {a.encoder}: no such encoder file")
    for c in a.policy:
        if not Path(c).exists():
            p.error(f"--policy {c}: no such checkpoint")
    if a.limit is not None and a.limit < 4:
        p.error(f"--limit must be >= 4, got {a.limit}")
    torch.set_num_threads(1)
    from policies.musevla.config import VARIANTS, make_config
    from policies.musevla.model import ConvEncoder
    from policies.musevla.pretrain import load_encoder

    cfg = make_config("small", **VARIANTS["musevla"])
    s = scenes(a.data, cfg, limit=a.limit)
    grid = int(round(cfg.tokens_per_image ** 0.5))
    tok = target_token(s["target_px"], cfg.image_size, grid)
    train = s["seed"] % 2 == 0
    if train.all() or not train.any():
        p.error(f"{a.data}: the probe needs episodes of both even and odd seeds")
    enc = ConvEncoder(cfg)
    load_encoder(a.encoder, enc)
    features = {"pixels": cell_pixels(s["sensor"], tok, grid), "rgb pixels": cell_pixels(s["rgb"], tok, grid),
                f"encoder {a.encoder}": encoder_tokens(enc, s["sensor"], tok)}
    if a.policy:
        import policies

        for c in a.policy:
            pol = policies.load(c)
            features[f"encoder of {c}"] = encoder_tokens(pol.model.encoder, s["sensor"], tok)
    rows = probe_table(features, s["label"], train, a.weight_decay)
    print(f"{a.data}: {len(s['label'])} ThermalPickPlace scenes, probe fitted on {int(train.sum())} (even seeds), "
          f"scored on {int((~train).sum())} (odd seeds)")
    print("| input | held-out right | 95% CI | " + " | ".join(CLASSES) + " | majority class |")
    print("|---|---|---|" + "---|" * len(CLASSES) + "---|")
    for r in rows:
        lo, hi = wilson_interval(r["right"], r["n"])
        per = " | ".join(f"{k}/{n}" for k, n in r["per_class"].values())
        print(f"| {r['input']} | {r['right']}/{r['n']} ({r['right'] / r['n']:.0%}) | {lo:.0%}-{hi:.0%} | {per} | "
              f"{r['majority']:.0%} |")


if __name__ == "__main__":
    main()
