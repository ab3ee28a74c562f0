"""The expert's labels are what it would do from the very state they label (issue 28 items 1-2).

- Chunk labels are the expert's clean plan from each recorded state (``ScriptedExpert.plan_chunk``, looked
  ahead in the env and undone), not the commanded path that was executed: in a DAgger file that path is the
  policy's own motion.
- The labeller moves its plan on by the state, never by a clock: a policy that stalls keeps getting the
  label that would bring it to the object; a target bumped before the grasp is planned for where it now is;
  a hand that holds nothing is never labelled to carry.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import muse_envs  # noqa: F401
from benchmarks.collect import record_episode
from muse_envs.episodes.demos import EXPERT_PLAN
from muse_envs.experts.scripted import CLOSED, OPEN, RELAXED, ScriptedExpert
from policies.base import Policy
from tests.conftest import HoldStill, module_env
from policies.musevla.train import absolute_targets

ENV = "MuseEnvs/PickPlace-v0"
SEED = 100_011
CHUNK = 8


env = module_env(ENV, sensors="all", image_size=32)


def _ranges(env):
    r = env.unwrapped.hand.ranges[:6]
    return r[:, 0], r[:, 1]


class Drift(Policy):
    """Moves the wrist steadily back across the table (-x from home at 0.42 m), away from any plan."""

    name = "drift"

    def reset(self, instruction, tools=None):
        pass

    def act(self, obs):
        a = np.zeros(18, dtype=np.float32)
        a[0] = -0.5  # 1 cm per step
        return a


def test_looking_ahead_changes_nothing_and_row_0_is_the_label(env):
    """An episode recorded with the expert's plans is bit-identical to one without (every observation,
    sensor maps included); each plan's row 0 is the absolute target of the recorded clean action."""
    with_plan, _ = record_episode(env, SEED, noise=0.2, max_steps=40, plan_chunk=CHUNK)
    without, _ = record_episode(env, SEED, noise=0.2, max_steps=40)
    for k, v in without.items():
        assert np.array_equal(v, with_plan[k]), k
    plan = with_plan[EXPERT_PLAN]
    assert plan.shape == (40, CHUNK, 18)
    lo, hi = _ranges(env)
    np.testing.assert_allclose(plan[:, 0], absolute_targets(without["wrist_target"], without["expert_action"], lo, hi),
                               atol=1e-6)


def test_plan_labels_leave_the_injected_noise_out(env):
    """With DART noise the executed path drifts from the expert's plan; the plan from a state is the
    expert's own clean continuation: a clean-expert episode's plan is the path it then takes."""
    clean, _ = record_episode(env, SEED, max_steps=40, plan_chunk=CHUNK)
    lo, hi = _ranges(env)
    path = absolute_targets(clean["wrist_target"], clean["expert_action"], lo, hi)
    k = CHUNK - 1
    np.testing.assert_allclose(clean[EXPERT_PLAN][:-k, k], path[k:], atol=1e-5)
    noisy, _ = record_episode(env, SEED, noise=0.3, max_steps=40, plan_chunk=CHUNK)
    npath = absolute_targets(noisy["wrist_target"], noisy["expert_action"], lo, hi)
    gap = np.linalg.norm(noisy[EXPERT_PLAN][:-k, k, :3] - npath[k:, :3], axis=1)
    assert gap.mean() > 0.003  # the noise the executed path carries, which the plan labels leave out


def test_dagger_plan_labels_do_not_follow_the_policys_path(env):
    """In a DAgger episode of a policy that drifts away, the path labels (wrist_target[t + k]) would teach
    the drift; the plan labels keep going where the expert goes from each visited state."""
    steps, attrs = record_episode(env, SEED, max_steps=30, policy=Drift(), plan_chunk=CHUNK)
    assert attrs["dagger"] and attrs["steps"] == 30
    k = CHUNK - 1
    cmd = steps["wrist_target"].astype(np.float64)
    plan_move = steps[EXPERT_PLAN][:-k, k, :3] - cmd[:-k, :3]
    path_move = cmd[k:, :3] - cmd[:-k, :3]  # what the path labels would say: the policy's own drift
    np.testing.assert_allclose(path_move[:, 0], -0.07, atol=1e-4)  # 7 steps of the drift: 7 cm
    gap = np.linalg.norm(plan_move - path_move, axis=1)
    assert gap.min() > 0.03
    # the plan continues the expert's own first move at that state, not the drift
    first = steps[EXPERT_PLAN][:-k, 0, :3] - cmd[:-k, :3]
    cos = (plan_move * first).sum(1) / (np.linalg.norm(plan_move, axis=1) * np.linalg.norm(first, axis=1) + 1e-12)
    assert np.median(cos) > 0.7


def test_a_stalled_policy_is_never_labelled_to_close_away_from_the_object(env):
    """A hand that never moves gets the same approach label at every state: no time-out moves the plan
    on to closing, lifting or carrying (MAX_WAIT used to, after 60 steps past a waypoint's count)."""
    steps, _ = record_episode(env, SEED, max_steps=120, policy=HoldStill(), plan_chunk=CHUNK)
    labels = steps["expert_action"]
    np.testing.assert_allclose(labels, np.broadcast_to(labels[0], labels.shape), atol=1e-6)  # one state, one label, 120 times
    u = env.unwrapped
    fingers = u.hand.finger_targets(labels[0, 6:])
    np.testing.assert_allclose(fingers, np.clip(RELAXED, u.hand.finger_lo, u.hand.finger_hi), atol=1e-3)
    assert np.abs(fingers - CLOSED).max() > 1.0  # the first waypoint's relaxed hand, far from closing
    plans = steps[EXPERT_PLAN]
    np.testing.assert_allclose(plans, np.broadcast_to(plans[0], plans.shape), atol=1e-6)


def _run_to(env, expert, phase: str, limit: int = 200, **options):
    obs, info = env.reset(seed=SEED, options=options or None)
    expert.reset()
    for _ in range(limit):
        obs, *_ = env.step(expert.act(obs))
        if expert.queue and expert.queue[0].phase == phase:
            return obs
    raise AssertionError(f"the expert never reached a {phase!r} waypoint")


def test_a_bumped_target_is_planned_for_where_it_is_now(env):
    """On the way to the object, the plan follows the object when it moves: the grasp waypoint shifts
    with it (a block: its squeeze axis, and so the hand's yaw, stays as it was)."""
    u = env.unwrapped
    ex = ScriptedExpert(env, seed=SEED)
    obs = _run_to(env, ex, "approach", subtask="block")
    for _ in range(5):
        obs, *_ = env.step(ex.act(obs))
    inst = ex._plan_ref[0]
    grasp_before = ex.queue[-8].wrist[:2].copy()  # the open-handed grasp pose (third of the ten waypoints)
    qadr = u.model.jnt_qposadr[u.model.body_jntadr[u.scene.instance_body[inst]]]
    u.data.qpos[qadr:qadr + 2] += (0.05, 0.03)  # bump it 5.8 cm
    import mujoco

    mujoco.mj_forward(u.model, u.data)
    replans = ex.replans
    ex.act(obs)
    assert ex.replans == replans + 1
    shift = ex.queue[-8].wrist[:2] - grasp_before
    np.testing.assert_allclose(shift, (0.05, 0.03), atol=0.003)


def test_a_hand_that_holds_nothing_is_never_labelled_to_carry(env):
    """The labelling expert gives no lift / carry / drop label while nothing is held: a hand that follows
    the expert but never closes reaches the object, is labelled to close, and is then sent back to take
    hold again, never to carry; the expert driving itself is labelled to carry what it holds."""
    u = env.unwrapped
    mover, labeller = ScriptedExpert(env, seed=SEED), ScriptedExpert(env, seed=SEED)
    obs, _ = env.reset(seed=SEED)
    mover.reset()
    labeller.reset()
    open_fingers = u.hand.finger_actions(OPEN)
    phases = []
    for _ in range(200):
        labeller.act(obs)
        phases.append(labeller.label_phase)
        a = mover.act(obs).copy()
        a[6:] = open_fingers
        obs, *_ = env.step(a)
    assert "hold" not in phases
    assert phases.count("free") > 0 and labeller.replans > 0  # it got to "close", then re-planned
    # the same labeller on the expert's own path labels the carry
    obs, _ = env.reset(seed=SEED)
    labeller.reset()
    own = []
    for _ in range(120):
        a = labeller.act(obs)
        own.append(labeller.label_phase)
        obs, *_ = env.step(a)
    assert own.count("hold") > 10


def test_an_expert_aimed_elsewhere_watches_what_it_aims_at():
    """expert-random (the expert aimed at a random candidate: perfect manipulation, no sensing) checks the
    object it is carrying, not the stage's target: it lifts and places its own choice."""
    import policies

    env = gym.make("MuseEnvs/ThermalPickPlace-v0", image_size=32)
    pol = policies.make("scripted", env=env, aim="random", seed=50001)
    from benchmarks.rollout import run_episode

    rec = run_episode(env, pol, 50001)
    committed = rec["stage_results"][0]["committed"]
    assert committed == pol.aimed[0] and rec["manipulation_success"]
    assert committed not in env.unwrapped.episode.stages[0].targets  # this seed's draw is a wrong candidate
    env.close()
