"""The feasibility checks: whole-body IK onto a pose, the simulator's contact check, and the filtered agents."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import make

import baselines
from agent_aware_envs.robots.urdf import BASE_SIZE
from policies.ik import IKConfig, over_footprint, pose_error, solve_pose_ik
from policies.poses import ProposalContext, frame_along
from policies.robot_model import RobotModel


@pytest.fixture(scope="module")
def scene():
    env, base = make("AgentAware/CloseOven-v0", protocol="full")
    obs, _ = env.reset(seed=1)
    yield env, base, obs, RobotModel.from_agent(base.agent)
    env.close()


def _pose(point, direction) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = frame_along(np.asarray(direction, dtype=float))
    matrix[:3, 3] = point
    return matrix


def test_ik_reaches_poses_the_robot_can_take_within_tolerance_and_limits(scene):
    _, base, _, robot = scene
    q0 = base.agent.robot.get_qpos()[0].numpy()
    rng = np.random.default_rng(0)
    for _ in range(8):
        # a pose of the robot itself, base moved and arm anywhere: reachable by construction
        q = q0.copy()
        q[:2] += rng.uniform(-0.5, 0.5, 2)
        q[3:] = rng.uniform(robot.chain.lower[3:], robot.chain.upper[3:])
        pose = robot.ee_pose(robot.chain.frames(torch.tensor(q[None], dtype=torch.float32)))[0].numpy()
        if over_footprint(robot, torch.tensor(q[None]), torch.tensor(pose[:3, 3]), IKConfig().footprint_margin)[0]:
            continue
        result = solve_pose_ik(robot, pose, q0, rng)
        assert result.success and result.reason == ""
        solved = torch.tensor(result.q[None], dtype=torch.float32)
        assert float(pose_error(robot, solved, torch.tensor(pose, dtype=torch.float32))[0]) < 1e-2
        assert result.error < 1e-2 and 1 <= result.iterations <= 1000 and result.starts in (1, 21)
        assert np.all(result.q >= robot.chain.lower - 1e-6) and np.all(result.q <= robot.chain.upper + 1e-6)


def test_ik_refuses_a_pose_out_of_reach_after_every_restart(scene):
    _, base, _, robot = scene
    q0 = base.agent.robot.get_qpos()[0].numpy()
    result = solve_pose_ik(robot, _pose([0.5, 0.0, 3.0], [-1, 0, 0]), q0, np.random.default_rng(0))
    assert not result.success and result.starts == 21 and result.error > 1.0
    assert "no start converged" in result.reason
    fewer = solve_pose_ik(robot, _pose([0.5, 0.0, 3.0], [-1, 0, 0]), q0, np.random.default_rng(0),
                          IKConfig(restarts=3, max_iterations=20))
    assert not fewer.success and fewer.starts == 4 and fewer.iterations <= 20


def test_ik_refuses_a_finger_tip_over_the_base_footprint(scene):
    _, base, _, robot = scene
    q0 = base.agent.robot.get_qpos()[0].numpy()
    # a point just above the middle of the base, finger pointing down: the arm can get there, the robot may not
    point = np.array([q0[0], q0[1], 0.6])
    inside = over_footprint(robot, torch.tensor(q0[None]), torch.tensor(point), 0.0)
    assert bool(inside[0])
    far = point + np.array([np.cos(q0[2]), np.sin(q0[2]), 0.0]) * (BASE_SIZE[0] / 2 + 0.2)
    assert not bool(over_footprint(robot, torch.tensor(q0[None]), torch.tensor(far), 0.05)[0])
    result = solve_pose_ik(robot, _pose(point, [0, 0, -1]), q0, np.random.default_rng(0), IKConfig(restarts=2))
    if not result.success:  # the base may slide out from under the point; where it does not, the footprint says no
        assert "footprint" in result.reason or "converged" in result.reason
    else:
        solved = torch.tensor(result.q[None], dtype=torch.float32)
        assert not bool(over_footprint(robot, solved, torch.tensor(point, dtype=torch.float32), 0.05)[0])


def test_ik_settings_are_checked():
    with pytest.raises(ValueError, match="max_iterations"):
        IKConfig(max_iterations=0)


def test_robot_contacts_at_finds_the_robot_in_the_object_and_keeps_the_state(scene):
    _, base, _, _ = scene
    q0 = base.agent.robot.get_qpos()[0].numpy().copy()
    before = base.get_state()
    assert base.robot_contacts_at(q0) == []  # the start pose touches nothing
    # the base under the (raised) oven with the arm stretched up: the arm passes through its walls
    inside = q0.copy()
    inside[:2] = base.object_model.pose[:2, 3]
    inside[3:] = [0.0, 0.0, 0.0, -0.07, 0.0, 1.0, 0.0]
    contacts = base.robot_contacts_at(inside)
    assert {"panda_link1", "panda_link3"} <= {a for a, _, _ in contacts}
    assert all(d < 0 for _, _, d in contacts)
    assert [d for _, _, d in contacts] == sorted(d for _, _, d in contacts)
    assert all("finger" not in (a, b) for a, b, _ in contacts)
    assert torch.allclose(base.get_state(), before, atol=1e-6)


def _context(base, obs, robot, rng_seed=0, contacts=None):
    cloud = base.sensor.observe(np.random.default_rng(1))
    return ProposalContext(base.object_model, float(base.target_qpos[0]), base.task_direction,
                           np.random.default_rng(rng_seed), robot_q=obs[0, :robot.n].numpy(), robot=robot,
                           observe_cloud=lambda: cloud, robot_contacts=contacts or base.robot_contacts_at)


def test_a_filtered_agent_gives_the_ee_aware_pose_where_it_passes(scene):
    _, base, obs, robot = scene
    plain = baselines.make_agent("ee_aware").propose(obs, _context(base, obs, robot))[0]
    for name in ("ee_aware_ik", "ee_aware_ik_collision"):
        agent = baselines.make_agent(name)
        pose = agent.propose(obs, _context(base, obs, robot))[0]
        stats = agent.statistics
        assert stats.proposals == 1 and stats.tried >= 1
        if stats.tried == 1:  # the network's best pose passed: it is ee_aware's
            assert np.array_equal(pose.matrix, plain.matrix) and stats.passed == 1
        check = agent.check(pose, _context(base, obs, robot, rng_seed=3))
        assert stats.fell_back == 1 or check[0] == ""


def test_a_filtered_agent_falls_back_to_the_best_pose_and_counts_why(scene):
    _, base, obs, robot = scene
    plain = baselines.make_agent("ee_aware").propose(obs, _context(base, obs, robot))[0]
    never = IKConfig(max_iterations=1, restarts=0, tolerance=1e-9)
    agent = baselines.make_agent("ee_aware_ik", proposals=5, ik=never)
    assert np.array_equal(agent.propose(obs, _context(base, obs, robot))[0].matrix, plain.matrix)
    assert (agent.statistics.tried, agent.statistics.fell_back, agent.statistics.refusals) == (5, 1, {"ik": 5})
    touching = baselines.make_agent("ee_aware_ik_collision", proposals=3)
    context = _context(base, obs, robot, contacts=lambda q: [("panda_link5", "movable", -0.01)])
    assert np.array_equal(touching.propose(obs, context)[0].matrix, plain.matrix)
    assert touching.statistics.refusals.get("contact", 0) + touching.statistics.refusals.get("ik", 0) == 3
    assert touching.statistics.refusals.get("contact", 0) >= 1


def test_a_collision_filtered_agent_needs_the_contact_check(scene):
    _, base, obs, robot = scene
    context = ProposalContext(base.object_model, float(base.target_qpos[0]), base.task_direction,
                              np.random.default_rng(0), robot_q=obs[0, :robot.n].numpy(), robot=robot)
    with pytest.raises(ValueError, match="robot_contacts"):
        baselines.make_agent("ee_aware_ik_collision").propose(obs, context)
    with pytest.raises(ValueError, match="proposals"):
        baselines.make_agent("ee_aware_ik", proposals=0)
