"""The controller's robot model agrees with the simulated robot."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import make

from agent_aware_envs.robots import ROBOT_UIDS
from policies.robot_model import RobotModel


@pytest.mark.parametrize("robot", ROBOT_UIDS)
def test_integrated_inputs_match_the_tracked_motion(robot):
    env, base = make(robot_uids=robot)
    env.reset(seed=4)
    model = RobotModel.from_agent(base.agent)
    q0 = base.agent.robot.get_qpos()[0]
    rng = np.random.default_rng(0)
    u = rng.uniform(0.3 * model.velocity_lower.numpy(), 0.3 * model.velocity_upper.numpy()).astype(np.float32)
    steps = base.control_freq // 2
    for _ in range(steps):
        env.step(u)
    predicted = model.integrate(q0, torch.tensor(u).expand(1, steps, -1), 1.0 / base.control_freq)[0, -1]
    actual = base.agent.robot.get_qpos()[0]
    # the PI loop lags the reference by a few milliseconds of motion
    assert torch.allclose(predicted, actual, atol=0.02), (predicted - actual).abs().max()


def test_spheres_sit_on_their_links(oven):
    _, base = oven
    model = RobotModel.from_agent(base.agent)
    centres = model.sphere_centres(model.chain.frames(base.agent.robot.get_qpos()[0]))
    for index in model.spheres.link_index.unique().tolist():
        name = model.chain.link_names[index]
        low, high = base.agent.robot.links_map[name]._objs[0].compute_global_aabb_tight()
        inside = centres[model.spheres.link_index == index].numpy()
        assert np.all(inside >= low - 1e-3) and np.all(inside <= high + 1e-3), name
    finger = model.spheres.link_index == model.chain.link_index("finger")
    assert float(model.spheres.radii[finger].min()) == pytest.approx(0.008)


def test_arm_reach_is_the_shoulder_to_tip_distance(oven):
    _, base = oven
    model = RobotModel.from_agent(base.agent)
    reach = model.reach(model.chain.frames(base.agent.robot.get_qpos()[0]))
    links = base.agent.robot.links_map
    expected = np.linalg.norm(links["finger_tip"].pose.p[0].numpy() - links["panda_link2"].pose.p[0].numpy())
    assert float(reach) == pytest.approx(expected, abs=1e-5)


def test_joint_order_must_match_the_urdf(oven):
    _, base = oven
    agent = base.agent
    with pytest.raises(ValueError, match="joint order"):
        RobotModel(agent.urdf_path, agent.joint_names[::-1], agent.velocity_lower, agent.velocity_upper)


def test_the_model_follows_jumpy_commands_at_the_acceleration_limits(oven):
    """Noisy, sampled commands: the model's rate-limited velocity matches what the PI reference does."""
    env, base = oven
    model = RobotModel.from_agent(base.agent)
    q0 = base.agent.robot.get_qpos()[0]
    rng = np.random.default_rng(1)
    steps = base.control_freq // 2
    commands = rng.uniform(0.6 * model.velocity_lower.numpy(), 0.6 * model.velocity_upper.numpy(),
                           size=(steps, model.n)).astype(np.float32)
    for command in commands:
        env.step(command)
    inputs = torch.tensor(commands)[None]
    dt = 1.0 / base.control_freq
    lagged = model.integrate(q0, inputs, dt)[0, -1]
    instant = RobotModel(base.agent.urdf_path, base.agent.joint_names, model.velocity_lower, model.velocity_upper,
                         base_frame_joints=base.agent.joint_names[:3]).integrate(q0, inputs, dt)[0, -1]
    actual = base.agent.robot.get_qpos()[0]
    assert (lagged - actual).abs().max() < 0.5 * (instant - actual).abs().max()
    assert (lagged - actual).abs().max() < 0.03
