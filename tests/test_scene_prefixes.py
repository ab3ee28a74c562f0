"""Scene prefixes (``muse-bench collect --prefix-steps``, issue 28): the first P steps of every seed, kept
whatever the outcome, are exactly the first P steps the full demo of that seed records (frames, states and
the expert's plans), marked as prefixes in the file; training takes them with plan labels only, and a resumed
collection adds none twice."""

from __future__ import annotations

import numpy as np
import pytest

import muse_envs  # noqa: F401
from benchmarks.collect import collect, main
from muse_envs.episodes.demos import DemoDataset
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.train import chunk_targets, prepare

ENV = "MuseEnvs/PickPlace-v0"
KEYS = ["rgb", "proprio", "wrist_target", "expert_action", "action", "expert_plan", "target_px", "mask"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("prefix")
    full, pre = root / "full.h5", root / "prefix.h5"
    collect([ENV], 1, full, image_size=32, noise=0.3, progress=False, plan_chunk=4)
    collect([ENV], 2, pre, image_size=32, noise=0.3, progress=False, plan_chunk=4, prefix_steps=3)
    return full, pre


def test_a_prefix_is_the_full_demos_first_steps_and_is_marked(files):
    full, pre = files
    with DemoDataset(full) as f, DemoDataset(pre) as p:
        assert [e.prefix_steps for e in f.episodes] == [0]
        assert [(e.seed, e.steps, e.prefix_steps, e.task_success) for e in p.episodes] == [
            (100000, 3, 3, False), (100001, 3, 3, False)]  # every seed kept, cut on purpose
        assert f.episodes[0].task_success and f.episodes[0].steps > 3
        a, b = f.read_episode(0, KEYS), p.read_episode(0, KEYS)
        for k in KEYS:
            np.testing.assert_array_equal(b[k], a[k][:3], err_msg=k)


def test_prefixes_train_on_plan_labels_only(files):
    _, pre = files
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"], chunk_labels="plan")
    data, _, ds = prepare(pre, cfg, None, val_fraction=0.0)
    ds.close()
    with DemoDataset(pre) as d:
        plans = d.load_all(["expert_plan"])["expert_plan"]
    np.testing.assert_allclose(chunk_targets(cfg, data, np.arange(len(data.actions))), plans[:, :cfg.chunk])
    with pytest.raises(ValueError, match="holds 2 scene prefixes .*chunk_labels='plan'"):
        prepare(pre, make_config("tiny", **VARIANTS["musevla-rgb"]), None)


def test_a_resumed_prefix_collection_adds_nothing_and_bad_settings_are_refused(files, tmp_path, capsys):
    _, pre = files
    collect([ENV], 2, pre, image_size=32, noise=0.3, progress=False, plan_chunk=4, prefix_steps=3)
    with DemoDataset(pre) as p:
        assert len(p.episodes) == 2
    with pytest.raises(ValueError, match="prefix_steps needs plan_chunk >= 1"):
        collect([ENV], 1, tmp_path / "x.h5", image_size=32, progress=False, prefix_steps=3)
    with pytest.raises(SystemExit) as e:
        main(["--ids", ENV, "--episodes", "1", "--prefix-steps", "3", "--plan-chunk", "0", "--out",
              str(tmp_path / "y.h5")])
    assert e.value.code == 2 and "--prefix-steps needs --plan-chunk >= 1" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists() and not (tmp_path / "y.h5").exists()
