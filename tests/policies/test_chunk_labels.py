"""Training on the expert's plan (chunk_labels="plan", issue 28 item 1): the labels are the file's plans in
the config's frame, a file without plans is refused with what to do, and `muse-bench train --set` takes a
recipe lever as a usage-checked override."""

from __future__ import annotations

import numpy as np
import pytest

import muse_envs  # noqa: F401
from benchmarks.collect import collect
from muse_envs.episodes.demos import DemoDataset
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.train import absolute_targets, chunk_targets, main, prepare, wrist_ranges

ENV = "MuseEnvs/PickPlace-v0"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("labels")
    plans, plain = root / "plans.h5", root / "plain.h5"
    collect([ENV], 1, plans, image_size=32, noise=0.3, progress=False, plan_chunk=4)
    collect([ENV], 1, plain, image_size=32, noise=0.3, progress=False)
    return plans, plain


@pytest.mark.parametrize("frame", ["absolute", "relative"])
def test_plan_labels_are_the_files_plans_in_the_configs_frame(files, frame):
    plans, _ = files
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"], chunk_labels="plan", wrist_targets=frame)
    data, _, ds = prepare(plans, cfg, None, val_fraction=0.0)
    ds.close()
    idx = np.arange(len(data.actions))
    got = chunk_targets(cfg, data, idx)
    with DemoDataset(plans) as d:
        a = d.load_all(["expert_plan", "wrist_target", "expert_action"])
    want = a["expert_plan"][:, :cfg.chunk].copy()
    if frame == "relative":
        want[..., :6] -= a["wrist_target"][:, None]
    np.testing.assert_allclose(got, want, atol=1e-6)
    # step 0 is the same label either way; later steps differ from the executed (noisy) path's
    path_cfg = make_config("tiny", **VARIANTS["musevla-rgb"], wrist_targets=frame)
    path = chunk_targets(path_cfg, data, idx)
    np.testing.assert_allclose(got[:, 0], path[:, 0], atol=1e-6)
    assert np.abs(got[:, -1, :3] - path[:, -1, :3]).mean() > 1e-3
    lo, hi = wrist_ranges()
    np.testing.assert_allclose(a["expert_plan"][:, 0], absolute_targets(a["wrist_target"], a["expert_action"], lo, hi),
                               atol=1e-6)


def test_a_file_without_plans_is_refused_with_what_to_do(files):
    _, plain = files
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"], chunk_labels="plan")
    with pytest.raises(ValueError, match="no expert plans; chunk_labels='plan' needs 4 .*--plan-chunk 4"):
        prepare(plain, cfg, None)
    with pytest.raises(ValueError, match="chunk_labels must be one of"):
        make_config("tiny", chunk_labels="future")


def test_train_set_overrides_are_checked_before_anything_loads(files, tmp_path, capsys):
    plans, _ = files
    base = ["--policy", "musevla-rgb", "--config", "tiny", "--data", str(plans), "--out", str(tmp_path / "r")]
    for bad, why in ((["--set", "no_such=1"], "expected KEY=VALUE with KEY one of"),
                     (["--set", "chunk_labels=future"], "chunk_labels must be one of"),
                     (["--set", "chunk"], "expected KEY=VALUE")):
        with pytest.raises(SystemExit) as e:
            main(base + bad)
        assert e.value.code == 2 and why in capsys.readouterr().err
    main(base + ["--steps", "2", "--set", "chunk_labels=plan", "batch_size=4"])
    from policies.checkpoint import read_checkpoint

    cfg = read_checkpoint(tmp_path / "r").config
    assert cfg["chunk_labels"] == "plan" and cfg["batch_size"] == 4 and cfg["steps"] == 2


def test_positions_state_hides_the_last_action_and_measured_offsets_round_trip(files):
    """state_input="positions" leaves nothing of the motion in the state (velocities zero, the measured wrist
    pose where the commanded one was); wrist_targets="measured" labels offsets from the measured wrist pose,
    and the policy adds that pose back: a planner that returns the labels executes the file's targets."""
    import torch

    import policies
    from policies.musevla.policy import state_vector

    plans, _ = files
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"], chunk_labels="plan", wrist_targets="measured",
                      state_input="positions")
    data, tok, ds = prepare(plans, cfg, None, val_fraction=0.0)
    ds.close()
    a = data.arrays
    np.testing.assert_array_equal(data.state[:, 18:36], 0.0)
    np.testing.assert_array_equal(data.state[:, 36:], a["proprio"][:, :6])
    full = state_vector(make_config("tiny"), a["proprio"], a["wrist_target"])
    np.testing.assert_array_equal(full, np.concatenate([a["proprio"], a["wrist_target"]], 1))
    novel = state_vector(make_config("tiny", state_input="no_velocity"), a["proprio"], a["wrist_target"])
    np.testing.assert_array_equal(novel[:, 18:36], 0.0)
    np.testing.assert_array_equal(novel[:, 36:], a["wrist_target"])
    i = 5
    labels = chunk_targets(cfg, data, np.array([i]))[0]
    pol = policies.make("musevla", variant="musevla-rgb", preset="tiny", chunk_labels="plan",
                        wrist_targets="measured", state_input="positions")
    pol.model.act_chunk = lambda *args, **kw: torch.from_numpy(labels.copy())
    pol.reset("x", None)
    pol.wrist_cmd = a["wrist_target"][i].astype(np.float64)
    pol._plan({"rgb": a["rgb"][i], "proprio": a["proprio"][i], "instruction": "x"})
    np.testing.assert_allclose(np.stack(pol.queue), data.plan[i, :cfg.exec_steps], atol=1e-5)
