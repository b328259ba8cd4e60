"""The two finger robots: kinematic structure, finger geometry, control modes, collision-only loading."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import make, zero_action

from agent_aware_envs.robots import urdf
from agent_aware_envs.robots.agents import ROBOTS, FloatingFinger, MobilePandaFinger


def test_mobile_panda_finger_has_ten_dof_in_documented_order(oven):
    _, base = oven
    robot = base.agent.robot
    assert base.agent.n_q == 10 and robot.max_dof == 10
    assert [j.name for j in robot.active_joints] == MobilePandaFinger.joint_names
    assert MobilePandaFinger.joint_names[:3] == ["base_x_joint", "base_y_joint", "base_yaw_joint"]
    assert base.single_action_space.shape == (10,)
    assert np.allclose(base.single_action_space.high[:3], [0.5, 0.5, 1.0])


def test_finger_is_an_8mm_by_7cm_cylinder_ending_at_the_tip(oven):
    _, base = oven
    finger = base.agent.robot.links_map["finger"]._objs[0]
    cylinders = [s for s in finger.get_collision_shapes() if type(s).__name__ == "PhysxCollisionShapeCylinder"]
    radii = sorted(round(float(s.radius), 4) for s in cylinders)
    lengths = sorted(round(2 * float(s.half_length), 4) for s in cylinders)
    assert urdf.FINGER_RADIUS in radii and urdf.FINGER_LENGTH in lengths
    flange = base.agent.robot.links_map["panda_link8"].pose.p[0].numpy()
    tip = base.agent.ee_link.pose.p[0].numpy()
    assert np.linalg.norm(tip - flange) == pytest.approx(urdf.FINGER_MOUNT_THICKNESS + urdf.FINGER_LENGTH, abs=1e-5)


def test_floating_finger_is_a_free_6dof_finger():
    env, base = make(robot_uids="floating_finger")
    env.reset(seed=0)
    assert base.agent.n_q == 6 and [j.name for j in base.agent.robot.active_joints] == FloatingFinger.joint_names
    assert "panda_link1" not in base.agent.robot.links_map
    obs, *_ = env.step(zero_action(base))
    assert obs.shape == (1, 6 + 6 + 4)
    # it starts level with the object, pointing at the world origin
    tip = base.agent.ee_link.pose.p[0].numpy()
    root = base.agent.robot.links_map["finger"].pose.p[0].numpy()
    direction = (tip - root) / np.linalg.norm(tip - root)
    to_origin = -np.array([*root[:2], 0.0]) / np.linalg.norm(root[:2])
    assert direction @ to_origin == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_generated_urdf_visuals_only_on_request(robot):
    path_for = ROBOTS[robot].urdf_file
    with_visual = ET.parse(path_for(True)).getroot()
    without = ET.parse(path_for(False)).getroot()
    assert len(list(with_visual.iter("visual"))) > 0
    assert len(list(without.iter("visual"))) == 0
    assert len(list(with_visual.iter("collision"))) == len(list(without.iter("collision")))
    for mesh in with_visual.iter("mesh"):
        assert mesh.get("filename").startswith(str(urdf.PANDA_DIR))


@pytest.mark.parametrize("mode", ["pi_joint_vel_normalized", "pd_joint_delta_pos"])
def test_other_control_modes(mode):
    env, base = make(control_mode=mode)
    env.reset(seed=0)
    assert np.allclose(base.single_action_space.low, -1) and np.allclose(base.single_action_space.high, 1)
    q0 = base.agent.robot.get_qpos()[0].numpy().copy()
    action = np.zeros(10, dtype=np.float32)
    action[3] = 1.0  # full-scale command on the first arm joint
    for _ in range(10):
        env.step(action)
    moved = base.agent.robot.get_qpos()[0].numpy() - q0
    assert moved[3] > 0.05 and np.abs(np.delete(moved, 3)).max() < 0.05


def test_normalized_mode_scales_to_physical_bounds():
    env, base = make(control_mode="pi_joint_vel_normalized")
    env.reset(seed=0)
    action = np.zeros(10, dtype=np.float32)
    action[4] = -0.5
    env.step(action)
    reference = base.agent.controller.velocity_reference[0]
    assert reference[4] == pytest.approx(-0.5 * 2.175, rel=1e-5)


def test_robots_are_registered_maniskill_agents():
    from mani_skill.agents.base_agent import BaseAgent
    from mani_skill.agents.registration import REGISTERED_AGENTS

    for uid, cls in ROBOTS.items():
        assert REGISTERED_AGENTS[uid].agent_cls is cls and issubclass(cls, BaseAgent)
