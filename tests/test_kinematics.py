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
