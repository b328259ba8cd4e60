"""``MPPIPolicy``: a pose proposer + the MPPI whole-body controller + the task scheduler = a policy.

Every control step: the scheduler reads time, object value and whether the
reference pose is reached; when it needs a pose the proposer gives one; the
controller mode picks the cost (reaching / interacting, or reaching a retreat
pose while backing off); one MPPI iteration over the rollout model gives the
joint-velocity command. The policy sees only the observation and the task's
view (``policies.task_view.TaskView``: the robot's description, the a-priori
``object_model``, start, target, clock, camera), never hidden simulator state.

A proposal that gives no pose (``NoPoseError`` or an empty list) never ends the
episode by an exception: the robot moves in joint space, the arm to its pose at
the start (out of the camera's way) and the base turned to face the object (the
next time, the whole robot to its start), and the proposer is asked again; after
the scheduler's ``max_reobservations`` the task ends with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from agent_aware_envs.protocols import MOVED_THRESHOLD_DEG, per_degree
from agent_aware_envs.sensors import EmptyCloudError
from policies.costs import (
    INTERACTING,
    REACHING,
    ArmReachCost,
    CollisionCost,
    CostFunction,
    JointLimitCost,
    ObjectCost,
    PoseReachCost,
    Reference,
    mode_cost,
)
from policies.dynamics import KinematicDynamics, ObjectGeometry, State
from policies.ik_prior import ResolvedRateConfig, ResolvedRatePrior
from policies.mppi import MPPI, MPPIConfig
from policies.physx_dynamics import PhysxDynamics
from policies.poses import InteractionPose, NoPoseError, PoseProposer, ProposalContext
from policies.robot_model import RobotModel
from policies.scheduler import Phase, SchedulerConfig, TaskScheduler
from policies.task_view import TaskView, task_views

DYNAMICS = ("kinematic", "physx")

TRACKING = "tracking"
"""The policy's cost while it tracks a proposal's waypoints (a reaching cost without the collision term)."""


def make_dynamics(name: str, robot: RobotModel, object_model, num_samples: int):
    """The rollout model ``name`` (one of ``DYNAMICS``) for ``num_samples`` samples."""
    if name not in DYNAMICS:
        raise ValueError(f"unknown dynamics {name!r}; valid: {list(DYNAMICS)}")
    if name == "physx":
        return PhysxDynamics(robot, object_model, num_samples)
    return KinematicDynamics(robot, object_model)


def mode_rollout_cost(dynamics, cost: CostFunction, state: State, step_s: float, interacting: bool,
                      reference: Reference, part: ObjectGeometry) -> Callable[[torch.Tensor], torch.Tensor]:
    """The function (K, T, n) -> (K,) one MPPI iteration minimizes: ``cost`` of ``dynamics``' rollouts from ``state``.

    While interacting the reference pose rides on the part: at every rollout step it is where the predicted joint
    value has carried it (``part.part_motion``). A :class:`KinematicDynamics` does it all in one native call where
    that applies (``KinematicDynamics.fused_cost``, the same costs to float32 rounding); otherwise the rollout and
    the cost terms run in torch.
    """
    def rollout_cost(samples: torch.Tensor) -> torch.Tensor:
        if isinstance(dynamics, KinematicDynamics):
            fused = dynamics.fused_cost(state, samples, step_s, interacting, cost, reference)
            if fused is not None:
                return fused
        rollout = dynamics.rollout(state, samples, step_s, interacting)
        pose = part.part_motion(rollout.object_q - state.object_q) @ reference.pose if interacting else reference.pose
        return cost(rollout, Reference(reference.object_target, pose))

    return rollout_cost


@dataclass
class PullLawConfig:
    """The command while the finger pulls (not in the paper; off by default), in place of MPPI's interacting mode.

    The finger pulls where the part's motion at the contact runs against the finger's axis, as behind a handle.
    There every step drives the finger tip by the law of ``policies.ik_prior`` toward the interaction pose as the
    part carries it now, carried ``lead_deg`` further toward the target: the command leads the contact along the
    part's path, but little, because while the part has not yet given, the lead's sideways share is what slides the
    finger along a frictionless handle and off it. A pushing finger stays with MPPI, which closed more doors than
    the law did. Measured (``docs/experiments/2026-12-23-joint-physics.md``): under the default joint the oracle
    opens every door and drawer of the behaviour suite with it (MPPI: 16 of 20), but the random agent's Table I
    openings fall from 13% to 3% (the paper's: 15.5%); so the benchmark keeps the paper's controller.

    Attributes:
        lead_deg: the lead (degrees, or the prismatic equivalent).
        gain: the law's rate (1/s), in place of ``ResolvedRateConfig.gain``; its other settings are the guide's.
    """

    lead_deg: float = 5.0
    gain: float = 6.0


@dataclass
class ControllerConfig:
    """Cost weights and thresholds of the whole-body controller.

    Attributes:
        object_weight: W_o of the object cost (per rad^2 or m^2).
        pose_weights: W_t of the pose-reach cost (3 translation, 3 rotation).
        interacting_pose_scale: the pose-reach cost is scaled by this while MPPI interacts (see ``pull_law``),
            so the object cost leads. While interacting the reference pose is attached to
            the movable part: in every rollout step it is where the interaction point has
            moved with the predicted joint value, so the finger is asked to stay on the part.
        interacting_guide_step_deg: while MPPI interacts, the resolved-rate candidate aims at the
            interaction pose carried this far toward the target (degrees, or the prismatic
            equivalent): it drags the contact along the part's path.
        collision_weight: w_c.
        collision_tolerance: sphere-model overlap (m) that is not yet a collision: the link
            spheres bulge beyond the links' surfaces (2 cm is a chosen bound, not measured per link).
        reach_position_tolerance: the pose counts as reached within this distance (m) ...
        reach_angle_tolerance: ... and this finger-axis angle (rad).
        back_off_distance: retreat along the finger axis (m) after a stall.
        reobserve_gain: after a proposal gave no pose the robot moves in joint space toward where its camera
            sees the object (``_observation_configuration``) at this rate (1/s), within the velocity limits.
        waypoint_time_s: a proposal's waypoint (``InteractionPose.waypoints``) not reached within this long (s) is
            passed, and the next one tracked.
        approach_distance: reaching first aims at the pose moved this far (m) back along the
            finger axis, then slides in along the axis (a pre-grasp: the tip does not cut
            through the handle on its way behind it); 0 aims at the pose directly.
        guide: settings of the resolved-rate candidate added to MPPI's samples in every phase
            (``policies.ik_prior``; see ``interacting_guide_step_deg``), or None for plain MPPI.
        pull_law: the command while the finger pulls (:class:`PullLawConfig`), or None (the default): MPPI's
            interacting mode throughout, the paper's (a proposal's waypoints are tracked by MPPI either way).
        iterations_per_step: MPPI iterations per control step.
        mppi: MPPI settings (its noise variance is set per robot by the policy).
        scheduler: task-scheduler settings (``closed_loop`` is set by the policy's argument).
    """

    object_weight: float = 2000.0
    pose_weights: tuple = (3000.0, 3000.0, 3000.0, 300.0, 300.0, 0.0)
    interacting_pose_scale: float = 0.05
    interacting_guide_step_deg: float = 15.0
    collision_weight: float = 1000.0
    collision_tolerance: float = 0.02
    reach_position_tolerance: float = 0.02
    reach_angle_tolerance: float = math.radians(20.0)
    back_off_distance: float = 0.25
    reobserve_gain: float = 1.5
    waypoint_time_s: float = 3.0
    approach_distance: float = 0.08
    guide: ResolvedRateConfig | None = field(default_factory=ResolvedRateConfig)
    pull_law: PullLawConfig | None = None
    iterations_per_step: int = 1
    mppi: MPPIConfig = field(default_factory=MPPIConfig)
    scheduler: SchedulerConfig = field(default_factory=SchedulerConfig)


class MPPIPolicy:
    """Policy of one env (see the module docstring).

    Args:
        proposer: a :class:`~policies.poses.PoseProposer` (an agent from ``baselines.make_agent``).
        task: the task env it acts in (through its gym wrappers), or any :class:`~policies.task_view.TaskSource`;
            read through its :class:`~policies.task_view.TaskView` only, anew after each reset.
        closed_loop: re-plan after stalls (True) or keep the first pose; None takes
            ``config.scheduler.closed_loop``. Given with a ``config`` that says otherwise, it is an error.
        dynamics: the rollout model, one of ``DYNAMICS``.
        config: controller settings, used as given.
        seed: seeds MPPI sampling and the proposer's generator.
    """

    def __init__(self, proposer: PoseProposer, task, *, closed_loop: bool | None = None, dynamics: str = "kinematic",
                 config: ControllerConfig | None = None, seed: int = 0):
        if dynamics not in DYNAMICS:
            raise ValueError(f"unknown dynamics {dynamics!r}; valid: {list(DYNAMICS)}")
        if config is None:
            config = ControllerConfig() if closed_loop is None else ControllerConfig(
                scheduler=SchedulerConfig(closed_loop=closed_loop))
        elif closed_loop is not None and closed_loop != config.scheduler.closed_loop:
            raise ValueError(f"closed_loop={closed_loop} contradicts config.scheduler.closed_loop="
                             f"{config.scheduler.closed_loop}; give one of them")
        self.proposer = proposer
        self.dynamics_name = dynamics
        self._views = task_views(task)
        self.view: TaskView = self._views()
        self.config = config
        self.seed = seed
        self.robot = RobotModel.from_description(self.view.robot)
        self.mppi = MPPI(self.config.mppi, self.robot.velocity_lower, self.robot.velocity_upper)
        self.guide = None if self.config.guide is None else ResolvedRatePrior(self.robot, self.config.guide)
        law = self.config.pull_law
        self.pull_law = None if law is None else ResolvedRatePrior(
            self.robot, replace(self.config.guide or ResolvedRateConfig(), gain=law.gain))
        self.scheduler = TaskScheduler(self.config.scheduler)
        self.control_dt = 1.0 / self.view.control_freq
        self.history: list[dict] = []

    # ------------------------------------------------------------------ episode

    def reset(self, obs=None, info=None) -> None:
        """Start an episode (call after ``env.reset``): read the task's view anew."""
        self.view = view = self._views()
        model = view.object_model
        self.part = ObjectGeometry(model)  # where interaction poses attached to the part move to
        self._model = model
        self._closed_inverse = np.linalg.inv(model.movable_transform(0.0))
        self.dynamics = make_dynamics(self.dynamics_name, self.robot, model, self.mppi.config.num_samples)
        self.rng = np.random.default_rng(self.seed)
        self.mppi.reset(self.seed)
        joint = model.spec.joint
        self.degree = per_degree(joint.type, joint.range)  # one degree of the joint, in its unit
        # the scheduler stops where the env's protocol counts the task done, not earlier (vatmart: 15% of the task)
        self.scheduler.reset(view.target, view.tolerance, 0.0, motion_threshold=MOVED_THRESHOLD_DEG * self.degree)
        self.pose: InteractionPose | None = None
        self.pose_object_q = 0.0
        self.tried: list[InteractionPose] = []
        self.start_q: torch.Tensor | None = None  # the robot at the episode's first step, seen by the camera
        self.retreat: np.ndarray | None = None
        self.observation_q: torch.Tensor | None = None  # where the robot goes to observe again
        self.approached = False
        self.waypoint, self.waypoint_since = 0, None  # the pose's waypoint being tracked, since when (s)
        self._tip_at: tuple | None = None  # (q, finger-tip pose (4, 4)) of the last error query
        self.history = []
        weights = self.config
        limits = JointLimitCost(self.robot.joint_lower, self.robot.joint_upper)
        collision = CollisionCost(weights.collision_weight, tolerance=weights.collision_tolerance)
        pieces = dict(object_cost=ObjectCost(weights.object_weight), collision=collision, limits=limits,
                      reach=ArmReachCost())
        self.costs = {
            REACHING: mode_cost(REACHING, pose=PoseReachCost(weights.pose_weights), **pieces),
            # a proposal's waypoints are tracked as poses to reach, the part in the way pushed, not avoided
            TRACKING: mode_cost(REACHING, pose=PoseReachCost(weights.pose_weights),
                                **{**pieces, "collision": CollisionCost(0.0, tolerance=weights.collision_tolerance)}),
            INTERACTING: mode_cost(INTERACTING, pose=PoseReachCost(
                tuple(w * weights.interacting_pose_scale for w in weights.pose_weights)), **pieces),
        }

    # ------------------------------------------------------------------ acting

    def observed_state(self, obs) -> State:
        """Rollout start from an observation (``state``, ``state_dict`` or ``pointcloud`` mode).

        It holds q, the object value, and the velocity in input coordinates.
        """
        def flat(x):
            if isinstance(x, torch.Tensor):
                x = x.numpy(force=True)  # one torch call; NumPy's conversion of a tensor takes a few
            return np.asarray(x, dtype=np.float32).reshape(-1)

        if isinstance(obs, dict) and "agent" in obs:
            q, qd, o = flat(obs["agent"]["qpos"]), flat(obs["agent"]["qvel"]), flat(obs["extra"]["object_qpos"])
        else:
            vector, n = flat(obs["state"] if isinstance(obs, dict) else obs), self.robot.n
            q, qd, o = vector[:n], vector[n:2 * n], vector[2 * n:]
        q, qd = q.copy(), qd.copy()  # the state owns its arrays (these may be views of the observation)
        if self.robot.base_index is not None:
            # world-frame base velocity -> base frame, as the inputs are given
            ix, iy, iyaw = self.robot.base_index
            c, s = math.cos(q[iyaw]), math.sin(q[iyaw])
            qd[ix], qd[iy] = c * qd[ix] + s * qd[iy], -s * qd[ix] + c * qd[iy]
        return State(torch.from_numpy(q), float(o[0]), torch.from_numpy(qd))

    def _errors(self, q: torch.Tensor, pose: np.ndarray) -> tuple[float, float]:
        """Finger-tip distance (m) and finger-axis angle (rad) at ``q`` from ``pose`` (4, 4)."""
        if self._tip_at is None or self._tip_at[0] is not q:  # a step asks twice (the pose, the approach) at one q
            self._tip_at = (q, self.robot.ee_pose(self.robot.chain.frames(q)).numpy().copy())
        tip = self._tip_at[1]
        offset = tip[:3, 3] - pose[:3, 3]
        # np.linalg.norm's own arithmetic on a vector, without its checks: sqrt of the dot product
        return (float(np.sqrt(offset.dot(offset))), math.acos(min(max(float(tip[:3, 2] @ pose[:3, 2]), -1.0), 1.0)))

    def _within(self, distance: float, angle: float) -> bool:
        """Whether tip errors (from :meth:`_errors`) are within the reach tolerances."""
        return distance <= self.config.reach_position_tolerance and angle <= self.config.reach_angle_tolerance

    def _reaching_reference(self, q: torch.Tensor) -> np.ndarray:
        """The pose to aim at while reaching: the approach pose until it was reached once, then the pose."""
        pose = self.pose.matrix
        approach = pose.copy()
        approach[:3, 3] -= pose[:3, 2] * self.config.approach_distance
        self.approached = (self.approached or self.config.approach_distance <= 0
                           or self._within(*self._errors(q, approach)))
        return pose if self.approached else approach

    def act(self, obs) -> np.ndarray:
        """The joint-velocity command (n_u,) for this observation."""
        state = self.observed_state(obs)
        q, object_q = state.q, state.object_q
        if self.start_q is None:
            self.start_q = q.clone()
        time_s = float(self.view.elapsed_steps()) * self.control_dt
        reached = self.pose is not None and self._within(*self._errors(q, self.pose.matrix))
        phase = self.scheduler.update(time_s, object_q, reached)
        if self.scheduler.needs_pose:
            context = ProposalContext.from_view(self.view, self.scheduler.target, self.rng, robot_q=q.numpy(),
                                                tried=tuple(self.tried), robot=self.robot,
                                                observe_cloud=self._cloud_observer())
            try:
                poses, why = self.proposer.propose(obs, context), "the agent proposed no pose"
            except NoPoseError as error:
                poses, why = [], str(error)
            self.retreat = self.observation_q = None
            if poses:
                self.pose = poses[0]
                self.tried.append(self.pose)
                self.scheduler.pose_received(time_s)
                self.pose_object_q = object_q  # the pose is attached to the part as it is now
                self.approached = False
                self.waypoint, self.waypoint_since = 0, None
            else:
                self.observation_q = self._observation_configuration(q)
                self.scheduler.pose_missing(time_s, why)
            phase = self.scheduler.phase
        if phase is Phase.INTERACTING and self.pose.waypoints:
            phase = self._advance_waypoint(q, time_s, object_q)
        cost = float("nan")  # no rollout this step
        if phase is Phase.DONE:
            command = torch.zeros(self.robot.n)
        elif phase is Phase.BACKING_OFF and self.observation_q is not None:
            command = self._joint_space_command(q, self.observation_q)
        elif phase is Phase.INTERACTING and self.pull_law is not None and self._pulls(state):
            command = self._pull_command(state)
        else:
            command = self._optimize(state, phase)
            cost = float(self.mppi.last_costs.min())
        self.history.append(dict(time=time_s, object_q=object_q, phase=phase.value, cost=cost))
        return command.numpy().astype(np.float32)

    def _advance_waypoint(self, q: torch.Tensor, time_s: float, object_q: float) -> Phase:
        """Move on to the pose's next waypoint once this one is reached or its time is up; returns the phase.

        After the last waypoint the scheduler closes the interaction (:meth:`TaskScheduler.trajectory_done`).
        """
        if self.waypoint_since is None:
            self.waypoint_since = time_s
        waypoint = self.pose.waypoints[self.waypoint]
        if self._within(*self._errors(q, waypoint)) or time_s - self.waypoint_since >= self.config.waypoint_time_s:
            self.waypoint, self.waypoint_since = self.waypoint + 1, time_s
            if self.waypoint == len(self.pose.waypoints):
                return self.scheduler.trajectory_done(time_s, object_q)
        return self.scheduler.phase

    def _cloud_observer(self) -> Callable[[], dict[str, np.ndarray]]:
        """One proposal's ``observe_cloud``: the task's camera cloud.

        The cloud is captured on the first call (with the proposer's generator) and kept for the calls after it.
        """
        captured: dict[str, dict[str, np.ndarray]] = {}

        def observe_cloud() -> dict[str, np.ndarray]:
            if "cloud" not in captured:
                try:
                    captured["cloud"] = self.view.observe_cloud(self.rng)
                except EmptyCloudError as error:
                    raise NoPoseError(str(error)) from error
            return captured["cloud"]

        return observe_cloud

    def _observation_configuration(self, q: torch.Tensor) -> torch.Tensor:
        """Where the robot goes after a proposal gave no pose, (n,).

        The first time, the arm as at the episode's start (out of the camera's view) with the base where it is,
        turned to face the object; after that, the whole robot as at the start, whose camera saw the object.
        """
        target = self.start_q.clone()
        if self.robot.base_index is not None:
            ix, iy, iyaw = self.robot.base_index
            if self.scheduler.missing_poses == 0:
                centre = self.view.object_model.pose[:2, 3]
                target[ix], target[iy] = q[ix], q[iy]
                target[iyaw] = math.atan2(centre[1] - float(q[iy]), centre[0] - float(q[ix]))
            target[iyaw] = q[iyaw] + math.remainder(float(target[iyaw] - q[iyaw]), math.tau)  # the short way round
        return target

    def _joint_space_command(self, q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Inputs (n,) that drive joint values ``q`` straight toward ``target`` (n,), within the velocity limits."""
        velocity = self.config.reobserve_gain * (target - q)
        inputs = torch.linalg.solve(self.robot.input_to_joint_velocity(q), velocity)
        return torch.minimum(torch.maximum(inputs, self.robot.velocity_lower), self.robot.velocity_upper)

    def _part_motion(self, change: float) -> np.ndarray:
        """``self.part.part_motion`` of one joint change, in NumPy: the world transform (4, 4) that carries the part."""
        return self._model.movable_transform(change) @ self._closed_inverse

    def _attached_pose(self, object_q: float) -> np.ndarray:
        """The interaction pose (4, 4) where the part carries it at joint value ``object_q``."""
        return self._part_motion(object_q - self.pose_object_q) @ self.pose.matrix

    def _pulls(self, state: State) -> bool:
        """Whether the finger pulls: the contact's path toward the target runs against the finger's axis.

        A proposal with waypoints never pulls here: MPPI tracks them.
        """
        if self.pose.waypoints:
            return False
        pose = self._attached_pose(state.object_q)
        step = math.copysign(self.degree, self.scheduler.target - state.object_q)
        path = (self._part_motion(step) @ pose)[:3, 3] - pose[:3, 3]  # the contact's path one degree on
        return float(path @ pose[:3, 2]) < 0.0

    def _pull_command(self, state: State) -> torch.Tensor:
        """The :class:`PullLawConfig` command (n,): the tip toward the attached pose, led along the part's path."""
        pose = self._attached_pose(state.object_q)
        lead = self.config.pull_law.lead_deg * self.degree
        aim = self._part_motion(min(max(self.scheduler.target - state.object_q, -lead), lead)) @ pose
        return self.pull_law.velocity(state.q, torch.from_numpy(aim.astype(np.float32)))

    def _optimize(self, state: State, phase: Phase) -> torch.Tensor:
        interacting = phase is Phase.INTERACTING
        if phase is Phase.BACKING_OFF:
            if self.retreat is None:
                tip = self.robot.ee_pose(self.robot.chain.frames(state.q)).numpy().copy()  # the frames are shared
                tip[:3, 3] -= tip[:3, 2] * self.config.back_off_distance
                self.retreat = tip
            pose = self.retreat
        elif interacting and self.pose.waypoints:
            pose = self.pose.waypoints[self.waypoint]
        elif interacting:
            pose = self._attached_pose(state.object_q)
        else:
            pose = self._reaching_reference(state.q)
        pose = torch.from_numpy(pose.astype(np.float32))
        target = self.scheduler.target
        tracking = interacting and bool(self.pose.waypoints)
        mode = TRACKING if tracking else INTERACTING if interacting else REACHING
        interacting = interacting and not tracking  # a trajectory's waypoints are world poses, not riding on the part
        rollout_cost = mode_rollout_cost(self.dynamics, self.costs[mode], state, self.mppi.config.step_s, interacting,
                                         Reference(target, pose), self.part)
        guide_pose = pose
        if interacting:
            reach = self.config.interacting_guide_step_deg * self.degree
            towards = min(max(target - state.object_q, -reach), reach)
            guide_pose = torch.from_numpy((self._part_motion(towards) @ pose.numpy()).astype(np.float32))
        for _ in range(self.config.iterations_per_step):
            guided = (None if self.guide is None
                      else self.guide.sequence(state.q, guide_pose, self.mppi.config.num_steps))
            self.mppi.optimize(rollout_cost, guided)
        command = self.mppi.command.clone()
        self.mppi.advance(self.control_dt)
        return command

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """Stable-Baselines3's policy contract: returns (action, state)."""
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self.reset(observation)
        return self.act(observation), state

    @property
    def report(self):
        """The scheduler's counts for the episode so far (success, interactions, motions, reach, time)."""
        return self.scheduler.report
