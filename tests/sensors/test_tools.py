"""SensorTools: the on-demand sensor API (counts, lazy per-step rendering, errors, grounded images) and
the env's heatmap observations (check_env, Box bounds, determinism)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import muse_envs
from muse_envs.sensors.tools import SENSORS, SensorTools


@pytest.fixture(scope="module")
def env():
    e = gym.make("MuseEnvs/AcousticSearch-v0")
    e.reset(seed=0)
    yield e.unwrapped
    e.close()


def test_env_builds_tools(env):
    assert isinstance(env.tools, SensorTools)


def test_read_shapes_units_and_counts(env):
    tools = env.tools
    before = dict(tools.counts)
    h, w = env.cfg.image_size
    for s in SENSORS:
        m = tools.read(s)
        assert m.shape == (h, w) and m.dtype == np.float32 and np.isfinite(m).all()
    room = env.episode.hidden.room_temp_c
    assert abs(np.median(tools.read("thermal")) - room) < 3.0, "a room-temperature scene reads near the room"
    assert 40 < tools.read("acoustic").max() < 90, "a phone ringing at ~80 dB SPL at 1 m, ~0.8 m away"
    assert {s: tools.counts[s] - before[s] for s in SENSORS} == {"thermal": 2, "acoustic": 2, "mmwave": 1}
    assert tools.counts["segment"] == before["segment"]


def test_lazy_and_cached_per_step(env):
    tools = env.tools
    env.reset(seed=1)
    r0 = dict(tools.renders)
    tools.read("acoustic")
    tools.read("acoustic")
    assert tools.renders["acoustic"] == r0["acoustic"] + 1, "two reads in one step cost one render"
    assert tools.renders["thermal"] == r0["thermal"] and tools.renders["mmwave"] == r0["mmwave"], \
        "nothing is rendered for sensors nobody asked for"
    env.step(np.zeros(18))
    tools.read("acoustic")
    assert tools.renders["acoustic"] == r0["acoustic"] + 2, "a new step renders again"


def test_obs_reads_do_not_count():
    e = gym.make("MuseEnvs/ThermalPickPlace-v0", sensors=("thermal",))
    u = e.unwrapped
    obs, _ = e.reset(seed=0)
    e.step(np.zeros(18, np.float32))
    assert set(obs) >= {"thermal"} and "acoustic" not in obs
    assert u.tools.counts == {"thermal": 0, "acoustic": 0, "mmwave": 0, "segment": 0}
    assert u.tools.renders["acoustic"] == 0 and u.tools.renders["mmwave"] == 0
    # A policy's read in the same step reuses the observation's render.
    r = u.tools.renders["thermal"]
    np.testing.assert_array_equal(u.tools.read("thermal"), e.unwrapped._obs()["thermal"])
    assert u.tools.renders["thermal"] == r and u.tools.counts["thermal"] == 1
    e.close()


def test_errors(env):
    with pytest.raises(ValueError, match="unknown sensor"):
        env.tools.read("lidar")
    with pytest.raises(ValueError, match="unknown sensor"):
        env.tools.grounded_image("sonar", "the towels")
    for bad in ("", "   "):
        with pytest.raises(ValueError, match="empty description"):
            env.tools.segment(bad)
        with pytest.raises(ValueError, match="empty description"):
            env.tools.grounded_image("acoustic", bad)
    with pytest.raises(ValueError, match="understood as"):
        env.tools.segment("the boxes")


def test_grounded_image_is_rgb_outside_and_heatmap_inside(env):
    tools = env.tools
    env.reset(seed=2)
    text = "the " + env.scene.slots[env.episode.stages[0].candidates[0]].name
    seg0 = tools.counts["segment"]
    g = tools.grounded_image("acoustic", text)
    mask = tools.segment(text)
    assert tools.counts["segment"] == seg0 + 2
    assert g.shape == (*env.cfg.image_size, 3) and g.dtype == np.uint8
    assert mask.any() and (~mask).any()
    rgb = env.render_rgb()
    colored = tools.colorize("acoustic", tools.read("acoustic"))
    np.testing.assert_array_equal(g[~mask], rgb[~mask])
    np.testing.assert_array_equal(g[mask], colored[mask])


def test_same_seed_same_heatmaps():
    maps = []
    for _ in range(2):
        e = gym.make("MuseEnvs/RadarBoxOpen-v0", sensors="all")
        obs, _ = e.reset(seed=5)
        obs, *_ = e.step(np.zeros(18, np.float32))
        maps.append({s: obs[s] for s in SENSORS})
        e.close()
    for s in SENSORS:
        np.testing.assert_array_equal(maps[0][s], maps[1][s])


@pytest.mark.parametrize("env_id", list(muse_envs.ENV_IDS))
def test_check_env_with_all_sensors(env_id):
    e = gym.make(env_id, sensors="all")
    check_env(e.unwrapped, skip_render_check=True)
    obs, _ = e.reset(seed=0)
    for _ in range(3):
        obs, *_ = e.step(e.action_space.sample())
    for s in SENSORS:
        assert e.observation_space[s].contains(obs[s]), (s, float(obs[s].min()), float(obs[s].max()))
    e.close()


@pytest.mark.parametrize("sensor", ["acoustic"])  # the radar's RGB map is back-projected: test_back_projection
def test_read_computes_only_what_the_warp_reads_and_loses_nothing(env, sensor):
    """read() beamforms only the native pixels the RGB warp samples: the RGB-grid map is exactly the warp
    of the full native map made from the same noise draws."""
    from muse_envs.sensors import calibration as calib_mod

    tools = env.tools
    tools.read(sensor)  # builds the sensor (and the radar's background capture) first
    rng = tools._rngs[sensor]
    state = rng.bit_generator.state
    full = tools.read_native(sensor)
    rng.bit_generator.state = state
    tools._cache.clear()
    got = tools.read(sensor)
    want = calib_mod.warp_to_rgb(full, tools._calibration(sensor), tuple(env.cfg.image_size))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4)
    pixels = tools._source_pixels(sensor)
    assert len(pixels) < full.size, "the native grid is wider than the RGB view"


def _shift_body(u, instance: str, dx: float) -> None:
    """Teleport an instance's free body dx metres along world x (a push between two env steps)."""
    import mujoco

    a = u._free_qpos[instance]
    u.data.qpos[a] += dx
    u.data.qvel[:] = 0.0
    flags = u.model.opt.enableflags  # island sleeping would skip the sleeping body in mj_forward
    u.model.opt.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    mujoco.mj_forward(u.model, u.data)
    u.model.opt.enableflags = flags


@pytest.mark.parametrize("env_id, sensor", [("MuseEnvs/ThermalPickPlace-v0", "thermal"),
                                            ("MuseEnvs/RadarBoxOpen-v0", "mmwave")])
def test_every_step_sees_the_current_state(env_id, sensor):
    """The caches behind the reads never serve a stale scene: a hot drink or a box pushed 12 cm between two
    steps is seen where it is now on the very next observation (its old place reads like the others)."""
    from muse_envs.perception import SimSegmenter

    e = gym.make(env_id, sensors="all")
    u = e.unwrapped
    u.reset(seed=1)
    zero = np.zeros(18)
    obs, *_ = u.step(zero)
    if sensor == "thermal":
        hidden = u.episode.hidden
        target = max(u.episode.stages[0].candidates, key=lambda c: hidden.temperature_c[c])
    else:
        target = u.episode.stages[0].candidates[0]
    old_mask = SimSegmenter(u).mask_of([target])
    before = obs[sensor][old_mask].mean()
    obs, *_ = u.step(zero)
    still = obs[sensor][old_mask].mean()
    _shift_body(u, target, 0.12 if u.data.xpos[u.scene.instance_body[target]][0] < 0 else -0.12)
    prev = obs[sensor]
    noise_state = u.tools._rngs[sensor].bit_generator.state
    obs, *_ = u.step(zero)
    new_mask = SimSegmenter(u).mask_of([target])
    arrived = new_mask & ~old_mask
    gone = obs[sensor][old_mask & ~new_mask].mean()
    there, was = obs[sensor][arrived].mean(), prev[arrived].mean()
    # thermal: a 50-60 C drink against a 20-25 C room, brighter where it arrived. mmwave: seen from the
    # radar's diagonal a closed box is no brighter than what its blob covered before (its edges are off
    # their specular directions and the back-projected blobs are wide), so the test is that the map where
    # the box was and is changed, and that it is exactly the map of the scene as it is now, computed
    # without any cache. (mmwave: its largest change there measured 9.7 dB on seed 1, against 0.5 dB of
    # noise jitter; the mean over the newly covered pixels moves only 0.2 dB.)
    drop, jitter = {"thermal": (10.0, 3.3), "mmwave": (2.0, 0.5)}[sensor]
    assert abs(still - before) < jitter, "nothing moved: the map only jitters by its noise"
    if sensor == "thermal":
        assert there - was > drop, (before, still, was, there)
        assert before - gone > drop, (before, still, gone, there)
    else:
        from muse_envs.sensors.scene_sensors import RadarSceneModel

        changed = np.abs(obs[sensor] - prev)[old_mask | new_mask].max()
        assert changed > drop, (before, still, was, there, changed)
        tools = u.tools
        radar = tools._radar
        fresh = RadarSceneModel(u, radar.config)
        fresh.reset()
        clean = radar.range_profiles(fresh.residual_scatterers(), fresh.pose, None, noise=False)
        rng = np.random.default_rng()
        rng.bit_generator.state = noise_state
        want = tools._radar_rgb_imager.heatmap_db(clean + radar.noise_profile(rng) - tools._radar_bg)
        np.testing.assert_allclose(obs[sensor], want, atol=0.05)
    e.close()
