"""SimSegmenter grounding and masks, SegNoise, and the grounded-image composition (m = M s + (1 - M) o)."""

from __future__ import annotations

import numpy as np
import pytest

from muse_envs.perception import (SegNoise, Segmenter, SimSegmenter, grounded_image, parse_description)
from muse_envs.objects import CATALOG


@pytest.fixture(scope="module")
def thermal_env(env_cache):
    env = env_cache("MuseEnvs/ThermalPickPlace-v0").unwrapped
    env.reset(seed=3)
    return env


def test_sim_segmenter_is_a_segmenter(thermal_env):
    assert isinstance(SimSegmenter(thermal_env), Segmenter)


def test_parse_ignores_sensing_words_and_relations():
    specs = list(CATALOG.values())
    g = parse_description("the hot red soda can", specs)
    assert g.nouns == ("can",) and g.colours == ("red",)
    g = parse_description("the towel covering the ringing phone", specs)
    assert g.nouns == ("towel",)
    g = parse_description("the drinks", specs)  # every drink of the catalog (the unseen tasks' mug, thermos too)
    assert set(g.nouns) == {n for n, s in CATALOG.items() if s.category == "drink"} >= {"can", "bottle", "mug"}
    g = parse_description("the boxes", specs)  # the carton and the unseen task's shoe box
    assert set(g.nouns) == {n for n, s in CATALOG.items() if s.category == "box"} >= {"box", "shoe box"}
    g = parse_description("Pick up the room-temperature tape roll", specs)
    assert g.nouns == ("tape",)


def test_masks_are_the_objects_pixels(thermal_env):
    env = thermal_env
    seg = SimSegmenter(env)
    drinks = [n for n in env.episode.placements if env.scene.slots[n].category == "drink"]
    whole = seg(env.render_rgb(), "the drinks")
    assert whole.shape == tuple(env.cfg.image_size) and whole.dtype == bool
    parts = [seg.mask_of([n]) for n in drinks]
    assert all(p.sum() > 20 for p in parts), "every drink is visible in the head camera"
    np.testing.assert_array_equal(whole, np.logical_or.reduce(parts))
    # Instance names ground to exactly that instance.
    np.testing.assert_array_equal(seg(None, drinks[0]), parts[0])


def test_instances_are_each_objects_pixels_and_their_union_is_the_mask(env_cache):
    """instances(): one mask per described object, each that object's visible pixels; their union is the
    mask; the tools' segment_instances gives the same, and splits a plain segmenter's mask by regions."""
    env = env_cache("MuseEnvs/AcousticSearch-v0").unwrapped
    env.reset(seed=5)
    seg = SimSegmenter(env)
    desc = "the towels" if any(n.startswith("towel") for n in env.episode.placements) else "the clothes"
    inst = seg.instances(env.render_rgb(), desc)
    names = seg.ground(desc)
    assert inst.shape == (len(names), *env.cfg.image_size) and len(names) >= 2
    for m, n in zip(inst, names):
        np.testing.assert_array_equal(m, seg.mask_of([n]))
    np.testing.assert_array_equal(inst.any(0), seg(None, desc))
    np.testing.assert_array_equal(env.tools.segment_instances(desc), inst)
    missing = SimSegmenter(env, SegNoise(miss_prob=1.0))
    assert missing.instances(None, desc).shape[0] == 0

    class Plain:  # a segmenter without instances: its mask's regions
        def __call__(self, rgb, text):
            m = np.zeros(rgb.shape[:2], bool)
            m[1:3, 1:3] = True
            m[5:7, 5:7] = True
            return m

    from muse_envs.sensors.tools import SensorTools

    tools = SensorTools(env, segmenter=Plain())
    regions = tools.segment_instances(desc)
    assert regions.shape[0] == 2 and regions.sum() == 8


def test_colour_selects(env_cache):
    env = env_cache("MuseEnvs/ThermalPickPlace-v0").unwrapped
    for seed in range(30):  # find a scene whose drinks differ in colour
        env.reset(seed=seed)
        drinks = [n for n in env.episode.placements if env.scene.slots[n].category == "drink"]
        colours = {env.colours[n] for n in drinks}
        if len(colours) > 1:
            break
    else:
        pytest.skip("no two-colour scene in 30 seeds")
    seg = SimSegmenter(env)
    c = env.colours[drinks[0]]
    kind = env.scene.slots[drinks[0]].name
    want = sorted(n for n in drinks if env.colours[n] == c)
    assert seg.ground(f"the {c} {kind}") == want


def test_errors_say_what_was_understood(thermal_env):
    seg = SimSegmenter(thermal_env)
    with pytest.raises(ValueError, match="empty description"):
        seg(None, "  ")
    with pytest.raises(ValueError, match="could not ground"):
        seg(None, "the flux capacitor")
    with pytest.raises(ValueError, match=r"understood as objects \['towel'\]"):
        seg(None, "the towel")
    with pytest.raises(ValueError, match="shape"):
        seg(np.zeros((5, 5, 3), np.uint8), "the drinks")


def test_noise(thermal_env):
    env = thermal_env
    clean = SimSegmenter(env)(None, "the drinks")
    eroded = SimSegmenter(env, SegNoise(erode_px=1))(None, "the drinks")
    dilated = SimSegmenter(env, SegNoise(dilate_px=2))(None, "the drinks")
    assert eroded.sum() < clean.sum() < dilated.sum()
    assert not (eroded & ~clean).any() and not (clean & ~dilated).any()
    missed = SimSegmenter(env, SegNoise(miss_prob=1.0))(None, "the drinks")
    assert not missed.any()
    with pytest.raises(ValueError):
        SegNoise(miss_prob=1.5)


def test_segmentation_renders_once_per_state(thermal_env):
    seg = SimSegmenter(thermal_env)
    seg(None, "the drinks")
    seg(None, "the drinks")
    assert seg.renders == 1


def test_grounded_image_formula():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (8, 9, 3), dtype=np.uint8)
    heat = rng.integers(0, 256, (8, 9, 3), dtype=np.uint8)
    mask = rng.random((8, 9)) < 0.4
    m = grounded_image(rgb, mask, heat)
    assert m.dtype == np.uint8
    np.testing.assert_array_equal(m[mask], heat[mask])
    np.testing.assert_array_equal(m[~mask], rgb[~mask])
    with pytest.raises(ValueError):
        grounded_image(rgb, mask[:4], heat)
