"""Sensor physics in the real scenes: the target stands out in its modality's heatmap, measured the way a
policy sees it (the mean of the RGB-grid heatmap inside each candidate's SimSegmenter mask).

Thresholds are what the physics gives (measured over 50 seeds; the figures are in the comments), not
tuned material properties: thermal and acoustic rank the target right on every seed; the radar, with
physical-optics scattering from smooth surfaces, is at chance (see the radar comments below). The
10-seed versions run by default, the 50-seed sweeps with ``-m slow``.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from muse_envs.perception import SimSegmenter
from muse_envs.sensors.evaluation import MODALITY, box_contrast, count_right
from muse_envs.sensors.acoustic import insertion_loss_db
from muse_envs.sensors.radar import MmWaveRadar
from muse_envs.sensors.scene_sensors import (RadarSceneModel, acoustic_sources, covering_layers, mic_pose,
                                             scene_radar_config)

# Measured over seeds 0-49 (python -m benchmarks.studies.scene_sensors): thermal 50/50, acoustic 50/50, radar 28/50
# (seeds 0-9: radar 7/10) with the radar on its diagonal bracket (scene/builder.py), the radar equation's
# noise, the back-projected map (scene_sensors.BackProjectionImager), boxes as built (each its own drawn
# C-flute board, warped panels, leaning walls, flaps, glue joint, fold radii: sensors.boxes), the field's
# polarisation carried through every bounce and the boxes' inner-corner multi-bounce paths; the previous
# model (--previous-model: the dense 5.0 mm board, the radar's field at each bounce, ideal corners) 32/50
# (seeds 0-9: 5/10); before (co-mounted, 30 dB SNR, homography warp) 25/50, chance. What limits it now: the
# tape roll and the shovel (see the contrast figures below), not the empty boxes' corners, which the
# measured board and the carried polarisation brought 8 dB down. The radar floors sit a margin under what
# it reaches.
REQUIRED_50 = {"MuseEnvs/ThermalPickPlace-v0": 50, "MuseEnvs/AcousticSearch-v0": 50, "MuseEnvs/RadarBoxOpen-v0": 25}
REQUIRED_10 = {"MuseEnvs/ThermalPickPlace-v0": 10, "MuseEnvs/AcousticSearch-v0": 10, "MuseEnvs/RadarBoxOpen-v0": 5}


@pytest.mark.parametrize("env_id", list(MODALITY))
def test_target_ranks_right_10_seeds(env_id):
    assert count_right(env_id, range(10)) >= REQUIRED_10[env_id]


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(MODALITY))
def test_target_ranks_right_50_seeds(env_id):
    assert count_right(env_id, range(50)) >= REQUIRED_50[env_id]


# ------------------------------------------------------------------------------------------ acoustic
def _ringing_setup(seed: int = 0):
    env = gym.make("MuseEnvs/AcousticSearch-v0")
    u = env.unwrapped
    u.reset(seed=seed)
    src = u.episode.hidden.sound_sources[0].instance
    cover = next(c for c, p in u.episode.hidden.covering_over.items() if p == src)
    return env, u, src, cover


def _lift_away(u, instance: str, dz: float = 0.4) -> None:
    """Move an instance's free body straight up (out of the way) and recompute positions."""
    a = u._free_qpos[instance]
    u.data.qpos[a + 2] += dz
    # With island sleeping on, a forward pass skips sleeping bodies: compute this one with it off.
    flags = u.model.opt.enableflags
    u.model.opt.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    mujoco.mj_forward(u.model, u.data)
    u.model.opt.enableflags = flags


def test_covering_counts_layers_until_lifted():
    env, u, src, cover = _ringing_setup()
    (s,) = acoustic_sources(u)
    assert s.covering_layers == 2, "the folded centre of a towel / clothes is two layers"
    _lift_away(u, cover)
    (s,) = acoustic_sources(u)
    assert s.covering_layers == 0
    env.close()


def test_lifting_the_covering_raises_the_level_by_its_insertion_loss():
    """The level at the phone's pixel rises by the band-weighted insertion loss of the two layers."""
    env, u, src, cover = _ringing_setup()
    tools = u.tools
    seg = SimSegmenter(u)
    mask = seg.mask_of([cover])  # the same pixels before and after (the covering's place in the image)
    covered = tools.read("acoustic")[mask].mean()
    _lift_away(u, cover)
    tools._cache.clear()  # same env step, new state: force a fresh read
    bare = tools.read("acoustic")[mask].mean()
    mic = tools._mic
    (s,) = acoustic_sources(u)
    p2 = mic.band_weights * s.ringtone.bin_pressure_1m(mic.band_hz, mic.config.bin_width_hz) ** 2
    expected = -10 * np.log10((p2 * 10 ** (-insertion_loss_db(mic.band_hz, 2) / 10)).sum() / p2.sum())
    # Measured (seeds 0-4): an 11.51-11.52 dB rise for 11.54 dB expected (two layers, band-weighted).
    assert bare - covered == pytest.approx(expected, abs=0.5)
    env.close()


def test_covering_layers_geometry():
    env, u, src, cover = _ringing_setup()
    pos = u.data.geom_xpos[u.scene.instance_geoms[src][0]]
    assert covering_layers(u, pos + np.array([0.0, 0.0, 0.5])) == 0, "nothing lies above a point 0.5 m up"
    assert covering_layers(u, pos + np.array([1.0, 0.0, 0.0])) == 0, "nothing covers a point off the table"
    env.close()


def test_ringtone_clock_and_pose():
    env, u, src, _ = _ringing_setup()
    (s,) = acoustic_sources(u)
    hs = u.episode.hidden.sound_sources[0]
    assert s.ringtone.period_s == hs.period_s and s.ringtone.level_db_spl_1m == hs.level_db
    assert np.allclose(mic_pose().rotation.T @ mic_pose().rotation, np.eye(3))
    for _ in range(3):
        u.step(np.zeros(18))
    assert u.tools.time_s == pytest.approx(3 * u.cfg.control_dt)
    env.close()


# ------------------------------------------------------------------------------------------ radar
def test_background_residual_is_exact():
    """residual_profile (cached groups, changed table cells only) == full scene minus the empty table."""
    env = gym.make("MuseEnvs/RadarBoxOpen-v0")
    u = env.unwrapped
    u.reset(seed=3)
    radar = MmWaveRadar(scene_radar_config())
    rm = RadarSceneModel(u, radar.config)
    rm.reset()
    full = radar.range_profiles(rm.scatterers(), rm.pose, None, noise=False)
    empty = radar.range_profiles(rm.table_scatterers(), rm.pose, None, noise=False)
    # Also after the hand moved (the caches and the table's incremental updates must notice): forward and
    # down over the boxes, then back, so cells enter and leave its shadow.
    moves = [np.r_[0.5, 0.8, -0.8, np.zeros(15)]] * 3 + [np.r_[0.0, 1.0, -1.0, np.zeros(15)]] * 4 \
        + [np.r_[-1.0, -1.0, 0.5, np.zeros(15)]] * 4
    for step, a in enumerate([None] + moves):
        if a is not None:
            u.step(a)
            full = radar.range_profiles(rm.scatterers(), rm.pose, None, noise=False)
        got = rm.residual_profile(radar)
        want = full - empty
        assert np.abs(got - want).max() <= 1e-4 * np.abs(want).max(), step
    env.close()


def _group_scatterers_in_full(rm, members, occluders, frame):
    """The echoing facets of a group the long way (every facet placed, front ones masked, their losses
    tested, every front facet's PO integral computed, the hidden ones dropped last): what
    RadarSceneModel._group_scatterers computed before kernels.lit_facets, without its image paths (visibility
    and losses from the flat slabs, echoes from the box panels' real shapes)."""
    from muse_envs.sensors.kernels import place_samples

    d = rm.env.data
    local, local_n, local_t, du, dv, curv, phase, rows = rm._stacked_samples(members)
    g = rm._geoms[members]
    points, normals, tangents, front = place_samples(local, local_n, local_t, rows, d.geom_xpos[g], d.geom_xmat[g],
                                                     rm.pose.origin)
    points, normals, tangents = points[front], normals[front], tangents[front]
    loss = rm._losses(points, occluders, frame)
    # Echoes from the box panels' real shapes (sensors.boxes: warp, lean, flaps, glue tab, fold radii),
    # placed the same way, with the scene's surfaces (each box's own board).
    bp, bn, bt, bc, bu, bv = rm._stacked_bent(members)
    real = place_samples(bp, bn, bt, rows, d.geom_xpos[g], d.geom_xmat[g], rm.pose.origin)
    points, normals, tangents = real[0][front], real[1][front], real[2][front]
    sel = members[rows[front]]
    amp = rm.scattering.monostatic(points, normals, tangents, bu[front], bv[front], rm._mat[rm._geoms[sel]],
                                   phase[front], rm.pose.origin, rm._pol, bc[front])
    lit = np.isfinite(loss)
    return points[lit], amp[lit], loss[lit]


def test_lit_facets_equal_the_full_computation():
    """Only facets that face the radar and lie behind no opaque item get a PO integral (kernels.lit_facets);
    every group's direct echoes are bit for bit those of placing, testing and integrating every facet,
    with the hand in view and items hidden behind others (the can inside a box)."""
    env = gym.make("MuseEnvs/RadarBoxOpen-v0", subtask="occupied")
    u = env.unwrapped
    u.reset(seed=1)
    rm = RadarSceneModel(u, scene_radar_config())
    rm.reset()
    hidden = 0
    for a in [None] + [np.r_[0.0, 1.0, -1.0, np.zeros(15)]] * 4 + [np.r_[0.5, 0.3, -0.6, np.zeros(3), np.ones(12) * 0.5]] * 3:
        if a is not None:
            u.step(a)
        frame = rm._frame()
        near = rm._near(frame)
        for gi, members in enumerate(rm._groups):
            occ = np.flatnonzero(near[gi])
            got = rm._group_scatterers(members, occ, frame)
            pts, amp, loss = _group_scatterers_in_full(rm, members, occ, frame)
            n = len(pts)
            assert np.array_equal(got.positions[:n], pts) and np.array_equal(got.amplitude[:n], amp)
            assert np.array_equal(got.two_way_loss_db[:n], loss)
            assert got.rx_positions is None or np.array_equal(got.rx_positions[:n], pts)
            hidden += int(rm._stacked_samples(members)[0].shape[0]) - n
    assert hidden > 0
    env.close()


def test_opaque_items_hide_and_walls_attenuate():
    env = gym.make("MuseEnvs/RadarBoxOpen-v0", subtask="occupied")
    u = env.unwrapped
    u.reset(seed=0)
    rm = RadarSceneModel(u, scene_radar_config())
    rm.reset()
    box = next(b for b, items in u.episode.hidden.box_contents.items() if items)
    item = u.episode.hidden.box_contents[box][0]
    centres = np.array([u.data.geom_xpos[g] for g in u.scene.instance_geoms[item]])
    losses = rm._losses(centres)
    # Behind the closed lid or front wall: the box's own board's transmission at the ray's incidence (the
    # drawn C-flute boards lose 0.4-1.1 dB one way at normal incidence, this one 0.5 dB and 1.1 dB at the
    # lid's ~46 deg), so at least twice the thinnest board's 0.38 dB round trip.
    assert np.all(losses >= 0.7) and np.isfinite(losses).all(), losses
    # A point just behind the item along the radar's ray is hidden by it (metal / water / wood: opaque).
    c = u.data.xpos[u.scene.instance_body[item]] + np.array([0.0, 0.0, 0.02])
    ray = (c - rm.pose.origin) / np.linalg.norm(c - rm.pose.origin)
    assert np.isinf(rm._losses((c + 0.08 * ray)[None]))[0]
    env.close()


# Occupied box minus the best empty one (dB) in RadarThenPick scenes (one occupied box of 2-3), as median /
# 10th percentile / right box (python -m benchmarks.studies.scene_sensors), range-compensated map gated to the box
# volume (scene_sensors.WORKSPACE_Z_M), physical-optics + Beckmann facets with item-floor / item-wall /
# box-table image paths (sensors.scattering), each facet integrated to second order (curvature, spherical
# wavefront). The ray tracer beside it (python -m benchmarks.studies.radar_reference, 20 scenes per item, clean
# maps) agrees: the occupied box is the loudest on 4-5 of 20 there (4-7 for the fast model).
#   now (boxes as built: drawn C-flute boards, flaps, glue joint, fold radii; the field's polarisation
#   carried through every bounce; bowed faces' divergence), seeds 0-49: can 7.4 / 2.2 / 49 of 50, shovel
#   -0.1 / -4.1 / 24, tape roll -3.8 / -10.3 / 21; seeds 0-9: can 7.4 / 10 of 10, shovel 2.5 / 5, tape roll
#   -0.4 / 5 (RadarThenThermal's two cans: 8.5 / 4.5 / 50 of 50). The empty boxes' corners dropped (their
#   echo -44.4 dB median, -39.2 at p90, from -36.2 / -25.3), and so did the dielectric tape roll's dihedral
#   with the floor (-48.4 from -41.2): the radar's vertical field is TM on the floor and the roll's side,
#   near both Brewster angles at the diagonal view.
#   before that (real boxes and their inner-corner paths, the 5.0 mm dense board, the radar's own field at
#   each bounce), seeds 0-49: can 3.4 / -3.0 / 38 of 50, shovel 0.1 / -3.7 / 26, tape roll 0.9 / -4.4 / 29;
#   seeds 0-9: can 4.8 / 8 of 10, shovel 0.5 / 6, tape roll 1.4 / 6 (RadarThenThermal: 6.2 / 0.2 / 45).
#   Ideal flat, square boxes with single bounces only (--flat-boxes --no-corner-paths): can 8.8 / 1.3 / 45,
#   shovel 1.3 / -6.2 / 29, tape roll 1.8 / -6.6 / 27. The inner corners cost the can 5 dB of median.
#   before that (diagonal bracket, radar-equation noise, back-projection, image paths taking the direct
#   ray's loss), seeds 0-49: can 8.8 / 2.1 / 46 of 50, shovel 0.9 / -5.9 / 27, tape roll 1.9 / -6.7 / 27.
#   before (co-mounted rig, 30 dB SNR, homography), seeds 0-49: can -0.1 / -6.0 / 25 of 50, shovel -1.5 /
#   -7.3 / 21, tape roll -1.0 / -6.9 / 18; seeds 0-9: can -3.6 / 3 of 10, shovel -3.0 / 3, tape roll -4.4 / 1
# (flat facets gave can -0.3 / -6.1 / 24, shovel -1.5 / -7.3 / 20, tape -1.0 / -6.7 / 19 over 50 seeds)
# (the diffuse area x reflectivity rule this replaced gave can 4.8 / 1.2 / 47, shovel 1.4 / -2.0 / 35,
# tape 0.4 / -1.7 / 26 over 50 seeds). At 5 mm wavelength cardboard, the can and the table are mirrors; seen
# along a box's face normal what a closed box returns is its edges, corners and its front wall's dihedral
# with the table, which depend on its yaw and place by tens of dB; from the diagonal those are off their
# specular directions and the can (its corner with the box floor) stands above them, but the tape roll and
# the shovel (-35 to -40 dB re the can) do not always stand above the empty boxes' remaining structure
# and the hand's back-projected echo. Floors: a margin under the measured medians.
CONTRAST_10 = {"can": 6.0, "shovel": 1.0, "tape": -2.0}  # median floor dB
CONTRAST_50 = {"can": 6.0, "shovel": -1.5, "tape": -5.0}


@pytest.mark.parametrize("item", list(CONTRAST_10))
def test_occupied_box_contrast_10_seeds(item):
    c = box_contrast(item, range(10))
    assert np.median(c) >= CONTRAST_10[item], (np.median(c), (c > 0).sum())


@pytest.mark.slow
@pytest.mark.parametrize("item", list(CONTRAST_50))
def test_occupied_box_contrast_50_seeds(item):
    c = box_contrast(item, range(50))
    assert np.median(c) >= CONTRAST_50[item], (np.median(c), (c > 0).sum())


def test_cache_bookkeeping_kernels_equal_their_array_forms():
    """The radar's per-read bookkeeping kernels give the booleans of the broadcast array expressions they
    replaced: the (G, M) @ (M, M) occluder overlap product, the (T, M) tile overlaps and the cache hits."""
    from muse_envs.sensors.kernels import group_cache_hits, occluder_overlaps, tile_overlaps

    rng = np.random.default_rng(0)
    for _ in range(20):
        m, n_g, n_t = int(rng.integers(1, 30)), int(rng.integers(1, 8)), int(rng.integers(1, 40))
        lo = rng.uniform(-1, 1, (m, 3))
        rects = np.column_stack([lo[:, 0], lo[:, 0] + rng.uniform(0, 0.6, m), lo[:, 1], lo[:, 1] + rng.uniform(0, 0.6, m),
                                 lo[:, 2], lo[:, 2] + rng.uniform(0, 0.5, m)])
        member = rng.random((n_g, m)) < 0.2
        overlap = ((rects[:, None, 0] <= rects[None, :, 1]) & (rects[None, :, 0] <= rects[:, None, 1])
                   & (rects[:, None, 2] <= rects[None, :, 3]) & (rects[None, :, 2] <= rects[:, None, 3])
                   & (rects[None, :, 4] < rects[:, None, 5]))
        assert np.array_equal(occluder_overlaps(member, rects), member @ overlap)
        tl = rng.uniform(-1, 1, (n_t, 3))
        tr = np.column_stack([tl[:, 0], tl[:, 0] + 0.3, tl[:, 1], tl[:, 1] + 0.3, tl[:, 2] + 0.4])
        want = ((rects[None, :, 0] <= tr[:, None, 1]) & (tr[:, None, 0] <= rects[None, :, 1])
                & (rects[None, :, 2] <= tr[:, None, 3]) & (tr[:, None, 2] <= rects[None, :, 3])
                & (rects[None, :, 4] < tr[:, None, 4]))
        assert np.array_equal(tile_overlaps(tr, rects), want)
        key, cached_key = rng.random((n_g, m)) < 0.5, rng.random((n_g, m)) < 0.5
        cached_key[: n_g // 2] = key[: n_g // 2]
        poses = rng.normal(size=(m, 12))
        cached = poses[None] + rng.choice([0.0, 2e-6, 2e-5], size=(n_g, m, 12), p=[0.9, 0.05, 0.05])
        valid = rng.random(n_g) < 0.8
        moved = np.abs(poses[None, :, :] - cached).max(axis=2) > 1e-5
        want = valid & (key == cached_key).all(axis=1) & ~(key & moved).any(axis=1)
        assert np.array_equal(group_cache_hits(valid, cached_key, key, cached, poses, 1e-5), want)
