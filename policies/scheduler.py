"""The task scheduler of the paper's appendix: which controller mode runs, and when a new pose is needed.

States: REACHING (m = 1) the proposed pose; INTERACTING (m = 2) once it is
reached; BACKING_OFF after a stall, or after a proposal that gave no pose (the
arm retreats so the object can be observed again, then the proposer is asked
for a new pose); DONE on success, on running out of interactions, poses,
re-observations or time.

A stall is an interaction over which the object cost (o - o*)^2 improved by less
than ``stall_improvement`` (10%) within the last ``stall_window_s`` (5 s). Only
the closed-loop scheduler re-plans; a fixed-pose one keeps interacting.
The scheduler is pure bookkeeping on (time, object value, pose reached): no
simulator, so it is tested on its own.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum


class Phase(Enum):
    """The scheduler's state: reaching (m = 1), interacting (m = 2), backing off, or done."""

    REACHING = "reaching"
    INTERACTING = "interacting"
    BACKING_OFF = "backing_off"
    DONE = "done"


@dataclass
class SchedulerConfig:
    """Scheduler settings (paper values where it gives them).

    Attributes:
        closed_loop: re-plan after a stall (True) or keep the first pose (False).
        stall_window_s: time over which the object cost must improve (paper: 5 s in simulation).
        stall_improvement: minimal relative improvement over the window (10%).
        max_interactions: most interactions (poses) per task (6).
        reach_time_s: time allowed to reach one pose (paper: 40 s).
        back_off_s: time spent retreating after a stall before the new observation.
        reobserve_s: time spent retreating out of the camera's way after a proposal gave no pose.
        max_reobservations: proposals in a row that may give no pose before the task ends
            (its reason then starts with "no pose").
        motion_threshold: an interaction that brought the object at least this much closer to the
            target is a "motion" (paper: an interaction that improved the articulation state;
            5 deg, in joint units; ``reset`` may give the prismatic equivalent).
    """

    closed_loop: bool = True
    stall_window_s: float = 5.0
    stall_improvement: float = 0.10
    max_interactions: int = 6
    reach_time_s: float = 40.0
    back_off_s: float = 1.0
    reobserve_s: float = 3.0
    max_reobservations: int = 3
    motion_threshold: float = math.radians(5.0)


@dataclass
class SchedulerReport:
    """What happened in one task: the counts reported by the paper's Table IV."""

    success: bool = False
    interactions: int = 0
    motions: int = 0
    reached: list[bool] = field(default_factory=list)
    time_s: float = 0.0
    reason: str = ""


class TaskScheduler:
    """State machine of one task (see the module docstring)."""

    def __init__(self, config: SchedulerConfig | None = None):
        self.config = config or SchedulerConfig()
        self.reset(target=0.0, tolerance=math.radians(5.0), time_s=0.0)

    def reset(self, target: float, tolerance: float, time_s: float, motion_threshold: float | None = None) -> None:
        """Start a task toward ``target`` with success ``tolerance``; the first pose is needed now.

        ``motion_threshold`` replaces the config's for this task (joint units, e.g. for a drawer).
        """
        self.target, self.tolerance = target, tolerance
        self.motion_threshold = self.config.motion_threshold if motion_threshold is None else motion_threshold
        self.phase = Phase.REACHING
        self.phase_start = time_s
        self.needs_pose = True
        self.report = SchedulerReport()
        self._costs: deque[tuple[float, float]] = deque()
        self._interaction_start_value = 0.0
        self._back_off_s = self.config.back_off_s
        self.missing_poses = 0  # proposals in a row that gave no pose

    def pose_received(self, time_s: float) -> None:
        """A proposer delivered a pose: reach it."""
        self.needs_pose = False
        self.missing_poses = 0
        self.phase, self.phase_start = Phase.REACHING, time_s

    def pose_missing(self, time_s: float, why: str) -> None:
        """A proposal gave no pose (``why``): retreat for ``reobserve_s`` and ask again.

        After ``max_reobservations`` such proposals in a row, end the task instead, with reason "no pose: ``why``".
        """
        self.missing_poses += 1
        if self.missing_poses > self.config.max_reobservations:
            self._finish(False, f"no pose: {why}")
            return
        self.needs_pose = False
        self.phase, self.phase_start, self._back_off_s = Phase.BACKING_OFF, time_s, self.config.reobserve_s

    def update(self, time_s: float, object_q: float, pose_reached: bool) -> Phase:
        """Advance the state machine with the current time, object value and reach flag; returns the phase."""
        self.report.time_s = time_s
        if self.phase is Phase.DONE:
            return self.phase
        if abs(object_q - self.target) <= self.tolerance:
            self._close_interaction(object_q)
            return self._finish(True, "target reached")
        config = self.config
        if self.phase is Phase.REACHING and not self.needs_pose:
            if pose_reached:
                self.phase, self.phase_start = Phase.INTERACTING, time_s
                self.report.interactions += 1
                self.report.reached.append(True)
                self._interaction_start_value = object_q
                self._costs.clear()
            elif time_s - self.phase_start > config.reach_time_s:
                self.report.reached.append(False)
                if not config.closed_loop or len(self.report.reached) >= config.max_interactions:
                    return self._finish(False, "pose not reached")
                self.needs_pose = True
        elif self.phase is Phase.INTERACTING:
            cost = (object_q - self.target) ** 2
            self._costs.append((time_s, cost))
            while self._costs and self._costs[0][0] < time_s - config.stall_window_s:
                self._costs.popleft()
            stalled = (time_s - self.phase_start >= config.stall_window_s
                       and cost > (1.0 - config.stall_improvement) * self._costs[0][1])
            if stalled and config.closed_loop:
                self._close_interaction(object_q)
                if self.report.interactions >= config.max_interactions:
                    return self._finish(False, "interactions used up")
                self.phase, self.phase_start, self._back_off_s = Phase.BACKING_OFF, time_s, config.back_off_s
        elif self.phase is Phase.BACKING_OFF and time_s - self.phase_start >= self._back_off_s:
            self.phase, self.phase_start = Phase.REACHING, time_s
            self.needs_pose = True
        return self.phase

    def trajectory_done(self, time_s: float, object_q: float) -> Phase:
        """The interaction's trajectory has been tracked to its end: close the interaction.

        Open loop, that ends the task ("trajectory done"); closed loop, the robot backs off and asks for a new pose,
        as after a stall.
        """
        if self.phase is not Phase.INTERACTING:
            return self.phase
        self.report.time_s = time_s
        self._close_interaction(object_q)
        if not self.config.closed_loop:
            return self._finish(abs(object_q - self.target) <= self.tolerance, "trajectory done")
        if self.report.interactions >= self.config.max_interactions:
            return self._finish(False, "interactions used up")
        self.phase, self.phase_start, self._back_off_s = Phase.BACKING_OFF, time_s, self.config.back_off_s
        return self.phase

    def finish(self, time_s: float, object_q: float, reason: str) -> None:
        """End the task from outside (the episode's time ran out)."""
        if self.phase is not Phase.DONE:
            self.report.time_s = time_s
            if self.phase is Phase.INTERACTING:
                self._close_interaction(object_q)
            elif self.phase is Phase.REACHING and not self.needs_pose:
                self.report.reached.append(False)  # the pose being reached was a proposal too
            self._finish(abs(object_q - self.target) <= self.tolerance, reason)

    def _close_interaction(self, object_q: float) -> None:
        gained = abs(self._interaction_start_value - self.target) - abs(object_q - self.target)
        if self.phase is Phase.INTERACTING and gained >= self.motion_threshold:
            self.report.motions += 1

    def _finish(self, success: bool, reason: str) -> Phase:
        self.phase = Phase.DONE
        self.report.success, self.report.reason = success, reason
        return self.phase
