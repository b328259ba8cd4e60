"""Bad input raises a clear ValueError naming the bad value and the valid choices, and changes nothing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import zero_action

from agent_aware_envs.objects.procedural import sample_object


@pytest.mark.parametrize(
    "bad",
    [
        np.full(10, np.nan, dtype=np.float32),
        np.array([np.inf] + [0.0] * 9, dtype=np.float32),
        np.zeros(9, dtype=np.float32),
        np.zeros((2, 10), dtype=np.float32),
        "fast",
    ],
    ids=["nan", "inf", "short", "batch-of-2", "string"],
)
def test_bad_action_raises_and_leaves_state_unchanged(oven, bad):
    env, base = oven
    env.step(zero_action(base))
    before = base.get_state()
    controller_before = base.agent.controller.get_state()
    steps = int(base.elapsed_steps[0])
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    assert int(base.elapsed_steps[0]) == steps
    assert torch.equal(before, base.get_state())
    for key, value in base.agent.controller.get_state().items():
        assert np.array_equal(value, controller_before[key]), key


def test_torch_and_batched_actions_are_accepted(oven):
    env, base = oven
    env.step(torch.zeros(10))
    env.step(np.zeros((1, 10), dtype=np.float32))


@pytest.mark.parametrize(
    "kwargs, names",
    [
        (dict(protocol="fast"), ["'fast'", "sample", "full", "vatmart"]),
        (dict(robot_uids="ur5"), ["'ur5'", "mobile_panda_finger", "floating_finger"]),
        (dict(control_mode="pd_ee_pose"), ["'pd_ee_pose'", "pi_joint_vel", "pi_joint_vel_normalized"]),
        (dict(obs_mode="rgb+normals"), ["'rgb+normals'", "state", "state_dict", "pointcloud", "rgbd", "depth"]),
        (dict(joint_physics="heavy"), ["'heavy'", "calibrated", "paper", "paper-balanced", "damping-weighted"]),
        (dict(joint_physics=3.0), ["float", "paper", "JointPhysics"]),
    ],
)
def test_unknown_kwargs_name_the_valid_values(kwargs, names):
    with pytest.raises(ValueError) as err:
        gym.make("AgentAware/OpenOven-v0", **kwargs)
    for name in names:
        assert name in str(err.value)


def test_unknown_category_names_the_valid_categories():
    with pytest.raises(ValueError) as err:
        sample_object("fridge", np.random.default_rng(0))
    for name in ("'fridge'", "oven", "dishwasher", "safe", "table", "washing_machine"):
        assert name in str(err.value)


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the CPU-only error; a CUDA machine runs num_envs > 1")
def test_many_envs_without_cuda_is_a_clear_error():
    with pytest.raises(RuntimeError, match="num_envs=4 needs ManiSkill's GPU backend"):
        gym.make("AgentAware/OpenOven-v0", num_envs=4)


def test_unknown_kwarg_is_rejected():
    with pytest.raises(TypeError, match="door_colour"):
        gym.make("AgentAware/OpenOven-v0", door_colour="red")


def test_a_viewer_without_render_device_is_a_clear_error():
    with pytest.raises(RuntimeError, match="needs a SAPIEN render device.*'rgb_array' and 'sensors' work without one"):
        gym.make("AgentAware/OpenOven-v0", render_mode="human", render_backend="none")


def test_an_unknown_camera_backend_names_the_valid_ones():
    with pytest.raises(ValueError, match="valid camera backends: \\['auto', 'sapien', 'raycast'\\]"):
        gym.make("AgentAware/OpenOven-v0", camera_backend="kinect")
    with pytest.raises(RuntimeError, match="camera_backend='sapien' needs a SAPIEN render device"):
        gym.make("AgentAware/OpenOven-v0", camera_backend="sapien", render_backend="none")
