"""The radar scene model against an independent ray tracer (Sionna RT; benchmarks/radar_reference.py).

Needs the ``[reference]`` extra and Debian's libllvm19 (skipped cleanly without them); slow."""

from __future__ import annotations

import os

import numpy as np
import pytest

pytestmark = pytest.mark.slow

LLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"


@pytest.fixture(scope="module")
def tracer():
    if not os.path.exists(os.environ.get("DRJIT_LIBLLVM_PATH", LLVM)):
        pytest.skip("Sionna RT's CPU backend needs libLLVM-19 (apt-get install libllvm19)")
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", LLVM)  # before Dr.Jit starts its LLVM backend
    pytest.importorskip("sionna.rt")
    from benchmarks.radar_reference import ReferenceTracer
    return ReferenceTracer(samples=300_000, max_depth=4)


def test_metal_plate_echo_matches_the_ray_tracer(tracer):
    """A 10 x 6 cm metal plate facing the radar 0.6 m away (larger than its 3.9 cm Fresnel zone, so the
    ray tracer's mirror image is the right answer): the fast model's peak range-bin power (summed over
    the 16 channels) within 2 dB of Sionna's (measured 12.0 vs 10.9 dB)."""
    from benchmarks.radar_reference import _box_mesh, profile_from_paths
    from muse_envs.sensors.geometry import sample_geom_facets
    from muse_envs.sensors.radar import MmWaveRadar, Scatterers
    from muse_envs.sensors.scene_sensors import SCATTERING, radar_pose, scene_radar_config
    from muse_envs.sensors.scattering import POLARISATION_SENSOR
    radar, pose = MmWaveRadar(scene_radar_config()), radar_pose()
    centre = pose.origin + 0.6 * pose.rotation[:, 2]
    half = np.array([0.05, 0.03, 0.002])
    verts, faces = _box_mesh(half)
    a, tau = tracer.paths([("bare_metal", verts @ pose.rotation.T + centre, faces)], pose.to_world(radar.tx_positions),
                          pose.to_world(radar.rx_positions), centre, radar.config.centre_hz)
    ref = profile_from_paths(radar, a, tau)
    p, n, t, du, dv = sample_geom_facets(6, half, 0.02, radar.config.wavelength_m)
    pw, nw, tw = p @ pose.rotation.T + centre, n @ pose.rotation.T, t @ pose.rotation.T
    amp = SCATTERING.monostatic(pw, nw, tw, du, dv, np.full(len(p), SCATTERING.index["bare_metal"]), np.zeros(len(p)),
                                pose.origin, pose.rotation @ POLARISATION_SENSOR)
    fast = radar.range_profiles(Scatterers(pw, np.zeros_like(pw), amp, 0.0), pose, None, noise=False)

    def peak_db(x):
        return 10 * np.log10((np.abs(x) ** 2).sum(axis=1).max())
    assert peak_db(fast) == pytest.approx(peak_db(ref), abs=2.0)


def test_box_scenes_agree_with_the_ray_tracer(tracer):
    """Eight RadarThenPick scenes with a can (benchmarks.radar_reference.compare_item): the two models
    rank the boxes alike. Measured on these eight: contrast correlation 0.93, the same loudest box in 5,
    the fast model 18.6 dB louder per box; over 20 scenes per item (python -m benchmarks.radar_reference)
    the contrasts correlate at 0.94-0.95 and the loudest box is the same in 15-18 of 20, ours ~21 dB
    louder (its PO edge terms and the yawed walls' dihedral lobes, which a geometric-optics tracer, finding
    only exact specular chains, lacks)."""
    from benchmarks.radar_reference import compare_item
    r = compare_item("can", 8, tracer, progress=False)
    assert np.corrcoef(r["fast_contrast"], r["ref_contrast"])[0, 1] >= 0.7, r
    assert r["same_loudest"].sum() >= 4, r
    assert 10.0 <= np.mean(r["fast_box"] - r["ref_box"]) <= 30.0, r
