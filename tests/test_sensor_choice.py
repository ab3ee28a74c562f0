"""benchmarks.studies.sensor_choice: the readout that says whether a sensor map alone can tell the target."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import muse_envs  # noqa: F401
from benchmarks.studies.sensor_choice import pick, readout


def test_the_rules_pick_by_the_instruction():
    means = np.array([14.0, 53.0, 22.5])  # a cold, a hot and a room-temperature drink, degrees C
    assert pick("thermal", "hot_can", means, 22.0) == 1
    assert pick("thermal", "cold_bottle", means, 22.0) == 0
    assert pick("thermal", "room_can", means, 22.0) == 2
    assert pick("thermal", "room_can", means, 50.0) == 1  # nearest the background, whatever it is
    assert pick("acoustic", "towel", np.array([68.5, 69.3]), 0.0) == 1
    assert pick("mmwave", "occupied", np.array([-35.7, -42.4]), 0.0) == 0
    assert pick("mmwave", "empty", np.array([-35.7, -42.4]), 0.0) == 1
    assert pick("mmwave", "occupied", np.array([np.nan, -42.4]), 0.0) == 1  # an unseen box is never picked


@pytest.mark.parametrize("modality, subtask, means, needle", [
    ("thermal", "warm_can", [1.0, 2.0], "thermal subtask"),
    ("rgb", "x", [1.0], "modality"),
    ("acoustic", "towel", [np.nan, np.nan], "visible candidate"),
])
def test_bad_input_is_refused_by_name(modality, subtask, means, needle):
    with pytest.raises(ValueError, match=needle):
        pick(modality, subtask, np.array(means), 0.0)


def test_a_thermal_scene_shows_its_target():
    """The thermal camera's map of a real scene: the hot can reads tens of degrees above the cold one and
    the readout picks it (physics, not a label: the map is the rendered sensor image)."""
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", sensors="all", image_size=64)
    try:
        r = readout(env, 50_000)
    finally:
        env.close()
    assert r["subtask"] == "hot_can" and r["candidates"] == 2 and r["right"]
    assert max(r["means"]) - min(r["means"]) > 20.0


def test_target_probe_reads_the_aux_head_in_training_pixels():
    """The probe undoes the training label's normalisation: a head that outputs the normalised label of
    pixel (40, 12) is read back as (40, 12), and the scene probe names a target by the nearest candidate."""
    import torch

    from benchmarks.studies.target_probe import aux_pixel, probe
    from policies.musevla.policy import MuseVLAPolicy

    pol = MuseVLAPolicy(preset="tiny", variant="musevla")
    size = pol.cfg.image_size
    want = np.array([40.0, 12.0]) * size / 64
    last = pol.model.aux[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor((want + 0.5) / size * 2 - 1, dtype=torch.float32))
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", sensors="all", image_size=size)
    try:
        obs, _ = env.reset(seed=50_000)
        pol.reset(obs["instruction"], env.unwrapped.tools)
        np.testing.assert_allclose(aux_pixel(pol, obs), want, atol=1e-4)
        r = probe(pol, env, 50_000)
    finally:
        env.close()
    assert r["candidates"] == 2 and isinstance(r["right"], bool) and r["target_px"] >= 0


def test_target_probe_can_withhold_the_sensor_image():
    """--sensor-image rgb: the backbone's sensor slot gets the RGB frame, typed as RGB, not the grounded
    thermal image; anything else is refused by name."""
    from benchmarks.studies.target_probe import aux_pixel
    from policies.musevla.policy import IMAGE_TYPES, MuseVLAPolicy

    pol = MuseVLAPolicy(preset="tiny", variant="musevla")
    seen = []
    real = pol.model.cognition

    def spy(cache, imgs, types):
        seen.append((imgs[0].numpy().copy(), types[0].numpy().copy()))
        return real(cache, imgs, types)

    pol.model.cognition = spy
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", sensors="all", image_size=pol.cfg.image_size)
    try:
        obs, _ = env.reset(seed=50_000)
        pol.reset(obs["instruction"], env.unwrapped.tools)
        aux_pixel(pol, obs, "rgb")
        with pytest.raises(ValueError, match="sensor_image"):
            aux_pixel(pol, obs, "blank")
    finally:
        env.close()
    (imgs, types), = seen
    np.testing.assert_array_equal(imgs[0], obs["rgb"])
    assert types.tolist() == [IMAGE_TYPES["rgb"]]


def test_target_probe_refuses_what_it_cannot_read(tmp_path, capsys):
    from benchmarks.studies import target_probe

    for argv, needle in ((["--policy", str(tmp_path)], "--policy"),
                         (["--policy", str(tmp_path), "--ids", "MuseEnvs/Nope-v0"], "unknown env IDs")):
        with pytest.raises(SystemExit) as exc:
            target_probe.main(argv)
        assert exc.value.code == 2 and needle in capsys.readouterr().err.strip().splitlines()[-1]


def test_target_probe_follow_measures_how_the_chunk_follows_the_estimate():
    """--follow: an expert whose target embedding is still at its zero init does not move at all when the
    estimate moves; one with a live embedding does; the table distance is linear in the pixels; the scripted
    expert's plan, the reference, follows a target moved on the table; an expert that reads no estimate is
    refused."""
    import torch

    from benchmarks.studies.target_probe import follow
    from policies.musevla.policy import MuseVLAPolicy

    pol = MuseVLAPolicy(preset="tiny", variant="musevla", expert_target=True)
    with torch.no_grad():  # the expert's output layers start at zero: give it an output
        for lin in (pol.model.expert.out, pol.model.expert.ada):
            lin.weight.normal_(0, 0.2)
    env = gym.make("MuseEnvs/ThermalPickPlace-v0", image_size=pol.cfg.image_size)
    try:
        still = follow(pol, env, 50_000, 3.0)
        with torch.no_grad():
            pol.model.expert.cond_target[2].weight.normal_(0, 0.5)
        live, far = follow(pol, env, 50_000, 3.0), follow(pol, env, 50_000, 6.0)
        with pytest.raises(ValueError, match="does not read the estimate"):
            follow(MuseVLAPolicy(preset="tiny", variant="musevla"), env, 50_000, 3.0)
    finally:
        env.close()
    assert still["move_x_cm"] == still["move_y_cm"] == 0.0
    assert live["move_x_cm"] > 0.01 and live["move_y_cm"] > 0.01
    assert still["nocog_x_cm"] == 0.0 < live["nocog_x_cm"]  # without the cognition feature too
    assert far["table_cm"] == pytest.approx(2 * live["table_cm"]) and live["table_cm"] > 0.5
    # the reference: the scripted expert's plan goes after a target moved that far on the table (its first
    # chunk heads for the target from the start pose)
    assert live["expert_x_cm"] > 0.2 and live["expert_y_cm"] > 0.2
    assert len(live["policy_end"]) == len(live["plan_end"]) == 2 and live["plan_end"] == far["plan_end"]
