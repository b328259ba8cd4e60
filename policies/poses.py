"""Interaction poses: the contract between pose proposers (agents) and the controller.

A pose is where the finger tip should be (point p, world frame) and how the
finger points (rotation R whose z column is the finger axis, from flange to tip).
An agent is a :class:`PoseProposer`: given the env's observation and a
:class:`ProposalContext`, it returns poses best first, or raises
:class:`NoPoseError`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from agent_aware_envs.objects.model import ObjectModel

if TYPE_CHECKING:
    from policies.robot_model import RobotModel
    from policies.task_view import TaskView


class NoPoseError(Exception):
    """Raised by a proposer that has no pose to give for this observation; its message says why.

    For instance the arm hides the movable part, the cloud is empty, or every candidate fails a filter.

    It is an outcome, not a fault: the policy backs the robot out of the camera's way and asks again, and
    ends the task with the message as its ``reason`` once the re-observations are used up.
    """


@dataclass(frozen=True)
class InteractionPose:
    """One proposal: finger-tip point (3,), rotation (3, 3) with the finger axis as z, and a score.

    ``waypoints``: finger poses (4, 4), world frame, that the finger tracks in turn once the pose is reached, open
    loop (a trajectory, as VAT-Mart proposes); empty, the controller interacts toward the task's target instead.
    """

    point: np.ndarray
    rotation: np.ndarray
    score: float = 0.0
    waypoints: tuple[np.ndarray, ...] = ()

    @property
    def matrix(self) -> np.ndarray:
        """The pose as a (4, 4) transform (a new array each time)."""
        return self._matrix.copy()

    @functools.cached_property
    def _matrix(self) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.point
        return out

    @property
    def direction(self) -> np.ndarray:
        """Unit finger axis (3,)."""
        return self.rotation[:, 2]


def frame_along(direction: np.ndarray, roll_hint: np.ndarray | None = None) -> np.ndarray:
    """A rotation (3, 3) whose z column is ``direction``.

    Its x is as close to ``roll_hint`` (default world z) as possible.
    """
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    hint = np.array([0.0, 0.0, 1.0]) if roll_hint is None else np.asarray(roll_hint, dtype=float)
    x = hint - (hint @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def no_camera() -> dict[str, np.ndarray]:
    """The ``observe_cloud`` of a context built without a camera: there is nothing to observe."""
    raise NoPoseError("this context has no camera to observe a cloud with")


@dataclass(frozen=True)
class ProposalContext:
    """What a proposer may use besides the observation.

    Attributes:
        object_model: the controller's a-priori object knowledge (the paper assumes it known).
        target: o*, the target joint value.
        task_direction: +1 to open, -1 to close.
        rng: the proposer's random generator for this episode (the policy's, seeded by its ``seed``).
        robot_q: (n,) the robot's current joint values, for proposers that check reachability; or None.
        tried: the poses already proposed in this task (oldest first), so a re-query after a
            failure can offer something else.
        robot: the kinematic model of the env's robot (:class:`~policies.robot_model.RobotModel`), for
            proposers that check reachability; or None.
        observe_cloud: captures the robot camera's point cloud when called: a dict of ``xyz`` (N, 3) world
            frame, ``normal`` (N, 3), ``segmentation`` (N,) and ``movable_mask`` (N,), the point-cloud
            observation without its batch dimension, drawn with ``rng``. The first call captures, later calls
            in the same proposal return the same cloud. It raises :class:`NoPoseError` where the camera returns
            no points.
        robot_contacts: the simulator's contact check for a robot configuration: given joint values (n,), the
            (robot link, other body, separation) pairs that touch with the robot there at rest, the finger left
            out (``ArticulatedObjectEnv.robot_contacts_at``); or None where the context has no simulator.
    """

    object_model: ObjectModel
    target: float
    task_direction: float
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    robot_q: np.ndarray | None = None
    tried: tuple[InteractionPose, ...] = ()
    robot: RobotModel | None = None
    observe_cloud: Callable[[], dict[str, np.ndarray]] = no_camera
    robot_contacts: Callable[[np.ndarray], list[tuple[str, str, float]]] | None = None

    @classmethod
    def from_view(cls, view: TaskView, target: float, rng: np.random.Generator, **rest) -> ProposalContext:
        """The context of a proposal in the task of ``view``: its object model now, direction and contact check.

        ``target`` is o*, ``rest`` the fields the view does not give (``robot_q``, ``tried``, ``robot``,
        ``observe_cloud``).
        """
        return cls(view.object_model, target, view.task_direction, rng, robot_contacts=view.contacts, **rest)


@runtime_checkable
class PoseProposer(Protocol):
    """An agent: where the finger should interact, given what the robot observes.

    Factories registered with :func:`baselines.register_agent` (or the entry-point group
    ``agent_aware_envs.agents``) are called with keyword options only and return one of these.
    """

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """Interaction poses, best first, for the env's ``observation`` and the ``context``.

        An empty list, or :class:`NoPoseError` with the reason, says there is no pose to give now; the
        policy then re-observes and asks again. Anything else raised is a fault of the agent.
        """
        ...
