"""The wrist-target parameterisation (issue 18 item 3): ``wrist_targets="relative"`` chunks are offsets from
the commanded pose at planning time, in the labels, the normalisation and ``act``; checkpoints written before
the switch (no key in config.json) load as "absolute" and act exactly as they did; the shipped checkpoints
(all "relative" since the issue 18 suite) act as recorded."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import policies
from benchmarks.collect import collect
from policies.checkpoint import read_checkpoint
from policies.musevla.config import VARIANTS, MuseVLAConfig, make_config
from policies.musevla.model import MuseVLAModel
from policies.musevla.policy import WRIST_SCALE, MuseVLAPolicy
from policies.musevla.train import chunk_targets, make_batch, prepare, set_normalisation

ROOT = Path(__file__).resolve().parents[2] / "assets" / "checkpoints"
REFERENCE = Path(__file__).parent / "shipped_actions_reference.json"
REFERENCE_VARIANTS = ("musevla", "musevla-raw", "musevla-rgb", "pi05-rgb")
ROLLOUT_STEPS = 12  # two chunks at exec_steps 8
INSTRUCTION = "pick up the can and put it in the basket"


class FakeTools:
    """Deterministic sensor tools: fixed heatmaps in physical units, a grounded image from the frame."""

    def __init__(self, rgb: np.ndarray):
        self.rgb = rgb
        H, W = rgb.shape[:2]
        ys, xs = np.mgrid[0:H, 0:W]
        self.heat = {"thermal": (20 + 30 * np.exp(-((xs - 20) ** 2 + (ys - 30) ** 2) / 60.0)).astype(np.float32),
                     "acoustic": (30 + 0.5 * xs).astype(np.float32),
                     "mmwave": (-40 + 0.3 * ys).astype(np.float32)}

    def read(self, sensor: str) -> np.ndarray:
        return self.heat[sensor]

    def grounded_image(self, sensor: str, description: str) -> np.ndarray:
        from muse_envs.perception import grounded_image
        from muse_envs.sensors.colormap import colorize

        mask = np.zeros(self.rgb.shape[:2], bool)
        mask[16:40, 10:30] = True
        return grounded_image(self.rgb, mask, colorize(sensor, self.heat[sensor]))


def synthetic_obs(step: int, size: int) -> dict:
    rng = np.random.default_rng(1000 + step)
    return {"rgb": rng.integers(0, 256, (size, size, 3), dtype=np.uint8),
            "proprio": (0.1 * rng.standard_normal(36)).astype(np.float32), "instruction": INSTRUCTION}


def shipped_rollout(variant: str) -> np.ndarray:
    """(ROLLOUT_STEPS, 18) actions of a shipped checkpoint on fixed synthetic observations (no env: the
    reference must not move when the simulator does)."""
    torch.set_num_threads(1)
    return rollout(ROOT / variant, ROLLOUT_STEPS)


def rollout(folder: Path, steps: int) -> np.ndarray:
    """(steps, 18) actions of the checkpoint in ``folder`` on the fixed synthetic observations, reseeded."""
    policy = policies.load(folder)
    size = policy.cfg.image_size
    obs = synthetic_obs(0, size)
    policy.reseed(0)
    policy.reset(INSTRUCTION, FakeTools(obs["rgb"]))
    out = []
    for t in range(steps):
        obs = synthetic_obs(t, size)
        policy.tools.rgb = obs["rgb"]
        out.append(policy.act(obs))
    return np.stack(out)


@pytest.mark.parametrize("variant", REFERENCE_VARIANTS)
def test_shipped_checkpoints_are_relative_and_act_as_recorded(variant):
    """The shipped suite (issue 18 item 9) records ``wrist_targets="relative"``; its actions over a two-chunk
    rollout equal the ones recorded when it was shipped (commit 7f88520's code, in
    shipped_actions_reference.json beside this file), so a code change that moves them shows here."""
    assert read_checkpoint(ROOT / variant).config["wrist_targets"] == "relative"
    assert policies.load(ROOT / variant).cfg.wrist_targets == "relative"
    ref = np.asarray(json.loads(REFERENCE.read_text())[variant], dtype=np.float32)
    got = shipped_rollout(variant)
    # same code path, same kernels, one thread: equal up to float32 summation noise amplified by the
    # delta conversion ((target - cmd) / 0.02 m), far below any behaviour change
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-5)


def test_a_checkpoint_from_before_the_switch_loads_as_absolute_and_acts_as_one(tmp_path):
    """A config.json without ``wrist_targets`` (every checkpoint written before item 3) is read as
    "absolute": the same weights act exactly as with the key set to "absolute", and not as "relative"."""
    torch.manual_seed(0)
    pol = MuseVLAPolicy(preset="tiny", variant="musevla", wrist_targets="absolute")
    pol.save(tmp_path / "absolute", train_log=[], data_hash="test")

    def copy_with(name: str, edit) -> Path:
        """The saved checkpoint copied to ``name`` with its config.json's ``config`` edited in place."""
        dst = tmp_path / name
        dst.mkdir()
        for f in (tmp_path / "absolute").iterdir():
            (dst / f.name).write_bytes(f.read_bytes())
        d = json.loads((dst / "config.json").read_text())
        edit(d["config"])
        (dst / "config.json").write_text(json.dumps(d))
        return dst

    old = copy_with("old", lambda c: c.pop("wrist_targets"))
    relative = copy_with("relative", lambda c: c.update(wrist_targets="relative"))
    assert "wrist_targets" not in read_checkpoint(old).config
    assert policies.load(old).cfg.wrist_targets == "absolute"
    steps = 2 * pol.cfg.exec_steps
    got, ref, other = rollout(old, steps), rollout(tmp_path / "absolute", steps), rollout(relative, steps)
    np.testing.assert_array_equal(got, ref)
    assert np.abs(got - other).max() > 1e-3  # the key matters: a relative reading would move the wrist


def test_a_missing_key_means_absolute_and_a_bad_value_is_refused():
    d = make_config("tiny").to_dict()
    del d["wrist_targets"]
    assert MuseVLAConfig.from_dict(d).wrist_targets == "absolute"
    with pytest.raises(ValueError, match="wrist_targets"):
        make_config("tiny", wrist_targets="delta")


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.h5"
    collect(["MuseEnvs/PickPlace-v0"], 2, path, image_size=32, noise=0.2, progress=False)
    return path


def test_relative_labels_are_the_absolute_ones_minus_the_commanded_pose(demos):
    cfg_a = make_config("tiny", **VARIANTS["musevla-rgb"])
    cfg_r = make_config("tiny", **VARIANTS["musevla-rgb"], wrist_targets="relative")
    data, _, ds = prepare(demos, cfg_a, None)
    ds.close()
    idx = data.train_idx[::7]
    ba = make_batch(cfg_a, data, idx, np.random.default_rng(0), augment=False)
    br = make_batch(cfg_r, data, idx, np.random.default_rng(0), augment=False)
    cmd = torch.from_numpy(data.arrays["wrist_target"][idx])[:, None]
    torch.testing.assert_close(br["actions"][..., :6], ba["actions"][..., :6] - cmd, rtol=0, atol=1e-6)
    torch.testing.assert_close(br["actions"][..., 6:], ba["actions"][..., 6:], rtol=0, atol=0)
    # the first chunk step of a relative label is one clipped clean action: within one step's limit
    assert (br["actions"][:, 0, :6].abs() <= torch.from_numpy(WRIST_SCALE).float() + 1e-6).all()
    # normalisation statistics come from the relative chunks of the training split and cover them
    m = MuseVLAModel(cfg_r)
    set_normalisation(m, data)
    n = m.norm_actions(torch.from_numpy(chunk_targets(cfg_r, data, data.train_idx)))
    assert n.min() >= -1.0 and n.max() <= 1.0 and n.min() < -0.9 and n.max() > 0.9


@pytest.mark.parametrize("frame", ["absolute", "relative"])
def test_act_turns_the_chunk_into_the_same_deltas_in_either_frame(frame):
    """A chunk that says "stay at the commanded pose" gives zero wrist actions in both frames: the
    relative one adds the commanded pose at planning time back before the delta conversion."""
    policy = policies.make("musevla", variant="musevla-rgb", preset="tiny", wrist_targets=frame)
    m = policy.model
    m.act_lo.fill_(-2.0)
    m.act_hi.fill_(2.0)
    fingers = np.linspace(-0.5, 0.5, 12)

    def hold(cache, imgs, types, state_n, generator=None):
        wrist = np.zeros(6) if frame == "relative" else policy.wrist_cmd
        a = np.concatenate([wrist, fingers])
        return torch.from_numpy(np.tile(a, (policy.cfg.chunk, 1))).float()

    m.act_chunk = hold
    obs = synthetic_obs(0, policy.cfg.image_size)
    policy.reset(INSTRUCTION, FakeTools(obs["rgb"]))
    policy.wrist_cmd = policy.wrist_cmd + np.array([0.01, -0.02, 0.03, 0.1, 0.0, -0.1])  # not the home pose
    for _ in range(2 * policy.cfg.exec_steps):
        a = policy.act(obs)
        np.testing.assert_allclose(a[:6], 0.0, atol=1e-5)
        np.testing.assert_allclose(a[6:], fingers, atol=1e-6)
