"""The envs among the tools people wrap them in (issue 11): vector envs, stable-baselines3, Gymnasium
wrappers, state cloning, import order, argument errors."""

from __future__ import annotations

import copy
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import muse_envs
from muse_envs.env import MuseEnv
from muse_envs.wrappers import InstructionTokens, decode_instruction, encode_instruction

ROOT = Path(__file__).resolve().parents[1]


def _child_env() -> dict[str, str]:
    """Environment for a child Python that imports this checkout (not an installed copy)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _make_small():
    return gym.make("MuseEnvs/PickPlace-v0", image_size=32)


# --- 1. vector envs ------------------------------------------------------------------------------
def _check_batch(obs, infos, n: int) -> None:
    got = tuple(obs["instruction"])
    assert len(got) == n and all(isinstance(t, str) for t in got)
    assert got == tuple(infos["instruction"]), (got, infos["instruction"])
    assert all(t.startswith("Pick up the ") for t in got)


def test_async_vector_env_at_its_defaults_carries_the_instructions():
    """AsyncVectorEnv(shared_memory=True) used to return 'aaaa...' for every instruction (gymnasium #1164)."""
    vec = gym.vector.AsyncVectorEnv([_make_small] * 2)
    try:
        obs, infos = vec.reset(seed=[0, 1])
        _check_batch(obs, infos, 2)
        for _ in range(3):
            obs, _, _, _, infos = vec.step(vec.action_space.sample())
            _check_batch(obs, infos, 2)
        obs, infos = vec.reset(seed=[5, 6])
        _check_batch(obs, infos, 2)
        assert isinstance(obs["instruction"], tuple)  # copy=True: a plain tuple, as SyncVectorEnv gives
    finally:
        vec.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_carries_the_instructions(mode):
    vec = gym.make_vec("MuseEnvs/PickPlace-v0", num_envs=2, vectorization_mode=mode, image_size=32)
    try:
        obs, infos = vec.reset(seed=3)
        _check_batch(obs, infos, 2)
        obs, _, _, _, infos = vec.step(vec.action_space.sample())
        _check_batch(obs, infos, 2)
    finally:
        vec.close()


def test_make_vec_default_mode_carries_the_instructions():
    vec = gym.make_vec("MuseEnvs/PickPlace-v0", num_envs=2, image_size=32)
    try:
        obs, infos = vec.reset(seed=4)
        _check_batch(obs, infos, 2)
    finally:
        vec.close()


# --- 2. stable-baselines3 and Gymnasium wrappers --------------------------------------------------
def test_instruction_tokens_round_trip_and_limits():
    text = "Pick up the room-temperature can and place it into the basket."
    codes = encode_instruction(text, 200)
    assert codes.shape == (200,) and codes.dtype == np.int64 and codes[len(text):].max() == 0
    assert decode_instruction(codes) == text
    with pytest.raises(ValueError, match="max_length=10"):
        encode_instruction(text, 10)
    env = InstructionTokens(gym.make("MuseEnvs/RadarThenThermal-v0", image_size=32))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.decode(obs["instruction"]) == info["instruction"]
    env.close()


def test_sb3_check_env_accepts_the_wrapped_env_and_ppo_trains():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env

    env = InstructionTokens(gym.make("MuseEnvs/PickPlace-v0", image_size=48))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any SB3 warning fails the test
        check_env(env)
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (18,)
    env.close()


def test_sb3_check_env_accepts_it_with_sensors():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    env = InstructionTokens(gym.make("MuseEnvs/ThermalPickPlace-v0", image_size=40, sensors=("thermal",)))
    with pytest.warns(UserWarning, match="unconventional shape"):  # (H, W) heatmaps: SB3 flattens them
        check_env(env)
    env.close()


def test_record_video_filter_and_flatten_observation(tmp_path):
    import moviepy  # noqa: F401 - a dependency (RecordVideo needs it): missing, this test fails

    from gymnasium.wrappers import FilterObservation, FlattenObservation, RecordVideo

    env = RecordVideo(gym.make("MuseEnvs/PickPlace-v0", render_mode="rgb_array", image_size=32),
                      video_folder=str(tmp_path / "videos"), episode_trigger=lambda k: k == 0, video_length=5)
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))
    flat = FlattenObservation(FilterObservation(gym.make("MuseEnvs/PickPlace-v0", image_size=32),
                                                ["rgb", "proprio"]))
    obs, _ = flat.reset(seed=0)
    assert obs.shape == (32 * 32 * 3 + 36,)
    flat.close()


# --- 3. state cloning ----------------------------------------------------------------------------
def _rollout(u: MuseEnv, actions: np.ndarray) -> list:
    out = []
    for a in actions:
        obs, reward, term, trunc, info = u.step(a)
        reads = {s: u.tools.read(s) for s in ("thermal", "acoustic", "mmwave")}
        noun = u.scene.slots[info["candidate_names"][0]].name
        out.append((obs, reward, term, trunc, info, reads, u.tools.segment(f"the {noun}")))
    return out


def _assert_same(a: list, b: list) -> None:
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b)):
        ox, oy = x[0], y[0]
        assert ox.keys() == oy.keys()
        for key in ox:
            assert np.array_equal(np.asarray(ox[key]), np.asarray(oy[key])), (k, key)
        assert x[1:5] == y[1:5], k
        for s in x[5]:
            assert np.array_equal(x[5][s], y[5][s]), (k, s)
        assert np.array_equal(x[6], y[6]), k


@pytest.mark.parametrize("env_id", ["MuseEnvs/RadarThenThermal-v0", "MuseEnvs/AcousticSearch-v0"])
def test_restored_state_steps_bit_identically(env_id):
    """get_state / set_state: the same env and a fresh one continue with identical observations, rewards,
    info and sensor reads (radar and thermal caches included)."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (30, 18)).astype(np.float32)
    src = gym.make(env_id, sensors="all", image_size=48, subtask=None).unwrapped
    src.reset(seed=3)
    for a in actions[:8]:
        src.step(a)
    state = src.get_state()
    ref = _rollout(src, actions[8:])
    src.set_state(state)
    _assert_same(ref, _rollout(src, actions[8:]))
    other = gym.make(env_id, sensors="all", image_size=48).unwrapped
    other.reset(seed=99)  # another episode: everything must be overwritten
    other.set_state(state)
    _assert_same(ref, _rollout(other, actions[8:]))
    fresh = gym.make(env_id, sensors="all", image_size=48).unwrapped  # never reset, sensors never built
    fresh.reset(seed=1)
    fresh.set_state(copy.deepcopy(state))
    _assert_same(ref, _rollout(fresh, actions[8:]))
    for e in (src, other, fresh):
        e.close()


def test_set_state_covers_the_model_fields_reset_changes():
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", image_size=32).unwrapped
    env.reset(seed=0)
    state = env.get_state()
    basket, rgba = env.model.body_pos[env.basket_body].copy(), env.model.geom_rgba.copy()
    env.reset(seed=1)
    assert not np.array_equal(env.model.body_pos[env.basket_body], basket)
    env.set_state(state)
    assert np.array_equal(env.model.body_pos[env.basket_body], basket)
    assert np.array_equal(env.model.geom_rgba, rgba)
    with pytest.raises(ValueError, match="ThermalPickPlace"):
        gym.make("MuseEnvs/RadarBoxOpen-v0", image_size=32).unwrapped.set_state(state)
    env.close()


def test_deepcopy_and_pickle_clone_the_env():
    env = gym.make("MuseEnvs/RadarBoxOpen-v0", sensors="all", image_size=32)
    env.reset(seed=2)
    actions = np.random.default_rng(2).uniform(-1, 1, (6, 18)).astype(np.float32)
    env.step(actions[0])
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    ref = [env.step(a) for a in actions[1:]]
    for c in clones:
        got = [c.step(a) for a in actions[1:]]
        for (o1, *r1), (o2, *r2) in zip(ref, got):
            assert all(np.array_equal(np.asarray(o1[k]), np.asarray(o2[k])) for k in o1)
            assert r1 == r2
        c.close()
    env.close()


def test_deepcopy_prints_no_renderer_noise():
    code = ("import copy, gymnasium as gym, muse_envs\n"
            "e = gym.make('MuseEnvs/PickPlace-v0', image_size=32); e.reset(seed=0)\n"
            "c = copy.deepcopy(e); c.step(c.action_space.sample()); del c; e.close()\n")
    out = subprocess.run([sys.executable, "-c", code], env=_child_env(), capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert "Error" not in out.stderr and "__del__" not in out.stderr, out.stderr


def test_unpicklable_env_says_to_use_get_state():
    from muse_envs.tasks.families import PickPlace

    class MyTask(PickPlace):  # a local class cannot be pickled
        pass

    env = MuseEnv(MyTask(), image_size=32)
    env.reset(seed=0)
    with pytest.raises(TypeError, match="get_state"):
        pickle.dumps(env)
    env.close()


# --- 4. speed that does not depend on the user ---------------------------------------------------
def test_blas_is_one_thread_in_sensor_reads_whatever_was_imported_first():
    """numpy imported before muse_envs, with OPENBLAS_NUM_THREADS=2: inside the sensor maths BLAS runs one
    thread (it used to run the user's count: 5-6x slower on 2 cores), outside it keeps the user's."""
    code = """
import numpy as np
import threadpoolctl
import gymnasium as gym, muse_envs
env = gym.make("MuseEnvs/AcousticSearch-v0", sensors="all", image_size=32)
u = env.unwrapped
seen = []
render = u.tools._render_native
def spy(sensor, full):
    seen.append(max(i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"))
    return render(sensor, full)
u.tools._render_native = spy
env.reset(seed=0)
env.step(env.action_space.sample())
u.tools.read_native("acoustic")
outside = max(i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas")
print(seen, outside)
assert seen and set(seen) == {1}, seen
assert outside == 2, outside
"""
    env = _child_env()
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr


def test_mujoco_imported_first_without_a_display_gives_a_clear_error():
    code = ("import mujoco, gymnasium as gym, muse_envs\n"
            "try:\n"
            "    gym.make('MuseEnvs/PickPlace-v0').reset(seed=0)\n"
            "except RuntimeError as e:\n"
            "    print('RuntimeError:', e)\n")
    env = {k: v for k, v in _child_env().items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY",
                                                                 "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "RuntimeError:" in out.stdout and "MUJOCO_GL=egl" in out.stdout, out.stdout + out.stderr


# --- 5. argument errors --------------------------------------------------------------------------
BAD_ARGS = [
    ({"sensors": 123}, ["sensors=123", "'all'"]),
    ({"sensors": ["sonar"]}, ["'sonar'", "'thermal'"]),
    ({"image_size": 2.5}, ["image_size=2.5", "16..1024"]),
    ({"image_size": (8, 64)}, ["image_size=(8, 64)", "16..1024"]),
    ({"image_size": True}, ["image_size=True", "16..1024"]),
    ({"n_candidates": "2"}, ["n_candidates='2'", "2..3"]),
    ({"n_candidates": 4}, ["n_candidates=4", "2..3"]),
    ({"n_distractors": -1}, ["n_distractors=-1", "0..2"]),
    ({"subtask": "room-temperature"}, ["subtask='room-temperature'", "'room_can'"]),
    ({"render_mode": "human"}, ["render_mode='human'", "'rgb_array'"]),
    ({"render_camera": "x"}, ["render_camera='x'", "'overview'", "'head_rgb'", "'thermal_cam'"]),
    ({"shadows": "no"}, ["shadows='no'", "True or False"]),
    ({"shadows": 1}, ["shadows=1", "True or False"]),
    ({"foo": 1}, ["foo=1", "'sensors'", "'image_size'", "'shadows'", "'subtask'", "'n_candidates'",
                  "'n_distractors'"]),
]


@pytest.mark.parametrize("kwargs,needles", BAD_ARGS, ids=[next(iter(k)) + "=" + repr(next(iter(k.values())))
                                                         for k, _ in BAD_ARGS])
def test_bad_arguments_raise_value_errors_that_say_what_is_allowed(kwargs, needles):
    with pytest.raises(ValueError) as e:
        MuseEnv("ThermalPickPlace", **kwargs)  # gym.make would wrap render_mode="human" for us
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


def test_unknown_kwarg_through_gym_make_is_a_value_error_listing_the_allowed():
    """It was TypeError: Task.__init__() got an unexpected keyword argument; the list is this task's (no
    n_distractors for a task without distractors)."""
    with pytest.raises(ValueError, match="foo=1") as e:
        gym.make("MuseEnvs/RadarBoxOpen-v0", foo=1)
    msg = str(e.value)
    assert "'render_camera'" in msg and "'subtask'" in msg and "'n_candidates'" in msg
    assert "n_distractors" not in msg


def test_accepted_shadows_and_cameras():
    env = MuseEnv("PickPlace", image_size=32, shadows=np.bool_(True), render_mode="rgb_array",
                  render_camera="head_rgb")
    assert env.cfg.shadows is True
    cams = [env.model.camera(i).name for i in range(env.model.ncam)]
    from muse_envs.env import CAMERAS
    assert sorted(cams) == sorted(CAMERAS)  # what python -m muse_envs.docs lists
    env.close()


def test_unused_kwarg_is_refused():
    with pytest.raises(ValueError, match="n_distractors=1 is not allowed"):
        gym.make("MuseEnvs/RadarBoxOpen-v0", n_distractors=1)
    with pytest.raises(ValueError, match="task='Nope' is not allowed"):
        MuseEnv("Nope")


@pytest.mark.parametrize("bad", [np.zeros(18, dtype=complex), np.zeros(18, dtype=bool), [True] * 18,
                                 np.array(["0"] * 18)], ids=["complex", "bool-array", "bool-list", "str"])
def test_non_real_actions_raise(bad, env_cache):
    env = env_cache("MuseEnvs/PickPlace-v0")
    env.reset(seed=0)
    u = env.unwrapped
    before = u.data.qpos.copy()
    with pytest.raises(ValueError, match="Action dtype"):
        u.step(bad)
    assert np.array_equal(u.data.qpos, before)


def test_tools_before_reset_raise_runtime_errors():
    env = gym.make("MuseEnvs/AcousticSearch-v0", image_size=32).unwrapped
    for call in (lambda: env.tools.read("thermal"), lambda: env.tools.segment("the towel"),
                 lambda: env.tools.read_native("acoustic")):
        with pytest.raises(RuntimeError, match="reset"):
            call()
    env.close()


def test_registered_kwargs_stay_json_serialisable():
    import json

    for env_id in muse_envs.ENV_IDS:
        json.dumps(gym.spec(env_id).kwargs)
