"""Batched torch forward kinematics agree with SAPIEN's link poses."""

from __future__ import annotations

import numpy as np
import pytest
import sapien
import torch
from conftest import make

from policies.kinematics import KinematicChain

CHECKED_LINKS = dict(
    mobile_panda_finger=["base_link", "panda_link3", "panda_link7", "finger_tip"],
    floating_finger=["finger", "finger_tip"],
)


@pytest.mark.parametrize("robot", list(CHECKED_LINKS))
def test_forward_kinematics_match_the_simulator(robot):
    env, base = make(robot_uids=robot)
    env.reset(seed=0)
    chain = KinematicChain(base.agent.urdf_path, "finger_tip", dtype=torch.float64)
    assert chain.active_joint_names == [j.name for j in base.agent.robot.active_joints]
    rng = np.random.default_rng(0)
    low = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    high = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    samples = rng.uniform(low, high, size=(4, chain.n))
    batched = chain.forward(torch.tensor(samples))
    assert batched.shape == (4, len(chain.link_names), 4, 4)
    for k, q in enumerate(samples.astype(np.float32)):
        base.agent.robot.set_qpos(q[None])
        for name in CHECKED_LINKS[robot]:
            raw = base.agent.robot.links_map[name].pose.raw_pose[0].numpy()
            simulated = sapien.Pose(raw[:3], raw[3:]).to_transformation_matrix()
            assert np.allclose(batched[k, chain.link_index(name)].numpy(), simulated, atol=1e-5), name


def test_unknown_tip_link(oven):
    _, base = oven
    with pytest.raises(ValueError, match="'gripper'"):
        KinematicChain(base.agent.urdf_path, "gripper")


def test_general_axis_and_prismatic_joints(tmp_path):
    from scipy.spatial.transform import Rotation

    urdf = tmp_path / "arm.urdf"
    urdf.write_text("""<robot name="arm">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 1 0"/>\
<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="turn" type="revolute"><parent link="b"/><child link="c"/>
        <origin xyz="0.5 0 0" rpy="0.3 0 0"/><axis xyz="1 1 0"/>\
<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    </robot>""")
    chain = KinematicChain(str(urdf), "c", dtype=torch.float64)
    pose = chain.forward(torch.tensor([0.2, 0.7], dtype=torch.float64))[chain.link_index("c")].numpy()
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    expected = Rotation.from_rotvec([0.3, 0, 0]).as_matrix() @ Rotation.from_rotvec(0.7 * axis).as_matrix()
    assert np.allclose(pose[:3, :3], expected) and np.allclose(pose[:3, 3], [0.5, 0.2, 1.0])


def test_single_configuration_frames_are_kept_until_the_configuration_changes(oven):
    _, base = oven
    chain = KinematicChain(base.agent.urdf_path, "finger_tip")
    q = torch.zeros(chain.n)
    first = chain.frames(q)
    assert chain.frames(q.clone()) is first
    q[0] = 0.5  # the caller's tensor changed in place: the kept frames must not be served for it
    moved = chain.frames(q)
    assert moved is not first
    assert torch.allclose(moved[-1][1], chain.frames(q[None])[-1][1][0])
    assert torch.allclose(moved[-1][1] - first[-1][1], torch.tensor([0.5, 0.0, 0.0]), atol=1e-6)
    tracked = q.clone().requires_grad_()
    assert chain.frames(tracked) is not moved and chain.frames(tracked)[-1][1].requires_grad
