"""The radar's RGB-grid map: back-projection into the workspace volume through the calibrated pose."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import muse_envs  # noqa: F401
from muse_envs.sensors.beamforming import beam_powers
from muse_envs.sensors.calibration import load_calibration, scene_rig
from muse_envs.sensors.radar import MmWaveRadar, Scatterers
from muse_envs.sensors.scene_sensors import WORKSPACE_Z_M, BackProjectionImager, scene_radar_config


@pytest.fixture(scope="module")
def setup():
    rig = scene_rig()
    radar = MmWaveRadar(scene_radar_config())
    imager = BackProjectionImager(radar, load_calibration("mmwave").sensor_pose(), rig.rgb_pose, rig.rgb_grid((64, 64)))
    return rig, radar, imager


@pytest.fixture(scope="module")
def imager32():
    rig = scene_rig()
    radar = MmWaveRadar(scene_radar_config())
    return BackProjectionImager(radar, load_calibration("mmwave").sensor_pose(), rig.rgb_pose, rig.rgb_grid((32, 32)))


def _reference_map(radar, pose, rig, profiles, size):
    """The same back-projection, written out: every gated bin beamformed on the whole grid, every RGB
    pixel's ray sampled at the ends of its stretch inside the slab and wherever its radar range crosses a
    bin centre (found by bisection here), the max over its samples of the range-compensated power
    interpolated between bins."""
    grid = radar.config.grid
    pw = beam_powers(profiles, radar.virtual_xy, np.full(len(profiles), radar.config.wavelength_m), grid)
    rgb = rig.rgb_grid(size)
    d = rgb.directions().reshape(-1, 3) @ rig.rgb_pose.rotation.T
    o = rig.rgb_pose.origin
    res = radar.config.range_resolution_m
    out = np.zeros(len(d))
    z_lo, z_hi = WORKSPACE_Z_M
    for q in range(len(d)):
        t_a, t_b = sorted(((z_hi - o[2]) / d[q, 2], (z_lo - o[2]) / d[q, 2]))
        t_a = max(t_a, 0.0)

        def rng_at(t):
            return np.linalg.norm(o + t * d[q] - pose.origin)
        ts = [t_a, t_b]
        grid_t = np.linspace(t_a, t_b, 201)
        rr = np.array([rng_at(t) for t in grid_t])
        for rb in radar.bin_ranges_m:
            for i in np.flatnonzero(np.diff(np.sign(rr - rb)) != 0):
                lo, hi = grid_t[i], grid_t[i + 1]
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if (rng_at(mid) - rb) * (rr[i] - rb) > 0 else (lo, mid)
                ts.append(0.5 * (lo + hi))
        for t in ts:
            loc = pose.to_sensor((o + t * d[q])[None])
            u, v = np.rint(grid.project(loc)[0])
            r = np.linalg.norm(loc)
            fb = round(r / res - radar.range_bins[0], 9)
            if not (0 <= u < grid.width and 0 <= v < grid.height and 0 <= fb <= len(radar.range_bins) - 1):
                continue
            b = min(int(fb), len(radar.range_bins) - 2)
            pix = int(v) * grid.width + int(u)
            val = (r / radar.config.ref_range_m) ** 4 * ((1 - (fb - b)) * pw[b, pix] + (fb - b) * pw[b + 1, pix])
            out[q] = max(out[q], val)
    return 10 * np.log10(np.maximum(out, 1e-12)).reshape(size)


def test_back_projection_equals_its_written_out_form(setup, imager32):
    rig, radar, _ = setup
    imager = imager32
    rng = np.random.default_rng(4)
    pts = np.column_stack([rng.uniform(-0.25, 0.25, 30), rng.uniform(0.05, 0.3, 30), rng.uniform(0, 0.14, 30)])
    sc = Scatterers(pts, np.zeros_like(pts), rng.normal(size=30) * np.exp(2j * np.pi * rng.random(30)), 0.0)
    pose = load_calibration("mmwave").sensor_pose()
    prof = radar.range_profiles(sc, rig.radar_pose, rng)
    got = imager.heatmap_db(prof)
    want = _reference_map(radar, pose, rig, prof, (32, 32))
    np.testing.assert_allclose(got, want, atol=2e-3)


@pytest.mark.parametrize("z", [0.0, 0.07, 0.14])
def test_a_point_echo_peaks_on_its_own_rgb_pixel_at_any_height_in_the_band(setup, z):
    """Depth-aware alignment: a point reflector anywhere in the box band lights its own RGB pixel at the
    map's maximum, within the Hann range response's scalloping between bins (1.42 dB at half a bin: the
    samples read the power linearly between bins). The blob round it is wide (~300 of 4096 px within 3 dB:
    14 deg in azimuth, a 2-row array's ~60 deg in elevation; only range cuts it along an RGB ray), so this
    is what alignment can mean for it; the homography, exact at z = 7 cm only, puts the peak of the warped
    native map 4-8 px (at 64 px) off for points at z = 0 or 14 cm."""
    rig, radar, imager = setup
    rng = np.random.default_rng(5)
    for xy in ([0.12, 0.22], [-0.17, 0.06], [0.0, 0.27]):
        p = np.array([*xy, z])
        prof = radar.range_profiles(Scatterers(p[None], np.zeros((1, 3)), np.array([1.0]), 0.0), rig.radar_pose, rng)
        m = imager.heatmap_db(prof)
        u, v = np.rint(rig.project_rgb(p[None], (64, 64))[0]).astype(int)
        assert m[v, u] >= m.max() - 1.45, (xy, z, m[v, u], m.max())
        assert m.max() == pytest.approx(0.0, abs=1.5)  # range-compensated: a unit echo reads 0 dB re the can


def test_env_read_is_the_back_projection_of_its_frame():
    env = gym.make("MuseEnvs/RadarBoxOpen-v0", sensors="mmwave", image_size=(64, 64))
    u = env.unwrapped
    u.reset(seed=0)
    tools = u.tools
    tools.read("mmwave")
    rng = tools._rngs["mmwave"]
    state = rng.bit_generator.state
    frame = tools._radar_frame()
    rng.bit_generator.state = state
    tools._cache.clear()
    got = tools.read("mmwave")
    want = tools._radar_rgb_imager.heatmap_db(frame)
    np.testing.assert_array_equal(got, want)
    assert got.shape == (64, 64)
    env.close()
