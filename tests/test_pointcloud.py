"""``obs_mode="pointcloud"``: the robot's depth camera sees the scene's collision geometry where it is."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import make

from agent_aware_envs.sensors import SEGMENTATION_IDS, DepthCameraConfig
from policies.geometry import PrimitiveSet, min_signed_distance


def _distance(primitives, points: np.ndarray) -> np.ndarray:
    sets = [PrimitiveSet.from_primitives(primitives, kind, torch.float64) for kind in ("box", "cylinder")]
    return min_signed_distance(sets, torch.tensor(points, dtype=torch.float64)).numpy()


def test_the_cloud_lies_on_the_geometry_and_the_mask_selects_exactly_the_door():
    env, base = make("AgentAware/OpenOven-v0", obs_mode="pointcloud", protocol="full")
    obs, _ = env.reset(seed=4)
    model = base.object_model
    # put the camera 2 m in front of the closed door's face, facing it (the object's front faces +x)
    face = max(float(p.corners()[:, 0].max()) for p in model.movable_geometry)
    front = np.array([face + 2.0 + base.camera_config.mount_xyz[0], model.pose[1, 3]])
    q = base.agent.robot.get_qpos().clone()
    q[0, :3] = torch.tensor([front[0], front[1], math.pi])
    base.agent.robot.set_qpos(q)
    obs = base.get_obs()
    xyz, segmentation, mask = (obs[key][0].numpy() for key in ("xyz", "segmentation", "movable_mask"))
    assert xyz.shape == (base.camera_config.num_points, 3)
    door = _distance(model.movable_geometry + model.handle_geometry, xyz)
    frame = _distance(model.base_geometry, xyz)
    on_door, on_frame, on_ground = mask, segmentation == SEGMENTATION_IDS["object_base"], segmentation == SEGMENTATION_IDS["ground"]
    assert on_door.sum() > 1000 and on_frame.sum() > 50 and on_ground.sum() > 1000
    # every point on its body's surface to < 5 mm, seen from 2 m
    camera = base.sensor.camera_pose()[:3, 3]
    assert np.median(np.linalg.norm(xyz[on_door] - camera, axis=1)) == pytest.approx(2.0, abs=0.1)
    assert np.abs(door[on_door]).max() < 0.005
    assert np.abs(frame[on_frame]).max() < 0.005
    assert np.abs(xyz[on_ground, 2]).max() < 0.005
    # the mask is exactly the points on the door's surface (points on a seam, within 1 mm of door and
    # frame both, decide nothing)
    seam = (np.abs(door) < 0.001) & (np.abs(frame) < 0.001)
    assert np.sum(~seam & (mask != (np.abs(door) < 0.001))) == 0 and seam.sum() < 50
    assert bool(np.all(mask == (segmentation == SEGMENTATION_IDS["movable"])))


def test_normals_are_unit_and_face_the_camera(oven):
    env, base = make("AgentAware/CloseOven-v0", obs_mode="pointcloud")
    obs, _ = env.reset(seed=1)
    xyz, normal = obs["xyz"][0].numpy(), obs["normal"][0].numpy()
    assert np.allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-5)
    camera = base.sensor.camera_pose()[:3, 3]
    assert bool(np.all(((camera - xyz) * normal).sum(1) > 0))
    ground = obs["segmentation"][0].numpy() == SEGMENTATION_IDS["ground"]
    assert np.allclose(normal[ground], [0.0, 0.0, 1.0], atol=1e-5)


def test_same_seed_same_cloud_and_the_camera_is_configurable():
    small = DepthCameraConfig(width=64, height=48, num_points=500)
    clouds = []
    for _ in range(2):
        env, base = make("AgentAware/OpenSafe-v0", obs_mode="pointcloud", camera=small)
        obs, _ = env.reset(seed=5)
        obs, *_ = env.step(np.zeros(10, dtype=np.float32))
        clouds.append(obs)
        assert obs["xyz"].shape == (1, 500, 3) and env.observation_space["xyz"].shape == (1, 500, 3)
    assert all(torch.equal(clouds[0][key], clouds[1][key]) for key in clouds[0])
    # 64 x 48 px hold fewer returns than 5000 points: all of them, then repeats
    env, base = make("AgentAware/OpenSafe-v0", obs_mode="pointcloud", camera=DepthCameraConfig(width=64, height=48, num_points=5000))
    obs, _ = env.reset(seed=5)
    assert len(np.unique(obs["xyz"][0].numpy(), axis=0)) <= 64 * 48


def test_camera_settings_are_checked():
    with pytest.raises(ValueError, match="near < far"):
        DepthCameraConfig(near=2.0, far=1.0)
    with pytest.raises(ValueError, match="fields of view"):
        DepthCameraConfig(fov_x_deg=190.0)
    with pytest.raises(TypeError, match="DepthCameraConfig"):
        make("AgentAware/OpenOven-v0", obs_mode="pointcloud", camera={"width": 10})
