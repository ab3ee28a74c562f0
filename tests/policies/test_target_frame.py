"""wrist_targets="target" (issue 28): the chunk's x, y are offsets from the stage target's table point, that
of the demo's pixel in training and of the aux head's estimate in acting, so the chunk moves with the
estimate whatever the expert learnt."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from muse_envs.sensors.calibration import scene_rig
from policies.musevla.anchor import (ANCHOR_SCALE, ANCHOR_Z, filled_pixels, pixel_anchor, pixel_to_unit,
                                     unit_to_pixel)
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.model import STATE_DIM, MuseVLAModel
from policies.musevla.policy import MuseVLAPolicy
from policies.musevla.train import chunk_targets, make_batch, prepare, set_normalisation


def _cfg(**kw):
    return make_config("tiny", **VARIANTS["musevla"], **({"expert_target": True, "wrist_targets": "target",
                                                          "chunk_labels": "plan"} | kw))


def test_the_anchor_is_the_table_point_the_pixel_sees():
    """A point on the anchor plane, projected by the head camera and carried back, lands where it was, in the
    wrist slides' frame (the slides' origin: world (0, -0.05)); a point above the plane lands beyond it, away
    from the camera, as a ray through it does."""
    world = np.array([[0.1, 0.05, ANCHOR_Z], [-0.2, 0.15, ANCHOR_Z], [0.25, -0.1, ANCHOR_Z]])
    px = scene_rig().project_rgb(world, (64, 64))
    np.testing.assert_allclose(pixel_anchor(px, 64), world[:, :2] - [0.0, -0.05], atol=1e-4)
    cam = scene_rig().rgb_pose.origin[:2] - [0.0, -0.05]
    high = pixel_anchor(scene_rig().project_rgb(world + [0, 0, 0.1], (64, 64)), 64)
    on = world[:, :2] - [0.0, -0.05]
    assert np.all(np.linalg.norm(high - cam, axis=1) > np.linalg.norm(on - cam, axis=1) + 0.01)


def test_pixel_units_put_the_image_edges_at_minus_one_and_one_for_arrays_and_tensors():
    # The aux label, the snap and the anchor share this one map: pixel centres at integers, so the left
    # edge of pixel 0 is -1 and the right edge of the last pixel is +1.
    assert pixel_to_unit(np.array([-0.5, 63.5]), 64).tolist() == [-1.0, 1.0]
    assert pixel_to_unit(31.5, 64) == 0.0
    px = np.array([[0.0, 63.0], [12.25, 40.5]])
    assert np.allclose(unit_to_pixel(pixel_to_unit(px, 64), 64), px)
    t = unit_to_pixel(torch.tensor([[-1.0, 1.0]]), 32)
    assert isinstance(t, torch.Tensor) and t.tolist() == [[-0.5, 31.5]]


def test_hidden_pixels_take_their_neighbour_and_an_unseen_target_has_no_anchor():
    px = np.array([[np.nan, np.nan], [1, 2], [np.nan, np.nan], [3, 4], [np.nan, np.nan], [np.nan, np.nan]],
                  np.float32)
    ep = np.array([0, 0, 0, 0, 1, 1])
    out, have = filled_pixels(px, ep)
    np.testing.assert_array_equal(out[:4], [[1, 2], [1, 2], [1, 2], [3, 4]])  # first after, then last before
    np.testing.assert_array_equal(have, [True] * 4 + [False] * 2)


def test_needs_the_expert_to_read_the_offset():
    with pytest.raises(ValueError, match="wrist_targets='target' needs expert_target"):
        make_config("tiny", **VARIANTS["musevla"], wrist_targets="target")


@pytest.fixture(scope="module")
def loaded(thermal_demos):
    cfg = _cfg()
    data, _, ds = prepare(thermal_demos, cfg, None, val_fraction=0.0)
    ds.close()
    return cfg, data


def test_labels_are_the_plan_from_the_target_point(loaded):
    """x, y: the expert's clean plan minus the table point of the row's target pixel; z and the angles minus
    the commanded pose; fingers as they are."""
    cfg, data = loaded
    idx = data.train_idx[::7]
    lab = chunk_targets(cfg, data, idx)
    plan = data.plan[idx]
    anchor = pixel_anchor(data.arrays["target_px"][idx], cfg.image_size)
    seen = np.isfinite(anchor).all(1)
    assert seen.mean() > 0.9
    np.testing.assert_allclose(lab[seen, :, :2], plan[seen, :, :2] - anchor[seen, None], atol=1e-5)
    np.testing.assert_allclose(lab[..., 2:6], plan[..., 2:6] - data.arrays["wrist_target"][idx, None, 2:6],
                               atol=1e-5)
    np.testing.assert_array_equal(lab[..., 6:], plan[..., 6:])


def _chunk(m, b, offset=None):
    cache, sn = m.encode_prefix(b["rgb"][:1], b["instr_ids"][:1, b["instr_valid"][0]], b["state"][:1])
    cache = m.teacher_force(cache, b["gen_ids"][0][b["gen_valid"][0]].tolist())
    return m.act_chunk(cache, b["sensor_imgs"][:1], b["sensor_types"][:1], sn,
                       generator=torch.Generator().manual_seed(0), target_offset=offset)


def test_the_chunk_moves_with_the_estimate_even_when_the_expert_ignores_it(loaded):
    """At the offset embedding's zero init the expert's output does not depend on the estimate, and still a
    moved estimate moves every wrist x, y of the chunk by exactly its table point's move, and nothing else."""
    cfg, data = loaded
    torch.manual_seed(0)
    m = MuseVLAModel(cfg).eval()
    set_normalisation(m, data)
    with torch.no_grad():
        for lin in (m.expert.out, m.expert.ada):
            lin.weight.normal_(0, 0.2)
    b = make_batch(cfg, data, data.train_idx[:2], np.random.default_rng(0), augment=False)
    d = torch.tensor([[0.1, -0.05]])
    before, after = _chunk(m, b), _chunk(m, b, d)
    cache, _ = m.encode_prefix(b["rgb"][:1], b["instr_ids"][:1, b["instr_valid"][0]], b["state"][:1])
    cache = m.teacher_force(cache, b["gen_ids"][0][b["gen_valid"][0]].tolist())
    est = m.expert_target(m.cognition(cache, b["sensor_imgs"][:1], b["sensor_types"][:1]))
    move = m.target_anchor(est + d) - m.target_anchor(est)
    assert move.abs().max() > 0.02  # 0.1 of the half-image is a few cm on the table
    torch.testing.assert_close(after[:, :2] - before[:, :2], move.expand(cfg.chunk, 2))
    torch.testing.assert_close(after[:, 2:], before[:, 2:])
    # once the embedding is live the expert's own output reads the offset too
    with torch.no_grad():
        m.expert.cond_target[2].weight.normal_(0, 0.5)
    live_before, live_after = _chunk(m, b), _chunk(m, b, d)
    assert (live_after[:, 2:] - live_before[:, 2:]).abs().max() > 1e-3


def test_training_reads_the_true_point_and_skips_rows_with_none(loaded):
    """The training expert is handed the commanded wrist's offset from the demo's own target point, and rows
    of an episode that never shows its target train no action term."""
    cfg, data = loaded
    idx = data.train_idx[:4]
    b = make_batch(cfg, data, idx, np.random.default_rng(0), augment=True)
    torch.testing.assert_close(b["anchor"], torch.from_numpy(data.anchor[idx]))
    m = MuseVLAModel(cfg)
    want = (b["state"][:, STATE_DIM - 6:STATE_DIM - 4] - b["anchor"]) / ANCHOR_SCALE
    torch.testing.assert_close(m.anchor_offset(b["state"], b["anchor"]), want)
    saved = data.anchor_ok.copy()
    try:
        data.anchor_ok[idx[:2]] = False
        b = make_batch(cfg, data, idx, np.random.default_rng(0), augment=False)
        assert b["action_valid"].tolist() == [False, False, True, True]
    finally:
        data.anchor_ok[:] = saved


def test_the_policy_adds_the_commanded_pose_to_z_and_the_angles_only():
    pol = MuseVLAPolicy(_cfg())
    pol.wrist_cmd = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    chunk = np.arange(2 * 18, dtype=np.float32).reshape(2, 18) / 100
    out = pol.world_targets(chunk, np.zeros(36))
    np.testing.assert_allclose(out[:, :2], chunk[:, :2], atol=1e-7)
    np.testing.assert_allclose(out[:, 2:6], chunk[:, 2:6] + pol.wrist_cmd[2:6], atol=1e-7)
    np.testing.assert_allclose(out[:, 6:], chunk[:, 6:], atol=1e-7)


def test_snap_takes_the_centre_of_the_region_nearest_the_estimate():
    """Two blobs: an estimate between them, nearer the right one, lands on the right one's centroid; inside a
    blob, on that blob's; an empty mask leaves the estimate where it was. Diagonal pixels join a region."""
    from policies.musevla.anchor import snap_pixel

    m = np.zeros((16, 16), bool)
    m[2:5, 2:5] = True  # centre (3, 3)
    m[8:12, 10:14] = True  # centre (11.5, 9.5)
    m[12, 14] = True  # joins the second region diagonally
    right = m[8:13, 10:15]
    cx = np.nonzero(right)[1].mean() + 10
    cy = np.nonzero(right)[0].mean() + 8
    np.testing.assert_allclose(snap_pixel([8.0, 8.0], m), [cx, cy], atol=1e-5)
    np.testing.assert_allclose(snap_pixel([2.2, 4.0], m), [3.0, 3.0], atol=1e-5)
    np.testing.assert_allclose(snap_pixel([5.5, 6.5], np.zeros((16, 16), bool)), [5.5, 6.5])
    with pytest.raises(ValueError, match="mask must be"):
        snap_pixel([1, 1], np.zeros((2, 2, 2, 2), bool))


def test_snap_to_instances_keeps_touching_objects_apart():
    """Two objects touching in the image are one region of the union mask, and the union's centroid lies
    between them; given one mask per object the snap lands on the nearer object's own centre."""
    from policies.musevla.anchor import snap_pixel

    a = np.zeros((16, 16), bool)
    b = np.zeros((16, 16), bool)
    a[4:8, 2:8] = True  # centre (4.5, 5.5)
    b[4:8, 8:14] = True  # centre (10.5, 5.5), sharing an edge with a
    np.testing.assert_allclose(snap_pixel([9.0, 5.0], a | b), [7.5, 5.5], atol=1e-5)  # between them
    np.testing.assert_allclose(snap_pixel([9.0, 5.0], np.stack([a, b])), [10.5, 5.5], atol=1e-5)
    np.testing.assert_allclose(snap_pixel([3.0, 5.0], np.stack([a, b, np.zeros_like(a)])), [4.5, 5.5], atol=1e-5)
    np.testing.assert_allclose(snap_pixel([3.0, 5.0], np.zeros((0, 16, 16), bool)), [3.0, 5.0])


def test_snapping_needs_the_target_frame_and_acting_may_set_it_on_a_checkpoint(tmp_path):
    """anchor_snap is refused without the target frame. ``policies.musevla.acting`` writes a checkpoint that
    differs from its source in the acting field alone, and refuses a field the weights were trained with."""
    from policies.checkpoint import read_checkpoint, save_checkpoint
    from policies.musevla.acting import with_acting

    with pytest.raises(ValueError, match="anchor_snap needs wrist_targets"):
        make_config("tiny", **VARIANTS["musevla"], anchor_snap=True)
    pol = MuseVLAPolicy(_cfg())
    src = save_checkpoint(tmp_path / "src", "musevla", pol.cfg.to_dict(), pol.model.state_dict(),
                          tokenizer_json=pol.tokenizer_json())
    out = with_acting(src, tmp_path / "snap", {"anchor_snap": True})
    a, b = read_checkpoint(src), read_checkpoint(out)
    assert b.config["anchor_snap"] is True and a.config["anchor_snap"] is False
    assert {k: v for k, v in a.config.items() if k != "anchor_snap"} == \
        {k: v for k, v in b.config.items() if k != "anchor_snap"}
    assert all(torch.equal(a.tensors[k], b.tensors[k]) for k in a.tensors) and a.tensors.keys() == b.tensors.keys()
    with pytest.raises(ValueError, match="lr: not an acting setting"):
        with_acting(src, tmp_path / "bad", {"lr": 1.0})
    with pytest.raises(ValueError, match="is --from"):
        with_acting(src, src, {"anchor_snap": True})


def test_the_policy_snaps_the_estimate_to_its_grounding_mask():
    """With anchor_snap the policy's snap function takes the estimate to the mask region's centre, in the
    aux head's [-1, 1] units; without the switch or a mask there is none."""
    pol = MuseVLAPolicy(_cfg(anchor_snap=True))
    pol._mask = None
    assert pol.anchor_fn() is None
    n = pol.cfg.image_size
    m = np.zeros((n, n), bool)
    m[n - 6:n - 2, 2:6] = True  # centre (3.5, n - 4.5) px
    pol._mask = m
    out = pol.anchor_fn()(torch.tensor([[0.0, 0.0]]))
    np.testing.assert_allclose(out.numpy(), [[(3.5 + 0.5) / n * 2 - 1, (n - 4.5 + 0.5) / n * 2 - 1]], atol=1e-6)
    assert MuseVLAPolicy(_cfg()).anchor_fn() is None


def test_target_start_takes_the_stage_s_first_visible_pixel():
    from policies.musevla.anchor import stage_start_pixels

    px = np.array([[np.nan, np.nan], [1, 2], [5, 5], [7, 7], [np.nan, np.nan], [3, 3], [9, 9]], np.float32)
    ep = np.array([0, 0, 0, 0, 1, 1, 2])
    st = np.array([0, 0, 0, 1, 0, 0, 0])
    out, have = stage_start_pixels(px, ep, st)
    np.testing.assert_array_equal(out, [[1, 2]] * 3 + [[7, 7], [3, 3], [3, 3], [9, 9]])
    assert have.all()
    out, have = stage_start_pixels(px[[4]], ep[[4]], st[[4]])
    assert not have.any()


def test_target_start_labels_and_the_policy_keeps_the_stage_s_first_estimate(thermal_demos):
    """Training: every row's x, y labels are from its stage's first target point. Acting: the first chunk of
    a stage fixes the estimate, later chunks of the stage get it back whatever they estimate, and a new
    (token, description) starts afresh."""
    cfg = _cfg(wrist_targets="target_start")
    data, _, ds = prepare(thermal_demos, cfg, None, val_fraction=0.0)
    ds.close()
    a = data.arrays
    i = data.train_idx[0]
    rows = np.flatnonzero((a["episode"] == a["episode"][i]) & (a["stage"] == a["stage"][i]))
    assert len(np.unique(data.anchor[rows], axis=0)) == 1
    lab = chunk_targets(cfg, data, rows[-3:])
    np.testing.assert_allclose(lab[..., :2], data.plan[rows[-3:], :, :2] - data.anchor[rows[0]], atol=1e-5)
    pol = MuseVLAPolicy(cfg)
    f = pol.anchor_fn(("<Thermal>", "the cans"))
    first = f(torch.tensor([[0.1, 0.2]]))
    torch.testing.assert_close(first, torch.tensor([[0.1, 0.2]]))
    torch.testing.assert_close(pol.anchor_fn(("<Thermal>", "the cans"))(torch.tensor([[-0.5, 0.5]])), first)
    fresh = pol.anchor_fn(("<Thermal>", "the basket"))(torch.tensor([[-0.5, 0.5]]))
    torch.testing.assert_close(fresh, torch.tensor([[-0.5, 0.5]]))


def test_an_rgb_row_that_describes_its_target_snaps_to_the_mask_of_its_own_words(thermal_demos):
    """describe_target: a row without a grounded image (here sensor_input "none") trains and generates the
    token and description as text, reads no sensor, and with anchor_snap snaps to the segmenter's mask of its
    description; without the switch it has no description, so no mask and no snap."""
    rgb_kw = dict(VARIANTS["musevla-rgb"], expert_target=True, wrist_targets="target", chunk_labels="plan")
    plain = make_config("tiny", **rgb_kw, anchor_snap=True)
    cfg = make_config("tiny", **rgb_kw, anchor_snap=True, describe_target=True)
    assert not plain.generates_description and cfg.generates_token and cfg.generates_description
    data, tok, ds = prepare(thermal_demos, cfg, None, val_fraction=0.0)
    ds.close()
    from policies.musevla.tokenizer import EOS, SENSOR_IDS, SEP

    rows = data.gen_ids[:50].tolist()
    assert all(r[0] == SEP and r[1] in SENSOR_IDS.values() for r in rows)
    words = {tok.decode(r[2:r.index(EOS)]) for r in rows}  # <sep> <token> description... <eos>
    assert any("can" in w or "bottle" in w for w in words), words

    n = cfg.image_size
    seen = []

    class Tools:
        def segment(self, text):
            seen.append(text)
            m = np.zeros((n, n), bool)
            m[2:6, 2:6] = True
            return m

        def read(self, sensor):
            raise AssertionError("an RGB row reads no sensor")

    rgb = np.zeros((n, n, 3), np.uint8)
    for c, expect in ((cfg, ["the cans"]), (plain, [])):
        pol = MuseVLAPolicy(c)
        pol.reset("Pick up the hot can and place it into the basket.", Tools())
        seen.clear()
        pol._sensor_input(rgb, "<Thermal>" if c.generates_token else None, "the cans" if c.generates_description else None)
        assert seen == expect
        assert (pol.anchor_fn() is not None) == bool(expect)
