"""The task scheduler's state machine, driven by hand (no simulator)."""

from __future__ import annotations

import math

import pytest

from policies.scheduler import Phase, SchedulerConfig, TaskScheduler

DT = 0.1
TARGET = math.radians(90)
TOLERANCE = math.radians(5)


def _run(scheduler, values, reached=True, start=0.0):
    """Feed object values at DT spacing; returns the phases seen."""
    phases = []
    for k, value in enumerate(values):
        time_s = start + k * DT
        if scheduler.needs_pose:
            scheduler.pose_received(time_s)
        phases.append(scheduler.update(time_s, value, reached))
    return phases


def _new(**config):
    scheduler = TaskScheduler(SchedulerConfig(**config))
    scheduler.reset(TARGET, TOLERANCE, 0.0)
    return scheduler


def test_reaching_then_interacting_when_the_pose_is_reached():
    scheduler = _new()
    assert scheduler.needs_pose and scheduler.phase is Phase.REACHING
    scheduler.pose_received(0.0)
    assert scheduler.update(0.0, 0.0, pose_reached=False) is Phase.REACHING
    assert scheduler.update(0.1, 0.0, pose_reached=True) is Phase.INTERACTING
    assert scheduler.report.interactions == 1 and scheduler.report.reached == [True]


def test_steady_progress_is_no_stall():
    scheduler = _new()
    values = [math.radians(1.2 * k * DT * 10) for k in range(70)]  # 12 deg/s: the cost keeps falling fast
    phases = _run(scheduler, values)
    assert Phase.BACKING_OFF not in phases


def test_stall_backs_off_then_asks_for_a_new_pose_after_5_s():
    scheduler = _new(back_off_s=1.0)
    phases = _run(scheduler, [0.1] * 51)  # interacting from t = 0.0, no progress
    assert phases[49] is Phase.INTERACTING and phases[50] is Phase.BACKING_OFF  # 5 s of stall
    assert not scheduler.needs_pose
    phases = _run(scheduler, [0.1] * 11, reached=False, start=5.1)
    assert phases[:8] == [Phase.BACKING_OFF] * 8 and phases[-1] is Phase.REACHING  # 1 s of backing off
    assert scheduler.report.motions == 0


def test_done_within_tolerance():
    scheduler = _new()
    phases = _run(scheduler, [0.0, 0.5, 1.0, TARGET - math.radians(4)])
    assert phases[-1] is Phase.DONE and scheduler.report.success and scheduler.report.motions == 1


def test_at_most_six_interactions():
    scheduler = _new(back_off_s=0.0)
    _run(scheduler, [0.2] * 2000)
    assert scheduler.phase is Phase.DONE and not scheduler.report.success
    assert scheduler.report.interactions == 6 and scheduler.report.reason == "interactions used up"


def test_fixed_pose_never_replans():
    scheduler = _new(closed_loop=False)
    phases = _run(scheduler, [0.2] * 200)
    assert set(phases[1:]) == {Phase.INTERACTING} and scheduler.report.interactions == 1
    scheduler.finish(20.0, 0.2, "time limit")
    assert scheduler.phase is Phase.DONE and not scheduler.report.success


def test_unreachable_pose():
    fixed = _new(closed_loop=False, reach_time_s=2.0)
    _run(fixed, [0.0] * 30, reached=False)
    assert fixed.phase is Phase.DONE and fixed.report.reason == "pose not reached" and fixed.report.reached == [False]
    closed = _new(reach_time_s=2.0)
    _run(closed, [0.0] * 30, reached=False)
    assert closed.phase is Phase.REACHING and closed.report.reached == [False]  # a second pose is being reached


def test_a_moving_interaction_counts_as_a_motion():
    scheduler = _new(back_off_s=0.0)
    values = [math.radians(20)] * 2 + [math.radians(30)] * 60  # one 10 deg push, then a stall
    _run(scheduler, values)
    assert scheduler.report.motions == 1


def test_only_progress_toward_the_target_is_a_motion():
    away = _new(back_off_s=0.0)
    away.reset(math.radians(90), TOLERANCE, 0.0)
    _run(away, [math.radians(40)] * 2 + [math.radians(30)] * 60)  # pushed 10 deg the wrong way, then a stall
    assert away.report.interactions >= 1 and away.report.motions == 0
    drawer = _new(back_off_s=0.0)
    drawer.reset(0.4, 0.02, 0.0, motion_threshold=0.4 / 18)  # 5 deg of a 0.4 m drawer's range
    _run(drawer, [0.1] * 2 + [0.13] * 60)  # 3 cm toward the target: a motion for a drawer
    assert drawer.report.motions == 1 and drawer.motion_threshold == pytest.approx(0.4 / 18)


def test_an_episode_ending_mid_reach_counts_the_pose_as_not_reached():
    scheduler = _new()
    scheduler.pose_received(0.0)
    scheduler.update(1.0, 0.0, pose_reached=False)
    scheduler.finish(1.0, math.radians(10), "episode ended")
    assert scheduler.report.reached == [False] and scheduler.phase is Phase.DONE


def test_a_missing_pose_backs_off_then_asks_again_and_ends_the_task_after_the_reobservations():
    scheduler = _new(reobserve_s=0.3, max_reobservations=2)
    for attempt in range(2):
        start = attempt * 1.0
        scheduler.pose_missing(start, "the arm hides the door")
        assert scheduler.phase is Phase.BACKING_OFF and not scheduler.needs_pose
        assert scheduler.update(start + 0.2, 0.0, False) is Phase.BACKING_OFF
        assert scheduler.update(start + 0.3, 0.0, False) is Phase.REACHING and scheduler.needs_pose
    scheduler.pose_missing(2.0, "the arm hides the door")
    assert scheduler.phase is Phase.DONE
    assert not scheduler.report.success and scheduler.report.reason == "no pose: the arm hides the door"


def test_a_pose_received_resets_the_count_of_missing_poses():
    scheduler = _new(reobserve_s=0.1, max_reobservations=1)
    scheduler.pose_missing(0.0, "empty cloud")
    scheduler.update(0.1, 0.0, False)
    scheduler.pose_received(0.1)
    scheduler.update(50.0, 0.0, False)  # the reach timed out: a new pose is asked for
    assert scheduler.needs_pose
    scheduler.pose_missing(50.0, "empty cloud")
    assert scheduler.phase is Phase.BACKING_OFF


def test_a_tracked_trajectory_closes_the_interaction_and_ends_an_open_loop_task():
    scheduler = _new(closed_loop=False)
    _run(scheduler, [0.0, 0.0])
    assert scheduler.phase is Phase.INTERACTING
    assert scheduler.trajectory_done(0.5, math.radians(20)) is Phase.DONE
    assert scheduler.report.reason == "trajectory done" and scheduler.report.motions == 1
    assert not scheduler.report.success


def test_closed_loop_a_tracked_trajectory_backs_off_and_asks_for_another_pose():
    scheduler = _new(closed_loop=True, back_off_s=1.0)
    _run(scheduler, [0.0, 0.0])
    assert scheduler.trajectory_done(0.5, math.radians(2)) is Phase.BACKING_OFF
    assert scheduler.report.motions == 0 and scheduler.update(1.6, math.radians(2), False) is Phase.REACHING
    assert scheduler.needs_pose
    # outside an interaction there is no trajectory to finish
    assert scheduler.trajectory_done(1.7, math.radians(2)) is Phase.REACHING
