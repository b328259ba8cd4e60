"""The resolved-rate candidate: it reaches poses on the robot model, within the joint limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import make

from policies.ik_prior import ResolvedRatePrior
from policies.poses import frame_along
from policies.robot_model import RobotModel


def _pose(point, direction) -> torch.Tensor:
    matrix = np.eye(4)
    matrix[:3, :3] = frame_along(np.asarray(direction, dtype=float))
    matrix[:3, 3] = point
    return torch.tensor(matrix, dtype=torch.float32)


@pytest.fixture(scope="module")
def mobile():
    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    env.reset(seed=1)
    return RobotModel.from_agent(base.agent), base.agent.robot.get_qpos()[0]


def test_tip_jacobian_matches_finite_motion(mobile):
    robot, q = mobile
    tip, axis, jacobian = robot.tip_jacobian(q)
    inputs = torch.zeros(robot.n)
    inputs[[0, 2, 5]] = torch.tensor([0.2, 0.3, -0.4])
    moved = robot.integrate(q, inputs.expand(1, 1, -1), 0.01, velocity0=inputs)[0, -1]  # already moving: no ramp
    after = robot.ee_pose(robot.chain.frames(moved))
    predicted = torch.cat([tip, axis]) + jacobian @ inputs * 0.01
    assert torch.allclose(torch.cat([after[:3, 3], after[:3, 2]]), predicted, atol=2e-4)


def test_solve_reaches_poses_within_the_limits_and_the_base_keeps_its_stance(mobile):
    robot, q = mobile
    prior = ResolvedRatePrior(robot)
    poses = torch.stack([_pose([0.6, 0.2, 0.9], [-1.0, 0.0, -1.0]), _pose([0.5, -0.3, 0.5], [0.0, 0.0, -1.0])])
    path = prior.solve(q, poses, duration_s=10.0)
    end = robot.ee_pose(robot.chain.frames(path[:, -1]))
    assert float((end[:, :3, 3] - poses[:, :3, 3]).norm(dim=-1).max()) < 0.02  # the reach tolerance
    assert float((end[:, :3, 2] * poses[:, :3, 2]).sum(-1).min()) > math.cos(math.radians(10.0))
    assert bool(((path >= robot.joint_lower) & (path <= robot.joint_upper)).all())
    # the base stands off, facing the point, instead of driving to it
    shoulder = robot.chain.frames(path[:, -1])[robot.shoulder_index][1]
    horizontal = (shoulder[:, :2] - poses[:, :2, 3]).norm(dim=-1)
    config = prior.config
    assert bool((horizontal > config.stance_min_distance - 0.05).all())
    assert bool((horizontal < config.stance_max_distance + 0.05).all())
    facing = torch.atan2(poses[:, 1, 3] - path[:, -1, 1], poses[:, 0, 3] - path[:, -1, 0])
    turn = torch.remainder(facing - path[:, -1, 2] + math.pi, 2 * math.pi) - math.pi
    assert float(turn.abs().max()) < math.radians(10.0)


def test_floating_finger_solves_with_all_inputs():
    env, base = make("AgentAware/OpenOven-v0", robot_uids="floating_finger")
    env.reset(seed=0)
    robot = RobotModel.from_agent(base.agent)
    q = base.agent.robot.get_qpos()[0]
    tip, _, _ = robot.tip_jacobian(q)
    goal = _pose(tip.numpy() + np.array([0.2, -0.1, 0.1]), [0.0, 1.0, 0.0])
    prior = ResolvedRatePrior(robot)
    velocity = prior.velocity(q, goal)
    assert bool((velocity <= robot.velocity_upper + 1e-6).all() and (velocity >= robot.velocity_lower - 1e-6).all())
    sequence = prior.sequence(q, goal, 67)
    assert sequence.shape == (1, 67, 6) and torch.equal(sequence[0, 0], velocity)
    end = robot.ee_pose(robot.chain.frames(prior.solve(q, goal[None], duration_s=6.0)[0, -1]))
    assert float((end[:3, 3] - goal[:3, 3]).norm()) < 0.01
