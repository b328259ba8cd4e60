"""The agent contract (:class:`policies.poses.PoseProposer`), checked on every agent ``baselines.list_agents()`` gives.

These are the in-repo ones, the entry-point example, and any added later.

Each is built from keyword options only (no env handle), proposes valid poses best first or says it has none
(``NoPoseError`` or ``[]``), gives the same poses for the same generator, keeps to that when the camera shows
nothing, and acts through the policy, which hands it the camera's cloud.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make

import baselines
from policies.policy import MPPIPolicy
from policies.poses import InteractionPose, NoPoseError, PoseProposer, ProposalContext, no_camera
from policies.robot_model import RobotModel

AGENTS = baselines.list_agents()


@pytest.fixture(scope="module")
def scenes():
    """An oven to open and one to close, each reset, with the robot's model and a cloud of its camera."""
    out = {}
    for env_id in ("AgentAware/OpenOven-v0", "AgentAware/CloseOven-v0"):
        env, base = make(env_id, protocol="full")
        obs, _ = env.reset(seed=1)
        cloud = base.sensor.observe(np.random.default_rng(1))
        out[env_id] = (env, base, obs, cloud, RobotModel.from_agent(base.agent))
    yield out
    for env, *_ in out.values():
        env.close()


def _context(scene, seed: int = 0, observe_cloud=None) -> ProposalContext:
    _, base, obs, cloud, robot = scene
    return ProposalContext(base.object_model, float(base.target_qpos[0]), base.task_direction,
                           np.random.default_rng(seed), robot_q=obs[0, :robot.n].numpy(), robot=robot,
                           observe_cloud=observe_cloud or (lambda: cloud), robot_contacts=base.robot_contacts_at)


def _proposal(agent, scene, context) -> list[InteractionPose] | None:
    """What the agent proposes, or None where it says it has no pose."""
    try:
        poses = agent.propose(scene[2], context)
    except NoPoseError as error:
        assert str(error), "a NoPoseError says why"
        return None
    assert isinstance(poses, list)
    return poses or None


def _assert_valid(poses: list[InteractionPose], base) -> None:
    centre = base.object_model.pose[:3, 3]
    for pose in poses:
        assert isinstance(pose, InteractionPose) and np.all(np.isfinite(pose.point)) and np.isfinite(pose.score)
        assert np.linalg.norm(pose.point - centre) < 1.5  # on or near the object
        assert np.allclose(pose.rotation.T @ pose.rotation, np.eye(3), atol=1e-5)
        assert np.linalg.det(pose.rotation) == pytest.approx(1.0, abs=1e-5)
    scores = [pose.score for pose in poses]
    assert scores == sorted(scores, reverse=True)  # best first


def test_the_contract_covers_the_in_repo_agents_and_the_entry_point_example():
    assert {"random", "oracle", "agent_aware", "ee_aware", "ee_aware_ik", "ee_aware_ik_collision",
            "centre_push"} <= set(AGENTS), \
        "scripts/setup.sh installs tests/example_agent"


@pytest.mark.parametrize("name", AGENTS)
def test_an_agent_keeps_the_contract(name, scenes):
    agent = baselines.make_agent(name)
    assert isinstance(agent, PoseProposer)
    for scene in scenes.values():
        poses = _proposal(agent, scene, _context(scene))
        assert poses is not None, f"{name} proposes on an unobstructed view of the oven"
        _assert_valid(poses, scene[1])
        again = _proposal(baselines.make_agent(name), scene, _context(scene))
        assert [p.matrix.tolist() for p in again] == [p.matrix.tolist() for p in poses]  # same generator, same poses
        # a cloud without the part, or no cloud at all: poses from other knowledge, or none, never another error
        _, _, _, cloud, _ = scene
        hidden = {**cloud, "movable_mask": np.zeros_like(cloud["movable_mask"])}
        for observe in (lambda hidden=hidden: hidden, no_camera):
            blind = _proposal(agent, scene, _context(scene, observe_cloud=observe))
            if blind is not None:
                _assert_valid(blind, scene[1])


@pytest.mark.parametrize("name", AGENTS)
def test_an_agent_acts_through_the_policy(name, scenes):
    env, base, obs, _, _ = scenes["AgentAware/OpenOven-v0"]
    env.reset(seed=1)
    policy = MPPIPolicy(baselines.make_agent(name), env, seed=1)
    policy.reset(obs, None)
    action = policy.act(obs)
    assert action.shape == base.single_action_space.shape and np.all(np.isfinite(action))
    assert policy.tried or policy.scheduler.missing_poses == 1  # it proposed, or said it had no pose
