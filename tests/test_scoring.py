"""The paper's scoring on fixed event sequences (pure logic, no physics)."""

from __future__ import annotations

from muse_envs.tasks.base import LID_OPEN_ANGLE, Episode, HiddenState, Scorer, Stage


def _ep(stages):
    return Episode("T", "s", "instr", {}, stages, HiddenState())


def test_correct_pick_place():
    s = Scorer(_ep([Stage("pick_place", "thermal", ["a", "b"], ["a"])]))
    s.update(set(), {}, set())
    assert s.info()["sensing_success"] is False and s.results[0].committed is None
    s.update({"a"}, {}, set())
    assert s.info()["sensing_success"] and not s.info()["manipulation_success"]
    s.update(set(), {}, {"a"})
    i = s.info()
    assert i["task_success"] and i["manipulation_success"] and i["score"] == 1.0 and s.finished


def test_wrong_object_committed_first_is_a_sensing_failure_even_if_placed():
    s = Scorer(_ep([Stage("pick_place", "thermal", ["a", "b"], ["a"])]))
    s.update({"b"}, {}, set())
    s.update({"a"}, {}, set())  # the later lift of the right object does not change the commitment
    s.update(set(), {}, {"b"})
    i = s.info()
    assert not i["sensing_success"] and i["manipulation_success"] and not i["task_success"]
    assert i["score"] == 0.5 and i["stage_results"][0]["committed"] == "b"


def test_right_object_lifted_but_not_placed():
    s = Scorer(_ep([Stage("pick_place", "acoustic", ["a", "b"], ["b"])]))
    s.update({"b"}, {}, set())
    s.update(set(), {}, set())
    i = s.info()
    assert i["sensing_success"] and not i["manipulation_success"] and i["score"] == 0.5 and not s.finished


def test_box_then_pick_two_stages():
    s = Scorer(_ep([Stage("open_box", "mmwave", ["b0", "b1"], ["b1"]),
                    Stage("pick_place", "rgb", ["item"], ["item"])]))
    s.update(set(), {"b0": 0.0, "b1": 0.3}, set())
    assert s.results[0].committed == "b1" and not s.results[0].manipulation
    s.update(set(), {"b0": 0.0, "b1": LID_OPEN_ANGLE + 0.1}, set())
    assert s.results[0].manipulation and s.stage == 1
    # the opened lid stays open: it is not a new commitment for the pick stage
    s.update(set(), {"b0": 0.0, "b1": 1.5}, set())
    assert s.results[1].committed is None
    s.update({"item"}, {"b1": 1.5}, set())
    s.update(set(), {"b1": 1.5}, {"item"})
    assert s.info()["task_success"] and s.info()["stage"] == 1


def test_opening_the_wrong_box():
    s = Scorer(_ep([Stage("open_box", "mmwave", ["b0", "b1"], ["b1"])]))
    s.update(set(), {"b0": 1.3, "b1": 0.0}, set())
    i = s.info()
    assert not i["sensing_success"] and i["manipulation_success"] and not i["task_success"]
