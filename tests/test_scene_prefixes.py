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


def test_path_labels_refuse_only_the_prefixes_among_the_episodes_that_train(tmp_path):
    """An --ids selection that leaves a file's prefixes out trains with path labels; one that takes them in
    is refused, as is the whole file."""
    from types import SimpleNamespace

    from policies.musevla.train import _check_plans

    ds = SimpleNamespace(episodes=[SimpleNamespace(prefix_steps=0), SimpleNamespace(prefix_steps=3),
                                   SimpleNamespace(prefix_steps=0)], plan_chunk=4)
    path_cfg = make_config("tiny", **VARIANTS["musevla-rgb"])
    _check_plans(tmp_path / "f.h5", ds, path_cfg, [0, 2])  # the demos alone
    for eps in ([0, 1], None):
        with pytest.raises(ValueError, match="holds 1 scene prefixes"):
            _check_plans(tmp_path / "f.h5", ds, path_cfg, eps)
    _check_plans(tmp_path / "f.h5", ds, make_config("tiny", **VARIANTS["musevla-rgb"], chunk_labels="plan"), None)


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


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """One full demo and two scene prefixes of other seeds in one file."""
    path = tmp_path_factory.mktemp("mixed") / "mixed.h5"
    collect([ENV], 1, path, image_size=32, noise=0.3, progress=False, plan_chunk=4)
    collect([ENV], 2, path, image_size=32, noise=0.3, progress=False, plan_chunk=4, prefix_steps=3,
            seed_offset=600000)
    return path


def test_choice_rows_draw_prefixes_on_top_of_the_demo_rows_and_train_no_action_on_them(mixed):
    import torch

    from policies.musevla.policy import MuseVLAPolicy
    from policies.musevla.train import batch_rows, make_batch, set_normalisation

    plain = make_config("tiny", **VARIANTS["musevla"], chunk_labels="plan")
    d0, _, ds = prepare(mixed, plain, None, val_fraction=0.0)
    ds.close()
    everything = np.arange(len(d0.actions))
    # choice_rows 0: prefixes are ordinary rows (one episode always goes to validation)
    np.testing.assert_array_equal(np.sort(np.concatenate([d0.train_idx, d0.val_idx])), everything)
    assert d0.choice_idx is None and len(d0.val_idx) == 3  # seed 0 puts a prefix there, the demo trains
    cfg = make_config("tiny", **VARIANTS["musevla"], chunk_labels="plan", choice_rows=3)
    data, tok, ds = prepare(mixed, cfg, None, val_fraction=0.0)
    with DemoDataset(mixed) as d:
        n_full = d.episodes[0].steps
        assert [e.prefix_steps for e in d.episodes] == [0, 3, 3]
    ds.close()
    np.testing.assert_array_equal(data.train_idx, np.arange(n_full))
    np.testing.assert_array_equal(data.choice_idx, np.setdiff1d(np.arange(n_full, n_full + 6), data.val_idx))
    assert len(data.choice_idx) == 3 and data.choice_only.sum() == 6  # the validation prefix trains no action
    rows = batch_rows(data, 8, np.random.default_rng(0), 0.5, cfg.choice_rows)
    assert len(rows) == 11 and np.all(rows[:8] < n_full) and np.all(rows[8:] >= n_full)
    policy = MuseVLAPolicy(cfg, tokenizer=tok)
    set_normalisation(policy.model, data)
    batch = make_batch(cfg, data, rows, np.random.default_rng(1), augment=False)
    np.testing.assert_array_equal(batch["action_valid"].numpy(), rows < n_full)
    bad = dict(batch, actions=batch["actions"].clone())
    bad["actions"][8:] = 1e3  # labels the action loss must never see

    def terms(b):
        torch.manual_seed(0)
        return {k: float(t.detach()) for k, (_, t) in policy.model.loss_terms(b).items()}

    good, worse = terms(batch), terms(bad)
    assert good["action"] == worse["action"] and good["aux"] == worse["aux"]
    no_choice = terms(dict(batch, action_valid=torch.ones(11, dtype=torch.bool)))
    assert no_choice["action"] != good["action"]  # the mask is what keeps them out
    with pytest.raises(ValueError, match="choice_rows=3 needs scene prefixes"):
        full_only = mixed.parent / "full_only.h5"
        collect([ENV], 1, full_only, image_size=32, noise=0.3, progress=False, plan_chunk=4)
        prepare(full_only, cfg, None)
    with pytest.raises(ValueError, match="choice_rows must be >= 0"):
        make_config("tiny", choice_rows=-1)
