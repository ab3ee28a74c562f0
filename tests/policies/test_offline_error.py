"""benchmarks.studies.offline_error: the hold-still baseline equals an independent computation from the file, a
policy that plans the expert's chunk scores zero, an untrained one scores worse than holding still."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import torch

import muse_envs  # noqa: F401
import policies
from benchmarks.collect import collect
from benchmarks.studies.offline_error import MIN_MOTION_CM, error_kinds, format_line, main, offline_error, pick_episodes
from policies.musevla.config import VARIANTS, make_config
from policies.musevla.train import prepare, set_normalisation

EVERY = 3


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.h5"
    collect(["MuseEnvs/PickPlace-v0"], 2, path, image_size=32, noise=0.2, progress=False)
    return path


@pytest.fixture(scope="module")
def hand():
    import gymnasium as gym

    env = gym.make("MuseEnvs/PickPlace-v0", image_size=16)
    h = env.unwrapped.hand
    yield h
    env.close()


def _expert_chunks(path, hand, chunk):
    """Independently of the tool: per visited sample (episode order, every EVERY-th step) the commanded pose
    and the clean absolute target chunk, read straight from the HDF5 with the hand's own integration rule."""
    out = []
    with h5py.File(path, "r") as f:
        keys = sorted(f["episodes"])
        for k in [keys[i] for i in pick_episodes(len(keys), 8)]:
            g = f["episodes"][k]
            wt, ea = g["wrist_target"][:].astype(np.float64), g["expert_action"][:].astype(np.float64)
            T = len(wt)
            tgt = np.stack([np.concatenate([hand.integrate_wrist(wt[i], ea[i, :6]), np.clip(ea[i, 6:], -1, 1)])
                            for i in range(T)])
            for t in range(0, T, EVERY):
                out.append((wt[t], tgt[np.minimum(t + np.arange(chunk), T - 1)]))
    return out


def test_hold_still_is_the_commanded_pose_against_the_clean_target(demos, hand):
    policy = policies.make("musevla", variant="musevla-rgb", preset="tiny")
    r = offline_error(policy, demos, every=EVERY)
    e = policy.cfg.exec_steps - 1
    ref = _expert_chunks(demos, hand, policy.cfg.chunk)
    assert r["samples"] == len(ref) and r["episodes"] == 2
    hold0 = np.mean([100 * np.linalg.norm(cmd[:3] - ch[0, :3]) for cmd, ch in ref])
    hold_e = np.mean([100 * np.linalg.norm(cmd[:3] - ch[e, :3]) for cmd, ch in ref])
    yaw0 = np.mean([np.degrees(abs(cmd[3] - ch[0, 3])) for cmd, ch in ref])
    assert r["hold_wrist_cm_step0"] == pytest.approx(hold0, rel=1e-5)
    assert r["hold_wrist_cm_step_last"] == pytest.approx(hold_e, rel=1e-5)
    assert r["hold_yaw_deg_step0"] == pytest.approx(yaw0, rel=1e-5, abs=1e-6)
    # holding still is off by at most one step's motion at step 0 (2 cm per axis), and grows with the step
    assert 0 < hold0 <= 100 * np.sqrt(3) * 0.02 + 1e-6 and hold_e > hold0
    assert "hold" in format_line(r)


@pytest.mark.parametrize("frame", ["absolute", "relative"])
def test_a_perfect_planner_scores_zero_and_an_untrained_one_worse_than_holding_still(demos, hand, frame):
    cfg = make_config("tiny", **VARIANTS["musevla-rgb"], wrist_targets=frame)
    data, tok, ds = prepare(demos, cfg, None)
    ds.close()
    untrained = policies.make("musevla", variant="musevla-rgb", preset="tiny", wrist_targets=frame)
    set_normalisation(untrained.model, data)  # what training starts from
    bad = offline_error(untrained, demos, every=EVERY)

    perfect = policies.make("musevla", variant="musevla-rgb", preset="tiny", wrist_targets=frame)
    visits = iter(_expert_chunks(demos, hand, cfg.chunk))

    def expert_chunk(cache, imgs, types, state_n, generator=None):  # the model's frame: what training labels
        cmd, ch = next(visits)
        ch = ch.copy()
        if frame == "relative":
            ch[:, :6] -= cmd
        return torch.from_numpy(ch).float()

    perfect.model.act_chunk = expert_chunk
    good = offline_error(perfect, demos, every=EVERY)
    for step in ("step0", "step_last"):
        assert good[f"wrist_cm_{step}"] < 1e-3 and good[f"yaw_deg_{step}"] < 1e-3 and good[f"finger_{step}"] < 1e-6
        assert good[f"hold_wrist_cm_{step}"] == bad[f"hold_wrist_cm_{step}"]
    assert good["wrist_cm_step0"] < bad["hold_wrist_cm_step0"] < bad["wrist_cm_step0"]
    # the expert's own chunk moves at the expert's pace, with no error across it or on average
    assert good["wrist_gain_step_last"] == pytest.approx(1.0, abs=1e-4)
    assert good["wrist_cross_cm_step_last"] < 1e-3 and good["wrist_bias_cm_step0"] < 1e-3
    assert good["moving_samples"] > 0 and good["finger_moving_step_last"] < 1e-6


def test_error_kinds_tell_a_lag_from_a_bias_from_scatter():
    rng = np.random.default_rng(0)
    n = 400
    motion = rng.normal(0, 3, (n, 2, 3))  # cm: the expert's motion from the commanded pose
    motion[:5] = 0.0  # standing still: no direction, left out of gain and across
    finger, moving = np.abs(rng.normal(0, 0.1, (n, 2))), np.zeros(n, bool)
    moving[:10] = True
    lag = error_kinds(-0.5 * motion, motion, finger, moving)  # the plan makes half of each move
    assert lag["wrist_gain_step0"] == pytest.approx(0.5) and lag["wrist_cross_cm_step_last"] < 1e-9
    offset = np.zeros((n, 2, 3))
    offset[..., 2] = -2.0  # 2 cm too low everywhere
    bias = error_kinds(offset, motion, finger, moving)
    assert bias["wrist_bias_cm_step0"] == pytest.approx(2.0)
    assert bias["wrist_gain_step0"] == pytest.approx(1.0, abs=0.1)  # a constant offset barely projects on motion
    scatter = error_kinds(rng.normal(0, 2, (n, 2, 3)), motion, finger, moving)
    assert scatter["wrist_bias_cm_step0"] < 0.4 and scatter["wrist_cross_cm_step0"] > 1.5
    assert lag["finger_moving_step0"] == pytest.approx(finger[:10, 0].mean())
    still = error_kinds(np.zeros((3, 2, 3)), np.full((3, 2, 3), MIN_MOTION_CM / 10), finger[:3], np.zeros(3, bool))
    assert np.isnan(still["wrist_gain_step0"]) and np.isnan(still["finger_moving_step0"])


def test_grounded_rows_get_the_true_labels_and_the_file_sensor_image(demos, monkeypatch):
    """MuseVLA plans with the file's token and description (teacher-forced, not generated) and the grounded
    image the live tools would compose from the file's heatmap and mask."""
    from policies.musevla.policy import sensor_images
    from policies.musevla.train import prepare as prep

    policy = policies.make("musevla", variant="musevla", preset="tiny")
    monkeypatch.setattr(policy.model, "generate", lambda *a, **k: pytest.fail("generated instead of given"))
    seen = []
    real = policy.model.act_chunk

    def spy(cache, imgs, types, state_n, generator=None):
        seen.append(imgs[0].numpy().copy())
        return real(cache, imgs, types, state_n, generator)

    monkeypatch.setattr(policy.model, "act_chunk", spy)
    r = offline_error(policy, demos, every=EVERY)
    assert len(seen) == r["samples"]
    data, _, ds = prep(demos, policy.cfg, policy.tokenizer, val_fraction=0.0)
    ds.close()
    a = data.arrays
    i = int(EVERY)  # the second sample of the first episode
    from muse_envs.episodes.labels import SENSOR_TOKENS

    want, _ = sensor_images(policy.cfg, a["rgb"][i], SENSOR_TOKENS[int(a["token"][i])],
                            {s: a[s][i].astype(np.float32) for s in ("thermal", "acoustic", "mmwave")}, a["mask"][i])
    np.testing.assert_array_equal(seen[1], want)


def test_cli_prints_one_line_per_file(demos, tmp_path, capsys):
    policies.make("musevla", variant="musevla-rgb", preset="tiny").save(tmp_path / "ck", train_log=[], data_hash="t")
    main(["--policy", str(tmp_path / "ck"), "--data", str(demos), str(demos), "--episodes", "1", "--every", "20",
          "--json", str(tmp_path / "r.json")])
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and all("wrist cm step0" in x for x in lines)
    with pytest.raises(SystemExit):
        main(["--policy", str(tmp_path / "ck"), "--data", str(tmp_path / "missing.h5")])


@pytest.fixture(scope="module")
def plan_demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("plans") / "demos.h5"
    collect(["MuseEnvs/PickPlace-v0"], 2, path, image_size=32, noise=0.3, progress=False, plan_chunk=4)
    return path


def test_targets_are_the_experts_plan_where_the_file_has_it(plan_demos):
    """With expert plans in the file, step k's target is the plan from the sample's state: a planner that
    returns the file's plan scores zero, and the line says which labels it was scored on."""
    from muse_envs.episodes.demos import DemoDataset

    perfect = policies.make("musevla", variant="musevla-rgb", preset="tiny", wrist_targets="relative")
    with DemoDataset(plan_demos) as ds:
        rows = [(ep, t) for ep in pick_episodes(len(ds.episodes), 8) for t in range(0, ds.episodes[ep].steps, EVERY)]
        eps = {ep: ds.read_episode(ep, ["expert_plan", "wrist_target"]) for ep, _ in rows}
    visits = iter(rows)

    def plan_chunk(cache, imgs, types, state_n, generator=None):
        ep, t = next(visits)
        ch = eps[ep]["expert_plan"][t].astype(np.float64).copy()
        ch[:, :6] -= eps[ep]["wrist_target"][t]
        return torch.from_numpy(ch).float()

    perfect.model.act_chunk = plan_chunk
    r = offline_error(perfect, plan_demos, every=EVERY)
    assert r["labels"] == "plan" and "plan labels" in format_line(r)
    assert r["wrist_cm_step0"] < 1e-3 and r["wrist_cm_step_last"] < 1e-3 and r["finger_step_last"] < 1e-6


def test_ablations_show_what_a_planner_reads(demos):
    """A planner that reads only the state loses nothing when the images are another sample's, and its error
    moves when the velocities are taken away; one that reads the image is hurt by the image swap."""
    def state_reader(cache, imgs, types, state_n, generator=None):
        out = torch.zeros(4, 18)
        out[:, :6] = state_n[0, 18:24] * 0.01  # a plan read off the joint velocities
        return out

    def image_reader(cache, imgs, types, state_n, generator=None):
        out = torch.zeros(4, 18)
        out[:, 6:] = cache_means.pop(0)
        return out

    p = policies.make("musevla", variant="musevla-rgb", preset="tiny", wrist_targets="relative")
    p.model.act_chunk = state_reader
    base = offline_error(p, demos, every=EVERY)
    swapped = offline_error(p, demos, every=EVERY, ablate=("images",))
    still = offline_error(p, demos, every=EVERY, ablate=("velocity",))
    assert swapped["wrist_cm_step_last"] == pytest.approx(base["wrist_cm_step_last"], rel=1e-6)
    assert still["wrist_cm_step_last"] != pytest.approx(base["wrist_cm_step_last"], rel=1e-3)
    assert swapped["ablate"] == ["images"]
    # a planner whose fingers follow the frame's brightness
    seen = []
    real_plan = p._plan

    def spy(obs):
        seen.append(float(np.asarray(obs["rgb"], np.float32).mean()) / 255.0)
        cache_means.append(seen[-1])
        return real_plan(obs)

    cache_means: list[float] = []
    p.model.act_chunk = image_reader
    p._plan = spy
    own = offline_error(p, demos, every=EVERY)
    own_seen = list(seen)
    seen.clear()
    other = offline_error(p, demos, every=EVERY, ablate=("images",))
    assert own_seen != seen and own["finger_step0"] != pytest.approx(other["finger_step0"], rel=1e-6)
    with pytest.raises(ValueError, match="unknown ablations"):
        offline_error(p, demos, every=EVERY, ablate=("smell",))


def test_state_only_baselines_match_an_independent_computation(plan_demos):
    """The hold / repeat-the-last-step predictors' errors against the plan labels, recomputed from the HDF5
    directly; the fitted lag factor is the least-squares one (no other factor does better)."""
    from benchmarks.studies.offline_error import state_baselines

    b = state_baselines(plan_demos, exec_steps=4)
    assert b["labels"] == "plan"
    hold, rep, n = [], [], 0
    with h5py.File(plan_demos, "r") as f:
        for k in sorted(f["episodes"]):
            g = f["episodes"][k]
            cmd = g["wrist_target"][:, :3].astype(np.float64)
            plan = g["expert_plan"][:, 3, :3].astype(np.float64)
            for t in range(1, len(cmd)):
                hold.append(np.linalg.norm(plan[t] - cmd[t]))
                rep.append(np.linalg.norm(cmd[t] + 4 * (cmd[t] - cmd[t - 1]) - plan[t]))
                n += 1
    assert b["samples"] == n
    assert b["hold_cm_step_last"] == pytest.approx(100 * np.mean(hold), rel=1e-9)
    assert b["repeat_cm_step_last"] == pytest.approx(100 * np.mean(rep), rel=1e-9)
    assert b["lag_cm_step0"] < b["hold_cm_step0"]  # the lag says something about where the expert goes next
    assert b["path_cm_step0"] < 1e-4 < b["path_cm_step_last"]  # the executed path: step 0 is the label, later not
