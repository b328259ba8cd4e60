"""The paper's filtered EE-aware agents: ``ee_aware_ik`` and ``ee_aware_ik_collision``.

Both draw poses from the end-effector-aware pose module (the ``ee_aware`` checkpoints,
trained on floating-finger data, which know nothing of the robot) and keep the first
the robot can take, the way the paper's authors filter network proposals at test
time:

- ``ee_aware_ik``: a whole-body IK of the robot onto the pose converges
  (:func:`policies.ik.solve_pose_ik`: at most 1000 damped-least-squares steps to a
  1e-2 pose error, up to 20 restarts, the finger tip clear of the base's footprint);
- ``ee_aware_ik_collision``: the same, and the robot set to that IK solution at rest
  touches neither the object nor itself (the simulator's contact check, the finger
  and its mount left out since they must touch).

The first pose tried is the one ``ee_aware`` proposes; the others are sampled
(:meth:`~baselines.affordance.inference.AffordanceModel.sample_poses`), up to
``proposals`` in all. Where none passes, the first (best-scored) is used, and
:attr:`FilteredAffordanceAgent.statistics` counts it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from baselines.affordance.inference import AffordanceAgent, observed_task
from baselines.registry import register_agent
from policies.ik import IKConfig, IKResult, solve_pose_ik
from policies.poses import InteractionPose, ProposalContext


@dataclass
class FilterStatistics:
    """What a filtered agent did over its proposals so far.

    Attributes:
        proposals: calls of ``propose``.
        tried: poses checked in all.
        passed: calls where a checked pose passed.
        fell_back: calls where none of the ``proposals`` passed, so the best-scored pose was given.
        refusals: why checked poses were refused, counted by reason ("ik", "footprint", "contact").
    """

    proposals: int = 0
    tried: int = 0
    passed: int = 0
    fell_back: int = 0
    refusals: dict = field(default_factory=dict)


def pose_refusal(robot, pose: InteractionPose, q: np.ndarray, rng: np.random.Generator, ik: IKConfig | None = None,
                 robot_contacts=None) -> tuple[str, IKResult]:
    """Why the robot cannot take ``pose`` from joint values ``q`` (n,), or "" where it can; and the IK result.

    The reasons: "ik" (no IK start converged), "footprint" (only with the finger tip over the base) and, where
    ``robot_contacts`` (the context's contact check) is given, "contact" (the robot at the IK solution touches the
    object or itself).
    """
    result = solve_pose_ik(robot, pose.matrix, q, rng, ik)
    if not result.success:
        return ("footprint" if "footprint" in result.reason else "ik"), result
    if robot_contacts is not None and robot_contacts(result.q):
        return "contact", result
    return "", result


class FilteredAffordanceAgent(AffordanceAgent):
    """EE-aware proposals kept only where the robot can take them (see the module docstring).

    Args:
        checkpoint: as :class:`~baselines.affordance.inference.AffordanceAgent` (default: the shipped ``ee_aware``
            pair).
        orientations: orientation proposals drawn per candidate point.
        proposals: poses checked per proposal at most (the paper's authors: 100).
        ik: the IK check's settings.
    """

    name, robot_data = "ee_aware", "floating-finger"
    collision_check = False
    """Whether a pose must also leave the robot clear of contacts at its IK solution."""

    def __init__(self, checkpoint=None, orientations: int = 100, proposals: int = 100, ik: IKConfig | None = None):
        if proposals < 1:
            raise ValueError(f"proposals must be at least 1, got {proposals}")
        super().__init__(checkpoint=checkpoint, orientations=orientations)
        self.proposals, self.ik = proposals, ik or IKConfig()
        self.statistics = FilterStatistics()

    def check(self, pose: InteractionPose, context: ProposalContext) -> tuple[str, IKResult]:
        """Why ``pose`` is refused ("" where it passes), and the IK result it was judged by (:func:`pose_refusal`)."""
        contacts = context.robot_contacts if self.collision_check else None
        return pose_refusal(context.robot, pose, context.robot_q, context.rng, self.ik, contacts)

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """The first of up to ``proposals`` EE-aware poses on the observed cloud that passes the check.

        Raises :class:`~policies.poses.NoPoseError` where the cloud shows none of the movable part.
        """
        if context.robot is None or context.robot_q is None:
            raise ValueError(f"{type(self).__name__} checks poses on the robot: it needs a context with robot and "
                             "robot_q (MPPIPolicy gives them)")
        if self.collision_check and context.robot_contacts is None:
            raise ValueError(f"{type(self).__name__} needs a context with robot_contacts (one CPU env's "
                             "MPPIPolicy gives it)")
        cloud, task = observed_task(context)
        poses = self.model_for(task).sample_poses(cloud, task, self.proposals, context.rng)
        stats = self.statistics
        stats.proposals += 1
        for pose in poses:
            stats.tried += 1
            refusal, _ = self.check(pose, context)
            if not refusal:
                stats.passed += 1
                return [pose]
            stats.refusals[refusal] = stats.refusals.get(refusal, 0) + 1
        stats.fell_back += 1
        return [poses[0]]


@register_agent("ee_aware_ik")
class EndEffectorAwareIKProposer(FilteredAffordanceAgent):
    """EE-aware + IK check (paper Table I): the first EE-aware pose the robot's whole-body IK reaches."""


@register_agent("ee_aware_ik_collision")
class EndEffectorAwareIKCollisionProposer(FilteredAffordanceAgent):
    """EE-aware + IK + collision check (paper Table I).

    As ``ee_aware_ik``, and the robot at rest there touches nothing.
    """

    collision_check = True
