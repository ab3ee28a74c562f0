"""Beamformer conventions: grid geometry, steering phase, and the sign that keeps the map un-mirrored."""

from __future__ import annotations

import numpy as np
import pytest

from muse_envs.sensors.beamforming import (PixelBeamformer, SensorGrid, SensorPose, beam_powers,
                                           delay_and_sum_power, power_to_db, steering_delta, steering_matrix)

GRID = SensorGrid(48, 36, 70.0, 50.0)
LINE = np.array([[x, y] for y in (-0.0125, 0.0125) for x in np.arange(-3.5, 4) * 0.0125])  # 2 x 8 at 12.5 mm
LAM = 0.025  # lambda / 2 = 12.5 mm spacing


def test_grid_directions_and_project_are_inverses():
    d = GRID.directions().reshape(-1, 3)
    uv = GRID.project(d * 0.7)
    u, v = np.meshgrid(np.arange(GRID.width), np.arange(GRID.height))
    np.testing.assert_allclose(uv, np.column_stack([u.ravel(), v.ravel()]), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)


def test_grid_row0_is_up_col0_is_left_and_edges_match_fov():
    d = GRID.directions()
    assert d[0, 0, 0] < 0 and d[0, 0, 1] > 0  # top-left pixel looks left and up
    assert d[-1, -1, 0] > 0 and d[-1, -1, 1] < 0
    # The left image edge (u = -0.5) sits at exactly -fov_x / 2.
    edge = GRID.project(np.array([[-np.tan(np.radians(35.0)), 0.0, 1.0]]))
    np.testing.assert_allclose(edge[0], [-0.5, GRID.height / 2 - 0.5], atol=1e-9)


def test_angles_reproduce_directions():
    theta, phi = GRID.angles()
    rebuilt = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), np.cos(phi) * np.cos(theta)], axis=-1)
    np.testing.assert_allclose(rebuilt, GRID.directions(), atol=1e-12)


def test_project_behind_sensor_is_nan():
    assert np.isnan(GRID.project(np.array([[0.1, 0.0, -1.0]]))).all()


def test_steering_delta_matches_the_paper_equation_and_shapes():
    theta, phi = np.radians([10.0, -20.0]), np.radians([5.0, 30.0])
    d = steering_delta(LINE, LAM, theta, phi)
    assert d.shape == (2, 16)
    want = 2 * np.pi / LAM * (LINE[:, 0] * np.cos(phi[1]) * np.sin(theta[1]) + LINE[:, 1] * np.sin(phi[1]))
    np.testing.assert_allclose(d[1], want)
    assert steering_delta(LINE, np.array([LAM, 2 * LAM]), theta, phi).shape == (2, 2, 16)


def _plane_wave(theta_deg: float, phi_deg: float, sign: float = 1.0) -> np.ndarray:
    """(1, K) element phases exp(sign * j Delta) of a far source, the measured-phase convention."""
    return np.exp(sign * 1j * steering_delta(LINE, LAM, np.radians(theta_deg), np.radians(phi_deg)))[None]


def _peak_uv(power: np.ndarray) -> tuple[int, int]:
    v, u = np.unravel_index(np.argmax(power), power.shape)
    return int(u), int(v)


@pytest.mark.parametrize("theta, phi", [(20.0, 0.0), (-15.0, 0.0), (0.0, 15.0), (12.0, -12.0)])
def test_source_peaks_at_its_own_pixel(theta, phi):
    p = delay_and_sum_power(_plane_wave(theta, phi), LINE, np.array([LAM]), GRID)
    u, v = _peak_uv(p)
    d = np.array([np.cos(np.radians(phi)) * np.sin(np.radians(theta)), np.sin(np.radians(phi)),
                  np.cos(np.radians(phi)) * np.cos(np.radians(theta))])
    want = GRID.project(d[None])[0]
    assert abs(u - want[0]) <= 1 and abs(v - want[1]) <= 1.5  # 2 rows: coarse but centred
    assert p.max() == pytest.approx(1.0, rel=0.05)  # 1/K normalisation: unit elements -> unit power


def test_right_source_peaks_right_up_source_peaks_up_and_wrong_sign_mirrors():
    u, _ = _peak_uv(delay_and_sum_power(_plane_wave(20.0, 0.0), LINE, np.array([LAM]), GRID))
    assert u > GRID.width / 2
    _, v = _peak_uv(delay_and_sum_power(_plane_wave(0.0, 20.0), LINE, np.array([LAM]), GRID))
    assert v < GRID.height / 2
    u_bad, _ = _peak_uv(delay_and_sum_power(_plane_wave(20.0, 0.0, sign=-1.0), LINE, np.array([LAM]), GRID))
    assert u_bad < GRID.width / 2  # the pitfall the spec warns about: a flipped sign mirrors the map


def test_band_weights_sum_bins_by_power():
    z = np.concatenate([_plane_wave(10, 0), 2 * _plane_wave(10, 0)])
    lam = np.array([LAM, LAM])
    per_bin = beam_powers(z, LINE, lam, GRID)
    total = delay_and_sum_power(z, LINE, lam, GRID, band_weights=np.array([1.0, 0.5]))
    np.testing.assert_allclose(total.ravel(), per_bin[0] + 0.5 * per_bin[1], rtol=1e-5)
    with pytest.raises(ValueError, match="band_weights"):
        delay_and_sum_power(z, LINE, lam, GRID, band_weights=np.ones(3))


def test_pixel_beamformer_gives_the_full_map_at_its_pixels():
    """PixelBeamformer.powers / weighted_powers (the compiled band sum) at a pixel subset equal the full
    map's values there: per bin, and band-weighted over several wavelengths; bad shapes are refused."""
    rng = np.random.default_rng(4)
    lam = np.array([LAM, 0.8 * LAM, 0.6 * LAM])
    z = (_plane_wave(10, -5)[0] * np.array([[1.0], [0.5], [2.0]])
         + 0.2 * (rng.normal(size=(3, len(LINE))) + 1j * rng.normal(size=(3, len(LINE))))).astype(np.complex64)
    pix = rng.choice(GRID.width * GRID.height, 300, replace=False)
    bf = PixelBeamformer(LINE, lam, GRID, pix)
    full = beam_powers(z, LINE, lam, GRID)  # (3, HW)
    np.testing.assert_allclose(bf.powers(z), full[:, pix], rtol=1e-5, atol=1e-6 * full.max())
    w = np.array([1.0, 0.5, 0.25], dtype=np.float32)
    want = delay_and_sum_power(z, LINE, lam, GRID, band_weights=w).ravel()[pix]
    np.testing.assert_allclose(bf.weighted_powers(z, w), want, rtol=1e-5, atol=1e-6 * want.max())
    assert want.max() > 10 * np.median(want)  # a real peak, not a flat map
    with pytest.raises(ValueError, match="weights"):
        bf.weighted_powers(z, w[:2])
    with pytest.raises(ValueError, match="z must have shape"):
        bf.weighted_powers(z[:2], w[:2])


def test_steering_matrix_is_cached_and_shared_for_one_wavelength():
    a = steering_matrix(LINE, np.full(5, LAM), GRID)
    assert a.shape == (1, GRID.width * GRID.height, 16)
    assert steering_matrix(LINE, np.full(5, LAM), GRID) is a
    assert steering_matrix(LINE, np.array([LAM, 2 * LAM]), GRID).shape[0] == 2


def test_power_to_db_floor():
    np.testing.assert_allclose(power_to_db(np.array([1.0, 100.0, 0.0])), [0.0, 20.0, -120.0])
    assert power_to_db(np.ones(2)).dtype == np.float32


def test_pose_look_at_frame_and_round_trip():
    pose = SensorPose.look_at(np.array([0.0, -0.3, 0.5]), np.zeros(3))
    right, up, fwd = pose.rotation.T
    np.testing.assert_allclose(right, [1, 0, 0], atol=1e-12)  # looking along +y, right is +x
    assert up[2] > 0 and fwd[1] > 0
    pts = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_allclose(pose.to_world(pose.to_sensor(pts)), pts, atol=1e-12)
    np.testing.assert_allclose(pose.to_sensor(np.zeros((1, 3)))[0], [0, 0, np.hypot(0.3, 0.5)], atol=1e-12)


def test_pose_rejects_a_mirrored_frame():
    with pytest.raises(ValueError, match="det"):
        SensorPose(np.zeros(3), np.eye(3))  # (x, y, z) as (right, up, forward) is mirrored
    with pytest.raises(ValueError, match="shape"):
        SensorPose(np.zeros(2), -np.eye(3))


def test_grid_validation_names_the_value():
    with pytest.raises(ValueError, match="fov_x_deg.*180"):
        SensorGrid(4, 4, 180.0, 10.0)
    with pytest.raises(ValueError, match="width.*0"):
        SensorGrid(0, 4, 10.0, 10.0)
