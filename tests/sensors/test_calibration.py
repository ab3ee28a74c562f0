"""Sensor -> RGB homographies: DLT, stored calibrations, file validation, warping."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from muse_envs.sensors.acoustic import AcousticSource, MicArrayConfig, MicrophoneArray
from muse_envs.sensors.calibration import (
    RADAR_MARKER_Z_M,
    SENSORS,
    Calibration,
    CalibrationError,
    apply_homography,
    dlt_homography,
    fit_rigid_pose,
    load_calibration,
    lobe_peak,
    reprojection_error,
    scene_rig,
    thermal_calibration_model,
    warm_blob_centroid,
    warp_to_rgb,
)
from muse_envs.sensors.radar import MmWaveRadar, RadarConfig, Scatterers
from muse_envs.sensors.thermal import ThermalCamera, ThermalConfig

HELD_OUT = np.array([[0.12, 0.22, 0.0], [-0.17, 0.06, 0.0], [0.0, 0.27, 0.0]])  # not calibration markers


@pytest.fixture(scope="module")
def rig():
    return scene_rig()


def _random_homography(rng: np.random.Generator) -> np.ndarray:
    h = np.eye(3) + rng.normal(0, 0.1, (3, 3))
    h[2, :2] = rng.normal(0, 1e-3, 2)
    h[:2, 2] = rng.uniform(-20, 20, 2)
    return h / h[2, 2]


# --- DLT --------------------------------------------------------------------------------------------

def test_dlt_recovers_exact_homography():
    rng = np.random.default_rng(0)
    for _ in range(5):
        h = _random_homography(rng)
        src = rng.uniform(0, 128, (12, 2))
        dst = apply_homography(h, src)
        est = dlt_homography(src, dst)
        assert np.allclose(est, h, atol=1e-8, rtol=1e-7)
        assert reprojection_error(est, src, dst) < 1e-8


def test_dlt_with_noise_stays_subpixel():
    rng = np.random.default_rng(1)
    h = _random_homography(rng)
    src = rng.uniform(0, 256, (16, 2))
    dst_true = apply_homography(h, src)
    dst = dst_true + rng.normal(0, 0.2, dst_true.shape)
    est = dlt_homography(src, dst)
    assert reprojection_error(est, src, dst) < 0.5
    assert reprojection_error(est, src, dst_true) < 0.5


@pytest.mark.parametrize("src", [np.zeros((3, 2)) + np.arange(3)[:, None],  # too few
                                 np.c_[np.arange(6.0), 2 * np.arange(6.0)],  # collinear
                                 np.ones((5, 2)),  # coincident
                                 np.array([[0, 0], [1, 0], [0, 1], [np.nan, 1.0]])])
def test_dlt_refuses_degenerate_input(src):
    with pytest.raises(ValueError):
        dlt_homography(src, src + 1.0)


# --- stored calibrations ---------------------------------------------------------------------------

@pytest.mark.parametrize("sensor", SENSORS)
def test_stored_calibration_loads_and_is_subpixel(sensor):
    c = load_calibration(sensor)
    assert c.sensor == sensor and c.n_points >= 8 and c.rgb_size == (128, 128)
    grids = {"thermal": ThermalConfig().grid, "acoustic": MicArrayConfig().grid, "mmwave": RadarConfig().grid}
    assert c.sensor_size == (grids[sensor].height, grids[sensor].width)  # what the renderers produce
    assert c.reprojection_error_px < 1.0  # the requirement
    assert reprojection_error(c.H, c.sensor_points, c.rgb_points) == pytest.approx(c.reprojection_error_px)
    xy = c.world_points[:, :2]
    assert xy[:, 0].min() <= -0.2 and xy[:, 0].max() >= 0.2 and xy[:, 1].min() <= 0.0 and xy[:, 1].max() >= 0.3


def test_held_out_marker_maps_within_a_pixel_for_array_sensors(rig):
    """A marker that was not a control point: its sensor-pixel peak maps through H onto its RGB pixel."""
    rng = np.random.default_rng(7)
    mic, radar = MicrophoneArray(), MmWaveRadar(RadarConfig(range_gate_m=(0.3, 1.3)))
    ca, cr = load_calibration("acoustic"), load_calibration("mmwave")
    for p in HELD_OUT:
        rgb = rig.project_rgb(p[None])[0]
        ua = lobe_peak(mic.read([AcousticSource(p)], rig.mic_pose, 1.0, rng), mic.config.grid, 2)
        assert np.linalg.norm(apply_homography(ca.H, ua[None])[0] - rgb) < 1.0
        # The radar's homography is that of its markers' plane, RADAR_MARKER_Z_M above the table (its own
        # bracket is far from the RGB camera: a homography holds for one plane only).
        q = p + np.array([0.0, 0.0, RADAR_MARKER_Z_M])
        refl = Scatterers(q[None], np.zeros((1, 3)), np.array([10.0]), 0.0)
        ur = lobe_peak(radar.read(refl, rig.radar_pose, rng), radar.config.grid, 1)
        assert np.linalg.norm(apply_homography(cr.H, ur[None])[0] - rig.project_rgb(q[None])[0]) < 1.0


def test_radar_pose_is_calibrated_from_its_markers(rig):
    """The stored radar pose (lobe direction x range of each marker, rigid fit) is the radar's true pose
    within 1 mm and 0.05 deg, and the rigid fit recovers an exact left-handed sensor frame."""
    cal = load_calibration("mmwave")
    est = cal.sensor_pose()
    assert cal.pose_error_m < 1e-3
    assert np.linalg.norm(est.origin - rig.radar_pose.origin) < 1e-3
    cos = (np.trace(est.rotation.T @ rig.radar_pose.rotation) - 1) / 2
    assert np.degrees(np.arccos(min(1.0, cos))) < 0.05
    w = np.random.default_rng(3).uniform(-0.3, 0.3, (12, 3))
    pose, err = fit_rigid_pose(rig.radar_pose.to_sensor(w), w)
    assert err < 1e-12 and np.allclose(pose[:, :3], rig.radar_pose.rotation) and np.allclose(pose[:, 3], rig.radar_pose.origin)


def test_warp_to_rgb_puts_a_thermal_marker_on_its_rgb_pixel(rig):
    model = thermal_calibration_model(rig)
    data = mujoco.MjData(model)
    cam = ThermalCamera(model)
    calib = load_calibration("thermal")
    disc = model.geom("marker_disc").id
    temps, emis = np.full(model.ngeom, 22.0), np.full(model.ngeom, 0.9)
    temps[disc], emis[disc] = 45.0, 0.95
    rng = np.random.default_rng(0)
    cam.reset(rng)
    try:
        for p in HELD_OUT:
            data.mocap_pos[0] = p
            mujoco.mj_forward(model, data)
            frame = cam.render(data, temps, emis, 22.0, rng)
            top = (p + [0, 0, 0.001])[None]
            for size in ((128, 128), (64, 64), (96, 128)):
                warped = warp_to_rgb(frame, calib, size)
                assert warped.shape == size and warped.dtype == np.float32
                err = np.linalg.norm(warm_blob_centroid(warped) - rig.project_rgb(top, size)[0])
                assert err < 1.0, (p, size, err)
    finally:
        cam.close()


def test_warp_edges_replicate_and_shape_is_checked():
    c = load_calibration("mmwave")
    hm = np.tile(np.arange(64, dtype=np.float32), (48, 1))
    out = warp_to_rgb(hm, c, (128, 128))
    assert np.isfinite(out).all() and out.min() >= 0 and out.max() <= 63
    with pytest.raises(ValueError, match="re-run"):
        warp_to_rgb(np.zeros((10, 10)), c, (128, 128))


def test_rgb_projection_matches_mujoco_render(rig):
    model = thermal_calibration_model(rig)
    data = mujoco.MjData(model)
    disc = model.geom("marker_disc").id
    with mujoco.Renderer(model, 128, 128) as r:
        r.enable_segmentation_rendering()
        for p in HELD_OUT:
            data.mocap_pos[0] = p
            mujoco.mj_forward(model, data)
            r.update_scene(data, "head_rgb")
            mask = r.render()[..., 0] == disc
            vv, uu = np.nonzero(mask)
            centroid = np.array([uu.mean(), vv.mean()])
            assert np.linalg.norm(centroid - rig.project_rgb((p + [0, 0, 0.001])[None])[0]) < 0.5


def test_rescaled_homography_matches_projection_at_other_sizes(rig):
    c = load_calibration("acoustic")
    pts = np.c_[np.random.default_rng(2).uniform(-0.2, 0.2, (10, 2)), np.zeros(10)]
    ref = rig.project_rgb(pts)
    for size in ((64, 64), (96, 128), (200, 150)):
        mapped = apply_homography(c.homography_for(size) @ np.linalg.inv(c.H), ref)
        assert np.allclose(mapped, rig.project_rgb(pts, size), atol=1e-6)


# --- files -----------------------------------------------------------------------------------------

@pytest.fixture
def assets_tmp(tmp_path, monkeypatch):
    (tmp_path / "calibration").mkdir()
    monkeypatch.setenv("MUSE_ENVS_ASSETS", str(tmp_path))
    return tmp_path / "calibration"


def _good() -> Calibration:
    return Calibration("acoustic", np.eye(3) * 2, (128, 128), (64, 64), 4, 0.1,
                       np.zeros((4, 2)), np.ones((4, 2)), np.zeros((4, 3)), "test")


def test_save_load_round_trip(assets_tmp):
    c = _good()
    path = c.save(assets_tmp / "acoustic.json")
    d = Calibration.load(path)
    assert d.sensor == "acoustic" and np.allclose(d.H, np.eye(3)) and d.sensor_size == (64, 64)
    assert load_calibration("acoustic").n_points == 4


@pytest.mark.parametrize("mutate, word", [
    (lambda d: "{not json", "not valid JSON"),
    (lambda d: {k: v for k, v in d.items() if k != "H"}, "missing keys"),
    (lambda d: {**d, "H": [[1, 0, 0], [0, 1, 0]]}, "shape"),
    (lambda d: {**d, "H": [[float("nan"), 0, 0], [0, 1, 0], [0, 0, 1]]}, "NaN"),
    (lambda d: {**d, "H": [[0, 0, 0], [0, 0, 0], [0, 0, 1]]}, "singular"),
    (lambda d: {**d, "sensor": "lidar"}, "unknown sensor"),
    (lambda d: {**d, "rgb_size": [128, -1]}, "rgb_size"),
    (lambda d: {**d, "reprojection_error_px": -1}, "reprojection_error_px"),
    (lambda d: {**d, "n_points": 9}, "rows"),
    (lambda d: {**d, "extra": 1}, "unknown keys"),
    (lambda d: {**d, "format": "v0"}, "format"),
    (lambda d: [1, 2], "JSON object"),
])
def test_corrupt_file_is_refused(assets_tmp, mutate, word):
    d = _good().to_json_dict()
    bad = mutate(d)
    path = assets_tmp / "acoustic.json"
    path.write_text(bad if isinstance(bad, str) else json.dumps(bad))
    with pytest.raises(CalibrationError, match=word):
        Calibration.load(path)


def test_paths_must_stay_inside_assets_calibration(assets_tmp, tmp_path):
    with pytest.raises(CalibrationError, match="inside"):
        _good().save(tmp_path / "elsewhere.json")
    with pytest.raises(CalibrationError, match="inside"):
        Calibration.load(assets_tmp / ".." / ".." / "x.json")
    with pytest.raises(FileNotFoundError, match="python -m muse_envs.sensors.calibration"):
        load_calibration("thermal")
    with pytest.raises(ValueError, match="unknown sensor"):
        load_calibration("lidar")
