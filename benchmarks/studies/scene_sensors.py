"""Does each sensor single out its target in the real task scenes? Sensor physics measured there (the figures
behind tests/sensors/test_scene_physics.py).

    python -m benchmarks.studies.scene_sensors [--seeds 50] [--gate-top-cut-cm 0]

First line: the radar equation's SNR of the reference can at 0.5 m (RadarConfig's datasheet figures).

Prints, per base task, on how many seeds the target ranks right in its modality (mean heatmap inside each
candidate's mask: hot/occupied strongest, cold/empty weakest, room in between), and the mmWave contrast of
the occupied box over the best empty one per hidden item (median, 10th percentile, right box count), and
each radar object's echo against the reference can as the radar sees it in one scene (its facets' and
image paths' coherent sum): what the physical-optics model makes of the hand, a box and the hidden items.

Ablations of the box physics (``sensors.boxes``, ``scene_sensors.BOX_SHAPES`` / ``CORNER_PATHS`` / ...), each
restoring one part of the previous model: ``--flat-boxes`` (flat, square panels: no warp, no lean),
``--no-corner-paths`` (single bounces only, no inner-corner or item-corner multi-bounce paths),
``--warp-limit-per-m W`` (the panels' warp drawn up to W instead of TAPPI's 0.55 1/m; 0.12 is a supplier's
+-15 mm per metre planarity tolerance), ``--dense-board`` (every box of the previous fixed 5.0 mm stack of
2.5 - 0.15j liners, the upper bound at normal incidence, instead of its own drawn C-flute board), ``--radar-pol-per-bounce`` (each
bounce's TE / TM split from the radar's own field, the previous polarisation), ``--no-flaps`` (a flat floor
instead of the minor flaps over the major ones), ``--no-glue-joint``, ``--no-fold-radii`` (faces flat to the
sharp edges), ``--no-divergence`` (bowed faces reflect with a flat mirror's spreading); ``--previous-model``:
all of the new levers off at once.

What-ifs (off by default; what a real radar could change, not the env): ``--polarisation horizontal`` (the
radar's E field along the array's right axis instead of its up axis), ``--polarisation both`` (a dual-
polarised radar: the vertical and the horizontal maps fused), ``--bandwidth-ghz 7`` (a 57-64 GHz sweep
instead of 58-62 GHz), ``--second-view AZ,DEP`` (a second radar on its own bracket, ``builder.radar_mount``
at that azimuth and depression and the same range, its own calibration). Fused maps: each box's dB mean
is the average over the maps before ranking; the radar chains and RadarBoxOpen are then printed per map
and fused. ``--seed0 S`` moves
the scenes to seeds S..S+N-1 (choose on seeds >= 1000; 0-49 are the report seeds).

``--masks`` adds what the map holds in the boxes' masks, one object group at a time (clean maps): the item
in its own box, the boxes' own structures, and what fills the loudest empty box (the item's spill, the
parked hand, the boxes, everything but the item).

``--gate-top-cut-cm C`` lowers the top of the radar map's gated slab (``scene_sensors.WORKSPACE_Z_M``, table
top to box top) by C cm, so each pixel keeps only the range bins under the lids (the spec's "range bins
chosen just under the lids"): an experiment on the map's processing, not the env's default.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
from contextlib import contextmanager  # noqa: E402


import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import gymnasium as gym  # noqa: E402

from muse_envs.scene import builder  # noqa: E402
from muse_envs.sensors import calibration as calib_mod  # noqa: E402
from muse_envs.sensors.evaluation import MODALITY, box_contrast, candidate_means, count_right  # noqa: E402
from muse_envs.sensors import scattering, scene_sensors  # noqa: E402
from muse_envs.sensors.radar import REF_RCS_M2, RadarConfig, Scatterers  # noqa: E402
from muse_envs.tasks.families import HIDDEN_ITEMS  # noqa: E402


ITEMS = HIDDEN_ITEMS  # the RadarThenPick items (the catalog's bottle is not one; sensor_physics has it)


def _echo_db(sc, rm) -> float:
    """Coherent echo power (dB re the reference can) of scatterers at the array centre, range-compensated
    to their median range (see :func:`echo_levels_db`)."""
    if sc is None or not len(sc):
        return -np.inf
    k = 2 * np.pi / rm.config.wavelength_m
    d1 = np.linalg.norm(sc.positions - rm.pose.origin, axis=1)
    d2 = np.linalg.norm(sc.rx - rm.pose.origin, axis=1)
    r = float(np.median(d1))
    gain = 10 ** (-sc.two_way_loss_db / 20)
    field = np.sum(sc.amplitude * gain * np.exp(-1j * k * (d1 + d2)) * r * r / (d1 * d2))
    return float(10 * np.log10(max(abs(field) ** 2, 1e-30)))


def echo_breakdown(seeds: range) -> dict[str, dict[str, np.ndarray]]:
    """Per RadarThenPick scene and hidden item, the echo (dB re the reference can, :func:`_echo_db`) of each
    box's own structure, empty or holding the item, and of the item, split by path kind: direct, single
    bounce (on the table, a floor or a wall), corner (two bounces: a box's inner corners, the item's corner
    with a wall and the floor) and all together. {"empty box" / "occupied box" / item: {kind: (n,) dB}}."""
    out: dict[str, dict[str, list]] = {}
    for item in ITEMS:
        env = gym.make("MuseEnvs/RadarThenPick-v0", subtask=item)
        u = env.unwrapped
        for s in seeds:
            u.reset(seed=s)
            rm = scene_sensors.radar_model(u)
            frame = rm._frame()
            near = rm._near(frame)
            names = list(u.episode.placements)
            full = {n for n, c in u.episode.hidden.box_contents.items() if c}
            for gi, name in enumerate(names):
                if name in u.episode.stages[0].candidates:
                    key = "occupied box" if name in full else "empty box"
                elif any(name in c for c in u.episode.hidden.box_contents.values()):
                    key = item
                else:
                    continue
                parts = rm._group_scatterers(rm._groups[gi], np.flatnonzero(near[gi]), frame, split=True)
                row = out.setdefault(key, {})
                for kind in ("direct", "single", "corner"):
                    row.setdefault(kind, []).append(_echo_db(parts.get(kind), rm))
                row.setdefault("all", []).append(_echo_db(Scatterers.concat(*parts.values()) if parts else None, rm))
        env.close()
    return {k: {kind: np.array(v) for kind, v in row.items()} for k, row in out.items()}


def mask_breakdown(seeds: range) -> dict[str, dict[str, np.ndarray]]:
    """Per RadarThenPick scene and hidden item, what the radar map holds in the boxes' masks, from clean maps
    of one object group at a time (the residual profile's parts, through the env's back-projection): the
    item alone in its own box's mask; the occupied box's own structure there; the best empty box's own
    structure in its mask; and in the mask of the empty box the full clean map reads loudest: the item
    alone (its spill), the parked hand alone, the boxes alone, everything but the item, everything.
    {item: {quantity: (n,) mean dB}}."""
    from muse_envs.perception import SimSegmenter
    out: dict[str, dict[str, list]] = {}
    for item in ITEMS:
        env = gym.make("MuseEnvs/RadarThenPick-v0", subtask=item)
        u = env.unwrapped
        row = out.setdefault(item, {})
        for s in seeds:
            u.reset(seed=s)
            radar, rm = u.tools._radar_parts()
            frame = rm._frame()
            near = rm._near(frame)
            names = list(u.episode.placements) + ["basket", "hand"]
            groups = {names[gi]: rm._group_scatterers(m, np.flatnonzero(near[gi]), frame)
                      for gi, m in enumerate(rm._groups)}
            cands = list(u.episode.stages[0].candidates)
            occ = next(c for c in cands if u.episode.hidden.box_contents.get(c))
            held = u.episode.hidden.box_contents[occ][0]
            seg = SimSegmenter(u)
            masks = {c: seg.mask_of([c]) for c in cands}
            table = rm._table_residual(rm._losses(rm._table.positions))

            def mean_in(parts, box):
                prof = radar.range_profiles(Scatterers.concat(*parts), rm.pose, None, noise=False)
                return float(u.tools._radar_rgb_imager.heatmap_db(prof)[masks[box]].mean())
            everything = list(groups.values()) + [table]
            full = {c: mean_in(everything, c) for c in cands}
            empties = [c for c in cands if c != occ]
            best = max(empties, key=lambda c: full[c])
            for key, val in (("item in its box", mean_in([groups[held]], occ)),
                             ("occupied box's structure", mean_in([groups[occ]], occ)),
                             ("best empty box's own structure", max(mean_in([groups[c]], c) for c in empties)),
                             ("item in the loudest empty box", mean_in([groups[held]], best)),
                             ("hand there", mean_in([groups["hand"]], best)),
                             ("boxes there", mean_in([groups[c] for c in cands], best)),
                             ("all but the item there", mean_in([g for k, g in groups.items() if k != held] + [table], best)),
                             ("the occupied box, full", full[occ]), ("the loudest empty box, full", full[best])):
                row.setdefault(key, []).append(val)
        env.close()
    return {k: {q: np.array(v) for q, v in row.items()} for k, row in out.items()}


def echo_levels_db(seed: int = 0) -> dict[str, float]:
    """Each radar object's echo re the reference can as the radar sees it in a RadarThenPick scene (seed
    0): the coherent sum of its facets' and image paths' echoes at the array centre, exact two-way paths
    and wall losses, range-compensated to ref_range_m, i.e. |sum a_i 10^(-L_i / 20) e^{-j k (d_tx + d_rx)}
    R^2 / (d_tx d_rx)|^2 with R the object's own range."""
    env = gym.make("MuseEnvs/RadarThenPick-v0")
    u = env.unwrapped
    u.reset(seed=seed)
    rm = scene_sensors.radar_model(u)
    frame = rm._frame()
    near = rm._near(frame)
    names = list(u.episode.placements) + ["basket", "hand"]
    out = {}
    for gi, members in enumerate(rm._groups):
        sc = rm._group_scatterers(members, np.flatnonzero(near[gi]), frame)
        if not len(sc):
            continue
        out[names[gi] if gi < len(names) else str(gi)] = _echo_db(sc, rm)
    env.close()
    return out


def box_open_contrast(seeds: range) -> np.ndarray:
    """RadarBoxOpen's margin (dB) per scene: occupied target minus the best empty box, or for the "open the
    empty box" sub-task the weakest occupied box minus the empty target (> 0: ranked right)."""
    env = gym.make("MuseEnvs/RadarBoxOpen-v0")
    u = env.unwrapped
    out = []
    for s in seeds:
        u.reset(seed=s)
        means, target = candidate_means(u, "mmwave")
        others = [v for c, v in means.items() if c != target]
        out.append(min(others) - means[target] if u.episode.subtask == "empty" else means[target] - max(others))
    env.close()
    return np.array(out)


POLARISATIONS = {"vertical": np.array([0.0, 1.0, 0.0]), "horizontal": np.array([1.0, 0.0, 0.0])}


@contextmanager
def radar_mounted(pos: np.ndarray | None, rot: np.ndarray | None, pol: str | None = None):
    """Scenes built inside see the radar at (pos, rot) with its own calibration (``radar_pose.set_mount``;
    None: where it is) and with its E field along ``pol`` (POLARISATIONS; None: as it is). Restored on exit."""
    from benchmarks.studies.radar_pose import set_mount
    old = builder.RADAR_POS, builder.RADAR_ROT, calib_mod.load_calibration, scattering.POLARISATION_SENSOR
    try:
        if pos is not None:
            set_mount(pos, rot)
        if pol is not None:
            scattering.POLARISATION_SENSOR = POLARISATIONS[pol]
        yield
    finally:
        builder.RADAR_POS, builder.RADAR_ROT, calib_mod.load_calibration, scattering.POLARISATION_SENSOR = old


def view_means(env_id: str, subtask: str | None, seeds: range, mount=(None, None, None)) -> list[tuple]:
    """Per scene: ({candidate: mmWave dB mean in its mask}, target, stage name, sub-task, placements key)
    with the radar at ``mount`` (position, rotation, polarisation; see :func:`radar_mounted`)."""
    out = []
    with radar_mounted(*mount):
        env = gym.make(env_id) if subtask is None else gym.make(env_id, subtask=subtask)
        u = env.unwrapped
        for s in seeds:
            u.reset(seed=s)
            means, target = candidate_means(u, "mmwave")
            key = tuple((k, tuple(np.round(v.pos, 6))) for k, v in sorted(u.episode.placements.items()))
            out.append((means, target, u.episode.stages[0].name, u.episode.subtask, key))
        env.close()
    return out


def fused_margins(env_id: str, subtask: str | None, seeds: range, mounts: list) -> dict[str, np.ndarray]:
    """The target's margin (``evaluation.target_margin``'s rule for the radar stages: occupied minus the best
    other, or the weakest occupied minus an empty target) per scene: {"map k": with mount k alone, "fused":
    each candidate's dB mean averaged over the mounts} (the same scenes: checked by their placements)."""
    views = [view_means(env_id, subtask, seeds, m) for m in mounts]
    out: dict[str, list] = {}
    for rows in zip(*views):
        if len({r[4] for r in rows}) != 1:
            raise RuntimeError("the radar mounts changed the scene")
        target, stage, sub = rows[0][1], rows[0][2], rows[0][3]
        fused = {c: float(np.mean([r[0][c] for r in rows])) for c in rows[0][0]}
        for name, means in [(f"map {k + 1}", r[0]) for k, r in enumerate(rows)] + [("fused", fused)]:
            others = [v for c, v in means.items() if c != target]
            out.setdefault(name, []).append(min(others) - means[target] if (stage == "open_box" and sub == "empty")
                                            else means[target] - max(others))
    return {k: np.array(v) for k, v in out.items()}


def link_budget_line(config: RadarConfig | None = None) -> str:
    """The radar equation's figures for the reference can at ref_range_m (RadarConfig's datasheet values)."""
    c = config or scene_sensors.scene_radar_config()
    return (f"radar link budget (reference can {REF_RCS_M2:.2f} m^2 at {c.ref_range_m:.2f} m on boresight): "
            f"P_t {c.tx_power_dbm:g} dBm, G {c.antenna_gain_dbi:g} dBi TX and RX, lambda {1e3 * c.wavelength_m:.2f} mm "
            f"-> P_r {c.received_power_dbm:.1f} dBm; NF {c.noise_figure_db:g} dB, f_s {c.sample_rate_hz / 1e6:g} Msps, "
            f"{c.chirp_loops} chirp loops x {c.frames_averaged} frame(s) -> {c.sample_snr_db:.1f} dB per sample, "
            f"SNR {c.snr_db:.1f} dB per channel in the peak range bin ({c.n_samples}-pt Hann DFT), "
            f"{c.snr_db + 10 * np.log10(16):.1f} dB after the 16-channel beamformer")


# The levers of issue 29 (the boxes as built, the polarisation carried), each flag putting one back as the
# previous model had it; --previous-model sets them all.
ISSUE_29_LEVERS = {
    "--dense-board": "every box of the previous fixed 5.0 mm, 2.5 - 0.15j board (upper bound at normal incidence)",
    "--radar-pol-per-bounce": "split each bounce into TE / TM from the radar's own field (the previous polarisation)",
    "--no-flaps": "a flat box floor (no minor flaps over the major ones)",
    "--no-glue-joint": "no glued manufacturer's joint",
    "--no-fold-radii": "box faces flat up to their sharp edges",
    "--no-divergence": "bowed faces reflect with a flat mirror's spreading (no divergence factor)",
}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="muse-bench scene-sensors", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--seed0", type=int, default=0, help="first seed (0-49 are the report seeds)")
    p.add_argument("--gate-top-cut-cm", type=float, default=0.0,
                   help="lower the radar's gated slab top (box top) by this many cm")
    p.add_argument("--paths", action="store_true",
                   help="also the echo of the boxes and items by path kind (direct, single bounce, corner)")
    p.add_argument("--masks", action="store_true",
                   help="also what the map holds in the boxes' masks, one object group at a time (clean maps)")
    p.add_argument("--flat-boxes", action="store_true", help="ideal flat, square boxes (no warp, no lean)")
    p.add_argument("--no-corner-paths", action="store_true", help="single-bounce image paths only")
    p.add_argument("--warp-limit-per-m", type=float, default=None,
                   help="draw each panel's warp up to this curvature (1/m) instead of the TAPPI limit")
    for flag, help_ in ISSUE_29_LEVERS.items():
        p.add_argument(flag, action="store_true", help=help_)
    p.add_argument("--previous-model", action="store_true", help="all of " + " ".join(ISSUE_29_LEVERS))
    p.add_argument("--polarisation", choices=("vertical", "horizontal", "both"), default="vertical",
                   help="what-if: the radar's E field along the array's up (default) or right axis, or both fused")
    p.add_argument("--bandwidth-ghz", type=float, default=None,
                   help="what-if: sweep this many GHz centred in the 57-64 GHz band instead of 58-62 GHz")
    p.add_argument("--second-view", default=None, metavar="AZ,DEP",
                   help="what-if: a second radar mount (azimuth, depression in degrees) fused with the first")
    a = p.parse_args(argv)
    if a.warp_limit_per_m is not None and not 0 <= a.warp_limit_per_m <= 5:
        p.error(f"--warp-limit-per-m must be in [0, 5] 1/m, got {a.warp_limit_per_m:g}")
    if a.previous_model:
        for flag in ISSUE_29_LEVERS:
            setattr(a, flag[2:].replace("-", "_"), True)
    scene_sensors.BOX_SHAPES = not a.flat_boxes  # read when each env's radar model is built
    scene_sensors.CORNER_PATHS = not a.no_corner_paths
    scene_sensors.BOARD_DENSE = a.dense_board
    scene_sensors.BOX_FLAPS, scene_sensors.BOX_GLUE_JOINT = not a.no_flaps, not a.no_glue_joint
    scene_sensors.BOX_FOLD_RADII = not a.no_fold_radii
    scattering.POLARISATION_CARRIED = not a.radar_pol_per_bounce
    scattering.MIRROR_DIVERGENCE = not a.no_divergence
    if a.warp_limit_per_m is not None:
        scene_sensors.WARP_LIMIT_PER_M = a.warp_limit_per_m
    if a.polarisation == "horizontal":
        scattering.POLARISATION_SENSOR = POLARISATIONS["horizontal"]
    if a.bandwidth_ghz is not None:
        if not 0.5 <= a.bandwidth_ghz <= 7.0:
            p.error(f"--bandwidth-ghz must be in [0.5, 7] (the 57-64 GHz band), got {a.bandwidth_ghz:g}")
        scene_sensors.SWEEP_HZ = (60.5e9 - a.bandwidth_ghz * 0.5e9, a.bandwidth_ghz * 1e9)
    mounts = [(None, None)]
    if a.second_view is not None:
        try:
            az, dep = (float(x) for x in a.second_view.split(","))
        except ValueError:
            p.error(f"--second-view must be AZ,DEP in degrees, got {a.second_view!r}")
        if not (-90 <= az <= 90 and 10 <= dep <= 80):
            p.error(f"--second-view azimuth must be in [-90, 90] and depression in [10, 80] deg, got {a.second_view}")
        mounts.append(builder.radar_mount(az, dep, builder.RADAR_RANGE_M))
    pols = ["vertical", "horizontal"] if a.polarisation == "both" else [None]
    maps = [(pos, rot, pol) for pos, rot in mounts for pol in pols]
    if a.seed0 < 0:
        p.error(f"--seed0 must be >= 0, got {a.seed0}")
    print(f"boxes: {'flat and square' if a.flat_boxes else f'warped up to {scene_sensors.WARP_LIMIT_PER_M:.2f} 1/m, walls leaning up to {1e3 * scene_sensors.LEAN_TOP_M:g} mm'}; "
          f"corner paths {'off' if a.no_corner_paths else 'on'}; board {'dense 5.0 mm (previous)' if a.dense_board else 'drawn C-flute'}; "
          f"polarisation {'radar field per bounce (previous)' if a.radar_pol_per_bounce else 'carried'}; "
          f"flaps {'off' if a.no_flaps else 'on'}; glue joint {'off' if a.no_glue_joint else 'on'}; "
          f"fold radii {'off' if a.no_fold_radii else 'on'}; divergence {'off' if a.no_divergence else 'on'}"
          + (f"; what-if: polarisation {a.polarisation}" if a.polarisation != "vertical" else "")
          + (f"; what-if: sweep {scene_sensors.SWEEP_HZ[0] / 1e9:g}-{sum(scene_sensors.SWEEP_HZ) / 1e9:g} GHz"
             if a.bandwidth_ghz is not None else "")
          + (f"; what-if: second view az {a.second_view.replace(',', ' dep ')}, maps fused" if a.second_view else ""))
    if a.seeds < 1:
        p.error(f"--seeds must be >= 1, got {a.seeds}")
    lo, hi = scene_sensors.WORKSPACE_Z_M
    if not 0 <= a.gate_top_cut_cm < 100 * (hi - lo):
        p.error(f"--gate-top-cut-cm must be in [0, {100 * (hi - lo):.0f}) cm, got {a.gate_top_cut_cm:g}")
    if a.gate_top_cut_cm:
        scene_sensors.WORKSPACE_Z_M = (lo, hi - a.gate_top_cut_cm / 100)  # read when the imagers are built
        print(f"radar gate slab: {lo:.3f}-{hi - a.gate_top_cut_cm / 100:.3f} m (top cut {a.gate_top_cut_cm} cm)")
    print(link_budget_line())
    seeds = range(a.seed0, a.seed0 + a.seeds)
    if len(maps) > 1:
        print("fused maps: " + "; ".join(
            f"map {k + 1}: {'second view' if pos is not None else 'the bracket'}, polarisation {pol or a.polarisation}"
            for k, (pos, _, pol) in enumerate(maps)))
        rows = {item: fused_margins("MuseEnvs/RadarThenPick-v0", item, seeds, maps)
                for item in tqdm(ITEMS, desc="fused maps")}
        rows["RadarBoxOpen"] = fused_margins("MuseEnvs/RadarBoxOpen-v0", None, seeds, maps)
        for item, res in rows.items():
            print(f"mmwave margin, {item:12s}: " + " | ".join(
                f"{name} median {np.median(c):5.1f} dB, p10 {np.percentile(c, 10):5.1f} dB, right {(c > 0).sum()}/{len(c)}"
                for name, c in res.items()))
        return
    ranks = {env_id: count_right(env_id, seeds) for env_id in tqdm(MODALITY, desc="ranking")}
    contrasts = {item: box_contrast(item, seeds) for item in tqdm(ITEMS, desc="radar")}
    # The radar chains' first stage (open the occupied box): RadarThenPick per hidden item above; the
    # thermal chain's box holds two cans.
    chain = box_contrast(None, seeds, "MuseEnvs/RadarThenThermal-v0")
    box_open = box_open_contrast(seeds)
    for env_id, n in ranks.items():
        print(f"{env_id:32s} {MODALITY[env_id]:8s} target ranks right on {n}/{a.seeds} seeds")
    for item, c in contrasts.items():
        print(f"mmwave occupied-minus-best-empty box, {item:6s}: median {np.median(c):5.1f} dB, "
              f"p10 {np.percentile(c, 10):5.1f} dB, right box {(c > 0).sum()}/{len(c)}")
    print(f"mmwave RadarBoxOpen margin (occupied minus best empty / weakest occupied minus empty): median "
          f"{np.median(box_open):5.1f} dB, p10 {np.percentile(box_open, 10):5.1f} dB, right {(box_open > 0).sum()}/{len(box_open)}")
    print(f"mmwave occupied-minus-best-empty box, RadarThenThermal (two cans): median {np.median(chain):5.1f} dB, "
          f"p10 {np.percentile(chain, 10):5.1f} dB, right box {(chain > 0).sum()}/{len(chain)}")
    if a.paths:
        for key, row in echo_breakdown(seeds).items():
            print(f"echo re the reference can, {key:12s} (median / p90 over {len(row['all'])}): " + ", ".join(
                f"{kind} {np.median(v):6.1f} / {np.percentile(v, 90):6.1f} dB" for kind, v in row.items()))
    if a.masks:
        for item, row in mask_breakdown(seeds).items():
            print(f"map in the masks, {item:6s} (dB, median / p90 over {len(seeds)}): " + ", ".join(
                f"{q} {np.median(v):6.1f} / {np.percentile(v, 90):6.1f}" for q, v in row.items()))
    print(f"radar echo level re the reference can (seed {a.seed0} scene): " +
          ", ".join(f"{k} {v:.1f} dB" for k, v in echo_levels_db(a.seed0).items()))


if __name__ == "__main__":
    main()
