"""``TaskView``: the one thing the controller and the agents get from a task env.

An env provides its view after each reset (``ArticulatedObjectEnv.task_view()``); :class:`MPPIPolicy
<policies.policy.MPPIPolicy>`, the episode runner and :class:`ProposalContext <policies.poses.ProposalContext>` read
the task through it and nothing else of the env. Anything with a ``task_view()`` method that returns a
:class:`TaskView` can be controlled (``tests/test_task_view.py`` runs the controller on a stub that is no env).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.robots import RobotDescription

Contacts = Callable[[np.ndarray], list[tuple[str, str, float]]]
"""A contact check: given robot joint values (n,), the (robot link, other body, separation (m)) pairs that touch
with the robot there at rest, nearest first."""


@runtime_checkable
class TaskView(Protocol):
    """One task, as the controller sees it (the first sub-env of a batched env).

    Attributes:
        env_id: the task's id (``AgentAware/OpenOven-v0``, ...), for results.
        protocol: the evaluation protocol's name.
        robot: the robot's description, what its kinematic model is built from.
        control_freq: control steps per second (the control period is its inverse).
        start, target: the object's joint value at the start and the target o* (rad or m).
        tolerance: how near the target the protocol counts the task done (the joint's unit).
        task_direction: +1 to open, -1 to close.
        object_model: the a-priori object model as the object is now (the paper assumes it known).
        contacts: the simulator's contact check (:data:`Contacts`), or None where the env has none for one
            configuration (a batched env).
    """

    env_id: str
    protocol: str
    robot: RobotDescription
    control_freq: int
    start: float
    target: float
    tolerance: float
    task_direction: float
    contacts: Contacts | None

    @property
    def object_model(self) -> ObjectModel:
        """The object model now (its joint value and the part's geometry where the part is now)."""
        ...

    def elapsed_steps(self) -> int:
        """Control steps taken since the reset."""
        ...

    def observe_cloud(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """The robot camera's point cloud now, drawn with ``rng``.

        A dict of ``xyz`` (N, 3) world frame, ``normal`` (N, 3), ``segmentation`` (N,) and ``movable_mask`` (N,).
        Raises ``agent_aware_envs.sensors.EmptyCloudError`` where the camera sees no points.
        """
        ...


class TaskSource(Protocol):
    """What a controller is given: anything whose ``task_view()`` returns the current task's view."""

    def task_view(self) -> TaskView:
        """The view of the task since the last reset."""
        ...


def task_views(task) -> Callable[[], TaskView]:
    """How to read ``task``'s view after each reset: a task env, through its gym wrappers, or a :class:`TaskSource`.

    The one place above the env that unwraps one.
    """
    source = getattr(task, "unwrapped", task)
    if not callable(getattr(source, "task_view", None)):
        raise TypeError(f"{type(source).__name__} has no task_view(): give a task env or a TaskSource")
    return source.task_view
