"""Where does a trained MuseVLA think the target is? Its auxiliary head's target pixel, read at the first
chunk of fresh scenes, against the candidates' own pixels (issue 28 item 6: does the learner know the target
and fail to go there, or not know it?).

    python -m benchmarks.studies.target_probe --policy runs/levers_base/plan/s0.snapshots/step_0008000 \\
        --seeds 24 --seed-start 50000

The checkpoint's ``aux`` head reads the cognition token (the one the action expert is conditioned on) and
was trained on the stage target's pixel (``target_xy``). For each seed of each ID: reset, run the
policy's pass 1 (RGB + instruction: sensor token, description) and pass 2's backbone on its grounded
sensor image, decode the head's pixel, and compare it with the centroids of the stage's candidates (the
simulator's instance masks). Printed per ID: how often the nearest candidate is a target (right of n),
the median pixel distance to the target (over the scenes where a target shows a pixel: a covered phone
does not), for a checkpoint trained with the pointer (config ``pointer_weight``) how often the candidate
nearest the centre of the cell it names is a target, the same for the cell the pointer is trained to name
(the target's own: what a perfect pointer scores, short of every scene where two drinks share a 16 px
cell), and chance (the mean of 1 / candidates). Selection seeds by default; a probe, not a benchmark row.

Memorised or read? ``--seed-start 100000`` probes the demo seeds, the scenes the policy trained on; a policy
right there and at chance on new seeds has learnt its scenes, not the rule. ``--sensor-image rgb`` puts the
RGB frame in the sensor image's place: on demo seeds, what it still gets right comes from the scene
remembered, not from the sensor.

Does the hand follow what the model knows? ``--follow PX`` (a checkpoint trained with ``expert_target``,
whose action expert reads the aux head's estimate) moves the estimate by PX pixels at each scene's first
chunk and prints how far the chunk's last wrist target moves, beside how far the scripted expert's clean
plan of the same chunk moves when the target itself stands as far away on the table (PX pixels in the head
camera at the target): an action expert that reaches for its estimate moves about as far as that plan.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from benchmarks.studies.sensor_choice import BASE_IDS, candidate_masks
from policies.musevla.anchor import pixel_to_unit


SENSOR_IMAGES = ("grounded", "rgb")


def _pass2(policy, obs: dict, sensor_image: str):
    """The first chunk's pass-2 inputs: the prefix cache after pass 1 (sensor token, description) and the
    sensor slot's images and types, as ``MuseVLAPolicy._plan`` builds them."""
    from policies.musevla.policy import IMAGE_TYPES, state_vector

    if sensor_image not in SENSOR_IMAGES:
        raise ValueError(f"target_probe: sensor_image must be one of {SENSOR_IMAGES}, got {sensor_image!r}")
    m, cfg = policy.model, policy.cfg
    state = torch.from_numpy(state_vector(cfg, obs["proprio"], policy.wrist_cmd))[None]
    cache, _ = m.encode_prefix(torch.from_numpy(obs["rgb"])[None], policy.instr_ids, state)
    token, desc, cache = policy._grounding(cache)
    if sensor_image == "rgb":  # no sensor read, no grounding: the RGB frame in the sensor slot
        imgs, types = obs["rgb"][None].copy(), np.array([IMAGE_TYPES["rgb"]])
    else:
        imgs, types = policy._sensor_input(obs["rgb"], token, desc)
    return cache, torch.from_numpy(imgs)[None], torch.from_numpy(types)[None]


def aux_pixel(policy, obs: dict, sensor_image: str = "grounded") -> np.ndarray:
    """(x, y) pixel the policy's auxiliary head puts the target at, from this observation (the first chunk's
    inputs: the same passes ``MuseVLAPolicy._plan`` runs, stopped at the cognition token). ``sensor_image``
    "rgb" puts the RGB frame where the sensor image goes (the policy's own input when a description grounds
    nothing): what the policy knows of the target without the sensor."""
    with torch.inference_mode():
        return _aux_xy(policy, _pass2(policy, obs, sensor_image))


def pointer_pixel(policy, obs: dict, sensor_image: str = "grounded") -> np.ndarray:
    """The centre pixel (x, y) of the cell the pointer head names (a checkpoint trained with
    ``pointer_weight``), from the same inputs as :func:`aux_pixel`."""
    with torch.inference_mode():
        return _pointer_xy(policy, _pass2(policy, obs, sensor_image))


def _aux_xy(policy, inputs) -> np.ndarray:
    xy = policy.model.aux_target(policy.model.cognition(*inputs))[0].numpy().astype(np.float64)
    return (xy + 1.0) / 2.0 * policy.cfg.image_size - 0.5  # the training label's normalisation, undone


def _pointer_xy(policy, inputs) -> np.ndarray:
    return cell_centre(policy.cfg, policy.model.pointer_cell(*inputs))


def cell_centre(cfg, cell: int) -> np.ndarray:
    """The centre pixel (x, y) of image cell ``cell`` (row-major over the tokens_per_image cells)."""
    n = math.isqrt(cfg.tokens_per_image)
    side = cfg.image_size / n
    return np.array([(cell % n + 0.5) * side - 0.5, (cell // n + 0.5) * side - 0.5])


def label_cell(cfg, target_px: np.ndarray) -> int:
    """The cell the pointer is trained to name for a target at pixel ``target_px`` (x, y): the training
    label's normalisation (``pixel_to_unit``) and the model's cell of it (``_pointer_loss``)."""
    n = math.isqrt(cfg.tokens_per_image)
    xy = pixel_to_unit(np.asarray(target_px, dtype=np.float64), cfg.image_size)
    cx, cy = np.clip(np.floor((xy + 1) / 2 * n), 0, n - 1).astype(int)
    return int(cy * n + cx)


def probe(policy, env, seed: int, sensor_image: str = "grounded") -> dict:
    from muse_envs.perception import mask_centroid

    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    policy.reset(obs["instruction"], u.tools)
    stage = u.episode.stages[0]
    cents = np.array([mask_centroid(k) for k in candidate_masks(u)], dtype=np.float64)
    with torch.inference_mode():  # pass 1 (the description) once, read by both heads
        inputs = _pass2(policy, obs, sensor_image)
        xy = _aux_xy(policy, inputs)
        # the pointer is probed where it scores a sensor slot; an RGB row's scores its RGB tokens, which pass 2
        # does not recompute (its pointer trains, and is not read here)
        probed = hasattr(policy.model, "pointer_q") and policy.cfg.sensor_input != "none"
        pxy = _pointer_xy(policy, inputs) if probed else None
    d = np.linalg.norm(cents - xy, axis=1)
    k = int(np.nanargmin(d))
    t = [i for i, c in enumerate(stage.candidates) if c in stage.targets]
    row = {"seed": seed, "subtask": u.episode.subtask, "candidates": len(stage.candidates),
           "right": stage.candidates[k] in stage.targets,
           "target_px": float(np.nanmin(d[t])) if np.isfinite(d[t]).any() else float("nan")}
    if pxy is not None:  # also the pointer's cell: its centre's nearest candidate
        kp = int(np.nanargmin(np.linalg.norm(cents - pxy, axis=1)))
        row["pointer_right"] = stage.candidates[kp] in stage.targets
    # What a perfect pointer scores on this readout: one that always names its training label's cell (the
    # first target's centroid, as collect labels target_px) is right only where that cell's centre is nearest
    # a target; two drinks in one 16 px cell, or a centroid near a cell's edge, cost it (a neighbouring cell
    # can then do better, so it is a reference, not a bound). None where the target shows no pixel.
    first = stage.candidates.index(stage.targets[0]) if stage.targets[0] in stage.candidates else None
    row["cell_right"] = None
    if first is not None and np.isfinite(cents[first]).all():
        centre = cell_centre(policy.cfg, label_cell(policy.cfg, cents[first]))
        kc = int(np.nanargmin(np.linalg.norm(cents - centre, axis=1)))
        row["cell_right"] = stage.candidates[kc] in stage.targets
    return row


def follow(policy, env, seed: int, px: float) -> dict:
    """Does the action expert follow its target estimate (config ``expert_target``)? At the first chunk of
    scene ``seed``: the chunk sampled with the estimate as it is, then with it moved by ``px`` pixels along the
    image's x and along its y (the same noise each time). Returns how far the chunk's last wrist target moves
    for each (cm), the same with the expert given no cognition feature (``nocog_*``: as a row dropped by
    expert_cog_dropout sees it), the same for the scripted expert's plan with the target moved as far on the table
    (:func:`expert_plan_ends`), and how far ``px`` pixels are on the table at the target (cm, the head camera's
    projection at its grasp point): an action expert that reaches for its estimate moves as the plan does."""
    from benchmarks.studies.failures import _grasp_point
    from muse_envs.sensors.calibration import scene_rig
    from policies.musevla.policy import state_vector

    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    policy.reset(obs["instruction"], u.tools)
    m, cfg = policy.model, policy.cfg
    if not cfg.expert_target:
        raise ValueError("target_probe --follow: this checkpoint's expert does not read the estimate "
                         "(trained without expert_target)")
    d = 2.0 * px / cfg.image_size  # px in the estimate's [-1, 1] units
    with torch.inference_mode():
        cache, imgs, types = _pass2(policy, obs, "grounded")
        state_n = m.norm_state(torch.from_numpy(state_vector(cfg, obs["proprio"], policy.wrist_cmd))[None])
        chunks = [m.act_chunk(cache, imgs, types, state_n, torch.Generator().manual_seed(seed),
                              torch.tensor([off], dtype=torch.float32), drop).numpy()
                  for drop in (False, True) for off in ((0.0, 0.0), (d, 0.0), (0.0, d))]
    end = policy.world_targets(chunks[0], obs["proprio"])[-1, :2]  # the first chunk's end, as _plan commands it
    chunks = [c[-1, :3] for c in chunks]
    target = u.episode.stages[0].targets[0]
    g = _grasp_point(u, target)
    uv = scene_rig().project_rgb(np.stack([g, g + [0.01, 0, 0], g + [0, 0.01, 0]]), (cfg.image_size,) * 2)
    jac = np.stack([uv[1] - uv[0], uv[2] - uv[0]], axis=1)  # pixels per cm of world x and y at the target
    moves = [np.linalg.solve(jac, [px, 0.0]), np.linalg.solve(jac, [0.0, px])]  # cm that move it px in x, y
    plans = expert_plan_ends(env, seed, [np.zeros(2), *moves], cfg.chunk)  # the scene as it is, then moved
    expert = [100 * float(np.linalg.norm(q - plans[0])) for q in plans[1:]]
    return {"seed": seed, "move_x_cm": 100 * float(np.linalg.norm(chunks[1][:2] - chunks[0][:2])),
            "move_y_cm": 100 * float(np.linalg.norm(chunks[2][:2] - chunks[0][:2])),
            "expert_x_cm": expert[0], "expert_y_cm": expert[1],
            "policy_end": end.tolist(), "plan_end": plans[0].tolist(),
            "nocog_x_cm": 100 * float(np.linalg.norm(chunks[4][:2] - chunks[3][:2])),
            "nocog_y_cm": 100 * float(np.linalg.norm(chunks[5][:2] - chunks[3][:2])),
            "table_cm": float(np.mean([np.linalg.norm(m_cm) for m_cm in moves]))}


def expert_plan_ends(env, seed: int, moves_cm: list[np.ndarray], chunk: int) -> list[np.ndarray]:
    """The reference for :func:`follow`: for each move in ``moves_cm`` (world x, y), the last wrist target's
    x, y (m) of the scripted expert's clean plan of the first ``chunk`` steps (the policy's chunk) when the
    stage target stands that far from where scene ``seed`` put it (its free joint moved before the expert's
    first look; the plan looked ahead and undone, ``ScriptedExpert.plan_chunk``)."""
    import mujoco

    from muse_envs.experts.scripted import ScriptedExpert

    ends = []
    for move in moves_cm:
        shift = np.asarray(move, dtype=np.float64) / 100.0
        env.reset(seed=seed)
        u = env.unwrapped
        body = u.scene.instance_body[u.episode.stages[0].targets[0]]
        adr = u.model.jnt_qposadr[u.model.body_jntadr[body]]
        u.data.qpos[adr:adr + 2] += shift
        mujoco.mj_forward(u.model, u.data)
        expert = ScriptedExpert(env, noise=0.0, seed=seed)
        expert.reset()
        ends.append(expert.plan_chunk(chunk)[-1, :2].astype(np.float64))
    return ends


def groups(env_id: str, rows: list[dict], by_subtask: bool) -> list[tuple[str, list[dict]]]:
    """An ID's probe rows, then (``by_subtask``) those of each subtask kind (its first word: hot, cold, ...)."""
    name = env_id.split("/")[-1]
    out = [(name, rows)]
    if by_subtask:
        kinds = sorted({r["subtask"].split("_")[0] for r in rows})
        out += [(f"{name} {k}", [r for r in rows if r["subtask"].split("_")[0] == k]) for k in kinds]
    return out


def summary(rows: list[dict]) -> dict:
    """n; how often the aux head and the pointer (None without one) are nearest a target; how often the
    label cell's centre is (``label_cell`` of ``label_cell_n`` scenes with a visible target: what a pointer
    that always names its training label scores); the median pixel distance to the target (over the scenes
    where it shows a pixel); chance, the mean of 1 / candidates."""
    px = [r["target_px"] for r in rows if np.isfinite(r["target_px"])]
    cells = [r["cell_right"] for r in rows if r.get("cell_right") is not None]
    return {"n": len(rows), "aux": sum(r["right"] for r in rows),
            "pointer": sum(r["pointer_right"] for r in rows) if rows and "pointer_right" in rows[0] else None,
            "label_cell": sum(cells), "label_cell_n": len(cells),
            "median_px": float(np.median(px)) if px else float("nan"),
            "chance": float(np.mean([1.0 / r["candidates"] for r in rows]))}


def main(argv: list[str] | None = None) -> None:
    import muse_envs  # noqa: F401  (registers the IDs gym.make builds)
    from benchmarks.harness import check_ids

    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.target_probe", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True, type=Path, nargs="+", help="MuseVLA checkpoint folder(s)")
    p.add_argument("--ids", nargs="+", default=list(BASE_IDS))
    p.add_argument("--seeds", type=int, default=24)
    p.add_argument("--seed-start", type=int, default=50_000)
    p.add_argument("--by-subtask", action="store_true",
                   help="also a row per subtask kind (its first word: hot, cold, room, occupied, ...)")
    p.add_argument("--sensor-image", choices=SENSOR_IMAGES, default="grounded",
                   help="rgb: the RGB frame where the sensor image goes (what the policy knows of the target "
                        "without the sensor; on demo seeds, how much of the choice is the scene remembered)")
    p.add_argument("--follow", type=float, default=None, metavar="PX",
                   help="instead: move the expert's target estimate by PX pixels (a checkpoint trained with "
                        "expert_target) and print how far the first chunk's wrist goes, beside how far PX "
                        "pixels are on the table")
    a = p.parse_args(argv)
    check_ids(p, a.ids)
    torch.set_num_threads(1)
    if a.follow is not None:
        if not a.follow > 0:
            p.error(f"--follow {a.follow}: a pixel distance > 0")
        _follow_main(p, a)
        return
    print("| policy | ID | aux head's nearest candidate is the target | median px to the target | "
          "pointer's cell nearest the target | pointer on its label cell | chance |\n|---|---|---|---|---|---|---|")
    for folder, env_id, rows in _scenes(p, a, lambda pol, env, s: probe(pol, env, s, a.sensor_image),
                                        _no_aux_head, sensors="all"):
        for name, rs in groups(env_id, rows, a.by_subtask):
            r = summary(rs)
            ptr = "-" if r["pointer"] is None else f"{r['pointer']}/{r['n']}"
            print(f"| {folder} | {name} | {r['aux']}/{r['n']} | {r['median_px']:.1f} | {ptr} | "
                  f"{r['label_cell']}/{r['label_cell_n']} | {100 * r['chance']:.0f}% |", flush=True)


def _no_aux_head(pol) -> str | None:
    return None if hasattr(getattr(pol, "model", None), "aux_target") else \
        "not a MuseVLA checkpoint (no auxiliary target head)"


def _no_estimate(pol) -> str | None:
    return None if getattr(getattr(pol, "cfg", None), "expert_target", False) else \
        "its expert does not read a target estimate (trained without expert_target)"


def _scenes(p, a, fn, refuse, **env_kwargs):
    """For each ``--policy`` folder and ``--ids`` ID: (folder, ID, ``fn(policy, env, seed)`` of each seed),
    the env made at the policy's image size with ``env_kwargs``. A folder that does not load, or that
    ``refuse(policy)`` names a reason against, is refused by the parser with that reason."""
    import gymnasium as gym

    import policies

    for folder in a.policy:
        try:
            pol = policies.load(folder)
        except (ValueError, OSError) as e:
            p.error(f"--policy {folder}: {e}")
        why = refuse(pol)
        if why:
            p.error(f"--policy {folder}: {why}")
        for env_id in a.ids:
            env = gym.make(env_id, image_size=pol.cfg.image_size, **env_kwargs)
            seeds = tqdm(range(a.seed_start, a.seed_start + a.seeds), desc=f"{folder.name} {env_id}",
                         dynamic_ncols=True)
            rows = [fn(pol, env, s) for s in seeds]
            env.close()
            yield folder, env_id, rows


def _follow_main(p, a) -> None:
    print(f"| policy | ID | n | first chunk's wrist, estimate {a.follow:g} px along x (median cm) | expert's, "
          f"target moved as far | along y | expert's | {a.follow:g} px on the table at the target (median cm) | "
          "x, y without the cognition feature | first chunk's end from the plan's (median cm) | the plan's "
          "ends from their mean, over the scenes |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for folder, env_id, rows in _scenes(p, a, lambda pol, env, s: follow(pol, env, s, a.follow), _no_estimate):
        med = {k: float(np.median([r[k] for r in rows]))
               for k in ("move_x_cm", "expert_x_cm", "move_y_cm", "expert_y_cm", "table_cm", "nocog_x_cm",
                         "nocog_y_cm")}
        pe, qe = np.array([r["policy_end"] for r in rows]), np.array([r["plan_end"] for r in rows])
        gap = 100 * float(np.median(np.linalg.norm(pe - qe, axis=1)))  # does it go where the plan goes?
        spread = 100 * float(np.median(np.linalg.norm(qe - qe.mean(0), axis=1)))  # a scene-blind chunk's miss
        print(f"| {folder} | {env_id.split('/')[-1]} | {len(rows)} | {med['move_x_cm']:.2f} | "
              f"{med['expert_x_cm']:.2f} | {med['move_y_cm']:.2f} | {med['expert_y_cm']:.2f} | "
              f"{med['table_cm']:.2f} | {med['nocog_x_cm']:.2f}, {med['nocog_y_cm']:.2f} | {gap:.2f} | "
              f"{spread:.2f} |", flush=True)


if __name__ == "__main__":
    main()
