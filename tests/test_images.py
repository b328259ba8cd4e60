"""ManiSkill's image obs modes: the robot's camera under ``sensor_data`` / ``sensor_param``, on either backend."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import make, needs_render_device

from agent_aware_envs.sensors import SEGMENTATION_IDS, DepthCameraConfig

SMALL = DepthCameraConfig(width=64, height=56)
BACKENDS = [pytest.param("raycast"), pytest.param("sapien", marks=needs_render_device)]


def _world(position_mm: torch.Tensor, cam2world_gl: torch.Tensor) -> np.ndarray:
    """(P, 3) world points of position pixels (P, 3) in the camera's OpenGL frame, millimetres."""
    points = position_mm.double().numpy() / 1000.0
    pose = cam2world_gl.double().numpy()
    return points @ pose[:3, :3].T + pose[:3, 3]


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_images_are_maniskills_textures_of_the_robots_camera(backend):
    env, base = make("AgentAware/OpenOven-v0", obs_mode="rgb+depth+segmentation+position", camera=SMALL,
                     camera_backend=backend)
    obs, _ = env.reset(seed=3)
    assert list(obs) == ["agent", "extra", "sensor_param", "sensor_data"] and list(obs["sensor_data"]) == ["camera"]
    images, camera = obs["sensor_data"]["camera"], obs["sensor_param"]["camera"]
    assert images["rgb"].shape == (1, 56, 64, 3) and images["rgb"].dtype == torch.uint8
    assert all(images[key].dtype == torch.int16 for key in ("depth", "segmentation", "position"))
    depth, segmentation, position = images["depth"][0, ..., 0], images["segmentation"][0, ..., 0], images["position"][0]
    # depth is minus the OpenGL z, and 0 exactly where nothing returned (the point at the camera's centre)
    assert torch.equal(depth, -position[..., 2])
    assert torch.equal(depth == 0, (position == 0).all(-1))
    # the movable part's pixels, taken to the world by cam2world_gl, lie on the door the point cloud sees
    door = _world(position[segmentation == SEGMENTATION_IDS["movable"]], camera["cam2world_gl"][0])
    assert len(door) > 50
    cloud = base.sensor.observe(np.random.default_rng(0))
    seen = cloud["xyz"][cloud["movable_mask"]]
    nearest = np.min(np.linalg.norm(door[:, None] - seen[None], axis=-1), axis=1)
    assert np.quantile(nearest, 0.95) < 0.02
    # the intrinsics and extrinsics are ManiSkill's: K [R | t] maps a door pixel's world point onto its pixel
    rows, columns = np.nonzero((segmentation == SEGMENTATION_IDS["movable"]).numpy())
    homogeneous = np.concatenate([door, np.ones((len(door), 1))], axis=1)
    pixels = homogeneous @ (camera["intrinsic_cv"][0].double() @ camera["extrinsic_cv"][0].double()).numpy().T
    assert np.abs(pixels[:, :2] / pixels[:, 2:] - np.stack([columns + 0.5, rows + 0.5], axis=1)).max() < 0.05
    assert base.observation_space.contains(_numpy(obs))
    env.close()


def _numpy(obs):
    return {key: _numpy(value) if isinstance(value, dict) else value.numpy() for key, value in obs.items()}


@needs_render_device
def test_both_backends_give_the_same_depth_image():
    depths = {}
    for backend in ("sapien", "raycast"):
        env, _ = make("AgentAware/CloseDishwasher-v0", obs_mode="depth+segmentation", camera=SMALL,
                      camera_backend=backend)
        obs, _ = env.reset(seed=1)
        depths[backend] = obs["sensor_data"]["camera"]["depth"][0, ..., 0].numpy().astype(np.int64)
        env.close()
    both = (depths["sapien"] > 0) & (depths["raycast"] > 0)
    assert both.sum() > 0.95 * max((depths["sapien"] > 0).sum(), (depths["raycast"] > 0).sum())
    assert np.mean(np.abs(depths["sapien"][both] - depths["raycast"][both]) <= 5) > 0.95


def test_each_named_mode_gives_its_textures_and_the_state_modes_add_the_state():
    expected = {"rgbd": ["rgb", "depth"], "rgb": ["rgb"], "depth": ["depth"], "segmentation": ["segmentation"],
                "depth+rgb": ["rgb", "depth"], "sensor_data": ["Color", "PositionSegmentation"]}
    for mode, textures in expected.items():
        env, _ = make("AgentAware/CloseSafe-v0", obs_mode=mode, camera=SMALL)
        obs, _ = env.reset(seed=0)
        assert list(obs["sensor_data"]["camera"]) == textures, mode
        env.close()
    env, _ = make("AgentAware/CloseSafe-v0", obs_mode="sensor_data", camera=SMALL)
    raw = env.reset(seed=0)[0]["sensor_data"]["camera"]
    assert raw["Color"].dtype == torch.float32 and raw["Color"][..., 3].eq(1.0).all()
    assert raw["PositionSegmentation"].shape == (1, 56, 64, 4)
    env.close()
    env, base = make("AgentAware/CloseSafe-v0", obs_mode="rgb+state", camera=SMALL)
    obs, _ = env.reset(seed=0)
    state, _ = make("AgentAware/CloseSafe-v0", obs_mode="state")
    assert list(obs) == ["sensor_param", "sensor_data", "state"]
    assert torch.equal(obs["state"], state.reset(seed=0)[0])
    env.close()
    state.close()


def test_same_seed_same_images_with_depth_noise():
    from agent_aware_envs.sensors import DepthNoise

    noisy = DepthCameraConfig(width=64, height=56, depth_noise=DepthNoise())
    env, _ = make("AgentAware/OpenSafe-v0", obs_mode="depth", camera=noisy)
    first = env.reset(seed=5)[0]["sensor_data"]["camera"]["depth"].clone()
    stepped = env.step(torch.zeros(env.action_space.shape))[0]["sensor_data"]["camera"]["depth"]
    assert torch.equal(env.reset(seed=5)[0]["sensor_data"]["camera"]["depth"], first)
    assert not torch.equal(stepped, first)  # the noise is drawn anew each step
    env.close()


def test_code_written_for_maniskills_rgbd_runs_unchanged():
    """ManiSkill's own FlattenRGBDObservationWrapper, as its PPO baseline on RGB uses it."""
    import gymnasium as gym
    from mani_skill.utils.wrappers.flatten import FlattenRGBDObservationWrapper

    env = FlattenRGBDObservationWrapper(gym.make("AgentAware/OpenTable-v0", obs_mode="rgbd", camera=SMALL),
                                        rgb=True, depth=True, state=True)
    obs, _ = env.reset(seed=2)
    assert list(env.observation_space.keys()) == ["depth", "rgb", "state"]
    assert obs["rgb"].shape == (1, 56, 64, 3) and obs["depth"].shape == (1, 56, 64, 1) and obs["state"].shape == (1, 24)
    assert env.observation_space.contains({key: value.numpy() for key, value in obs.items()})
    env.close()


def test_modes_the_camera_cannot_give_are_clear_errors():
    with pytest.raises(ValueError, match=r"no 'normal' texture .*pointcloud.*its textures: \['rgb', 'depth'"):
        make(obs_mode="rgb+normal")
    with pytest.raises(ValueError, match=r"no 'albedo' texture \(the objects are untextured"):
        make(obs_mode="albedo")
    with pytest.raises(ValueError, match=r"unknown obs_mode 'rgbx'; valid obs modes: \['state', .*'rgbd'\], or the "
                                         r"camera's textures"):
        make(obs_mode="rgbx")
    with pytest.raises(ValueError, match="unknown part 'pointcloud'"):
        make(obs_mode="rgb+pointcloud")
    with pytest.raises(ValueError, match="unknown part 'rgbd'"):  # a name of its own, as in ManiSkill
        make(obs_mode="rgbd+segmentation")
    with pytest.raises(ValueError, match="int16 millimetres, up to 32.767 m; the camera's far is 40"):
        make(obs_mode="depth", camera=DepthCameraConfig(far=40.0))


def test_obs_mode_none_gives_maniskills_empty_observation():
    """ManiSkill's mode for planners: no observation.

    Gymnasium's checker refuses any empty observation space by rule ("An empty Dict observation space is not
    allowed"), so this mode is checked here instead.
    """
    env, base = make("AgentAware/OpenOven-v0", obs_mode="none")
    obs, info = env.reset(seed=0)
    assert obs == {} and len(base.single_observation_space.spaces) == 0
    obs, reward, *_ = env.step(torch.zeros(env.action_space.shape))
    assert obs == {} and reward.shape == (1,) and "success" in info
    env.close()
