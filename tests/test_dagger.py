"""DAgger data (benchmarks.studies.dagger / collect.record_episode with a policy): the expert labels the states a
policy visits, and recording stops where its label stops being valid."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

import muse_envs  # noqa: F401
import policies
from benchmarks import cli
from benchmarks.collect import label_invalid, record_episode, _upright
from tests.conftest import HoldStill, module_env

ENV = "MuseEnvs/PickPlace-v0"


env = module_env(ENV, sensors="all", image_size=32)


def test_the_expert_as_policy_labels_its_own_actions(env):
    """Driven by the scripted expert itself and never re-planned, every label is the action taken, the
    episode ends done and succeeds: the labelling expert sees exactly what the acting one does."""
    pol = policies.make("scripted", env=env, seed=100_003)
    steps, attrs = record_episode(env, 100_003, policy=pol, replan_every=10_000)
    assert attrs["dagger"] and attrs["cut"] == "done" and attrs["task_success"]
    np.testing.assert_array_equal(steps["expert_action"], steps["action"])


def test_a_still_policy_gets_the_experts_first_moves(env):
    """A policy that holds still gets, at every visited state, the action a fresh expert would take from
    there: with the hand never moving, the same first move as the expert's own demo from that seed."""
    demo, _ = record_episode(env, 100_004, max_steps=1)
    steps, attrs = record_episode(env, 100_004, max_steps=24, policy=HoldStill(), replan_every=8)
    assert attrs["cut"] == "time" and attrs["steps"] == 24 and not attrs["task_success"]
    assert np.abs(steps["action"]).max() == 0.0
    assert np.abs(steps["wrist_target"] - steps["wrist_target"][0]).max() == 0.0  # the hand never moved
    for t in (0, 8, 16):  # each re-plan starts from the same state as the demo's first step
        np.testing.assert_allclose(steps["expert_action"][t], demo["expert_action"][0], atol=1e-6)
    assert np.abs(steps["expert_action"] - steps["action"]).max() > 0.1  # the labels are not what it did


def test_one_labeller_per_episode_follows_the_policy_through_the_grasp(env):
    """With one expert for the episode (replan_every=0) and the acting noise as its waypoint slack, the
    labels follow a noisy expert policy through its grasp: they close the hand exactly where it closes
    (measured 52 % of the steps). A labeller re-planned every 8 steps never leaves its first waypoint, so
    its labels never close (0 % here; 0 % of the 13,173 steps of DAgger round 1, against 54 % of the
    demos' steps): that is why one labeller per episode is the default."""
    pol = policies.make("scripted", env=env, noise=0.1, seed=100_005)
    steps, attrs = record_episode(env, 100_005, policy=pol, replan_every=0, label_slack=0.1)
    closing = steps["expert_action"][:, 6:].mean(axis=1) > 0
    assert attrs["cut"] == "done" and attrs["task_success"]
    assert closing.mean() > 0.3
    assert np.array_equal(closing, steps["action"][:, 6:].mean(axis=1) > 0)
    pol = policies.make("scripted", env=env, noise=0.1, seed=100_005)
    steps, _ = record_episode(env, 100_005, policy=pol, replan_every=8)
    assert not (steps["expert_action"][:, 6:].mean(axis=1) > 0).any()


def test_labels_stop_at_a_topple_or_a_wrong_commit(env):
    u = env.unwrapped
    _, info = env.reset(seed=5)
    up = _upright(u)
    assert up and label_invalid(u, info, up) is None
    drink = next(iter(up))
    a = u._free_qpos[drink]
    u.data.qpos[a + 3:a + 7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]  # lying on its side
    import mujoco
    mujoco.mj_forward(u.model, u.data)
    assert label_invalid(u, info, up) == "topple"
    _, info = env.reset(seed=5)
    up = _upright(u)
    wrong = next(c for c in u.episode.stages[0].candidates if c not in u.episode.stages[0].targets)
    info = {**info, "stage_results": [{**info["stage_results"][0], "committed": wrong}]}
    assert label_invalid(u, info, up) == "wrong commit"


def test_dagger_command_writes_a_demo_file(tmp_path, monkeypatch):
    """``muse-bench dagger`` writes the labelled episodes in the demo format, resumes without repeating a
    seed, and refuses bad arguments with one line."""
    from benchmarks.studies import dagger

    monkeypatch.setattr(policies, "load", lambda folder: HoldStill())
    out = tmp_path / "dagger.h5"
    s = dagger.collect_dagger(tmp_path, [ENV], 2, out, max_steps=5, progress=False)
    assert s[ENV]["episodes"] == 2 and s[ENV]["steps"] == 10 and s[ENV]["cuts"]["time"] == 2
    with h5py.File(out) as f:
        eps = list(f["episodes"].values())
        assert len(eps) == 2 and all(bool(g.attrs["dagger"]) for g in eps)
        assert sorted(int(g.attrs["seed"]) for g in eps) == [300_000, 300_001]
    again = dagger.collect_dagger(tmp_path, [ENV], 3, out, max_steps=5, progress=False)
    assert again[ENV]["episodes"] == 1  # only seed 300002 is new


def test_dagger_files_carry_the_experts_plan_and_match_the_demos_they_extend(tmp_path, monkeypatch):
    """``muse-bench dagger`` records the expert's clean plan from every labelled state by default (as
    ``collect`` does), so a DAgger file trains with chunk_labels="plan": for a policy that holds still the
    executed path never moves, while the plan labels go where the expert would. A DAgger round appended to
    demos of another plan length is refused with what to do, before anything is written."""
    from benchmarks.collect import PLAN_CHUNK
    from benchmarks.studies import dagger
    from muse_envs.episodes.demos import EXPERT_PLAN, DemoDataError

    monkeypatch.setattr(policies, "load", lambda folder: HoldStill())
    out = tmp_path / "dagger.h5"
    s = dagger.collect_dagger(tmp_path, [ENV], 1, out, max_steps=12, progress=False)
    assert s[ENV]["steps"] == 12
    with h5py.File(out) as f:
        assert int(f.attrs["plan_chunk"]) == PLAN_CHUNK
        (g,) = f["episodes"].values()
        plan, cmd = g[EXPERT_PLAN][()], g["wrist_target"][()]
    assert plan.shape == (12, PLAN_CHUNK, 18)
    assert np.abs(cmd - cmd[0]).max() == 0.0  # the path labels would all say: stay
    move = np.linalg.norm(plan[:, 7, :3] - cmd[:, :3], axis=1)
    assert move.min() > 0.01  # the plan's step 7 is more than a centimetre on, from every visited state
    with pytest.raises(DemoDataError, match="plan"):
        dagger.collect_dagger(tmp_path, [ENV], 2, out, max_steps=4, progress=False, plan_chunk=0)
    with h5py.File(out) as f:
        assert len(f["episodes"]) == 1


def test_dagger_workers_roll_out_a_real_checkpoint(tmp_path):
    """With two worker processes (each loading the checkpoint itself) every seed is rolled out once and
    written with its plans by the one writing process."""
    from policies.musevla.policy import MuseVLAPolicy
    from benchmarks.studies import dagger
    from muse_envs.episodes.demos import EXPERT_PLAN

    ckpt = tmp_path / "tiny"
    MuseVLAPolicy(preset="tiny", variant="musevla").save(ckpt, train_log=[], data_hash="test")
    out = tmp_path / "d.h5"
    s = dagger.collect_dagger(ckpt, [ENV], 3, out, max_steps=4, progress=False, workers=2, plan_chunk=4)
    assert s[ENV]["episodes"] == 3 and s[ENV]["steps"] == 12
    with h5py.File(out) as f:
        eps = list(f["episodes"].values())
        assert sorted(int(g.attrs["seed"]) for g in eps) == [300_000, 300_001, 300_002]
        assert all(g[EXPERT_PLAN].shape == (4, 4, 18) for g in eps)


@pytest.mark.parametrize("argv, needle", [
    (["--ids", ENV, "--out", "x.h5"], "--policy"),
    (["--policy", "/nonexistent", "--ids", ENV, "--out", "x.h5"], "no such checkpoint folder"),
    (["--policy", ".", "--ids", "MuseEnvs/Nope-v0", "--out", "x.h5"], "unknown env IDs"),
    (["--policy", ".", "--ids", ENV, "--out", "x.h5", "--seed-offset", "5"], "training seeds"),
    (["--policy", ".", "--ids", ENV, "--out", "x.h5", "--replan-every", "-1"], "must be >= 0"),
    (["--policy", ".", "--ids", ENV, "--out", "x.h5", "--plan-chunk", "-1"], "must be >= 0"),
    (["--policy", ".", "--ids", ENV, "--out", "x.h5", "--workers", "0"], "--workers must be >= 1"),
])
def test_dagger_usage_errors(capsys, argv, needle):
    with pytest.raises(SystemExit) as exc:
        cli.main(["dagger", *argv])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("muse-bench dagger: error:") and needle in last, last
