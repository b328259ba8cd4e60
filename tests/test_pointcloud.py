"""``obs_mode="pointcloud"``: the robot's depth camera sees the scene's collision geometry where it is."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import make, needs_render_device

from agent_aware_envs.sensors import SEGMENTATION_IDS, DepthCameraConfig
from policies.geometry import PrimitiveSet, min_signed_distance


def _distance(primitives, points: np.ndarray) -> np.ndarray:
    sets = [PrimitiveSet.from_primitives(primitives, kind, torch.float64) for kind in ("box", "cylinder")]
    return min_signed_distance(sets, torch.tensor(points, dtype=torch.float64)).numpy()


BACKENDS = [pytest.param("raycast"), pytest.param("sapien", marks=needs_render_device)]


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_cloud_lies_on_the_geometry_and_the_mask_selects_exactly_the_door(backend):
    env, base = make("AgentAware/OpenOven-v0", obs_mode="pointcloud", protocol="full", camera_backend=backend)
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
    on_door, on_frame, on_ground = (mask, segmentation == SEGMENTATION_IDS["object_base"],
                                    segmentation == SEGMENTATION_IDS["ground"])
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_normals_are_unit_and_face_the_camera(backend):
    env, base = make("AgentAware/CloseOven-v0", obs_mode="pointcloud", camera_backend=backend)
    obs, _ = env.reset(seed=1)
    xyz, normal = obs["xyz"][0].numpy(), obs["normal"][0].numpy()
    assert np.allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-5)
    camera = base.sensor.camera_pose()[:3, 3]
    assert bool(np.all(((camera - xyz) * normal).sum(1) > 0))
    ground = obs["segmentation"][0].numpy() == SEGMENTATION_IDS["ground"]
    # the ray caster has the geometry's normals; the rendered image's come from neighbouring depths
    assert np.allclose(normal[ground], [0.0, 0.0, 1.0], atol=1e-5 if backend == "raycast" else 1e-3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_cloud_and_the_camera_is_configurable(backend):
    small = DepthCameraConfig(width=64, height=48, num_points=500)
    clouds = []
    for _ in range(2):
        env, base = make("AgentAware/OpenSafe-v0", obs_mode="pointcloud", camera=small, camera_backend=backend)
        obs, _ = env.reset(seed=5)
        obs, *_ = env.step(np.zeros(10, dtype=np.float32))
        clouds.append(obs)
        assert obs["xyz"].shape == (1, 500, 3) and env.observation_space["xyz"].shape == (1, 500, 3)
    assert all(torch.equal(clouds[0][key], clouds[1][key]) for key in clouds[0])
    # 64 x 48 px hold fewer returns than 5000 points: all of them, then repeats
    env, base = make("AgentAware/OpenSafe-v0", obs_mode="pointcloud",
                     camera=DepthCameraConfig(width=64, height=48, num_points=5000),
                     camera_backend=backend)
    obs, _ = env.reset(seed=5)
    assert len(np.unique(obs["xyz"][0].numpy(), axis=0)) <= 64 * 48


def test_camera_settings_are_checked():
    with pytest.raises(ValueError, match="near < far"):
        DepthCameraConfig(near=2.0, far=1.0)
    with pytest.raises(ValueError, match="fields of view"):
        DepthCameraConfig(fov_x_deg=190.0)
    with pytest.raises(TypeError, match="DepthCameraConfig"):
        make("AgentAware/OpenOven-v0", obs_mode="pointcloud", camera={"width": 10})


def _captures(base):
    """The same camera pose captured by both backends, and the ray caster."""
    pose = base.sensor.camera_pose()
    raycast = base.make_sensor("raycast").camera
    return base.make_sensor("sapien").camera.capture(pose), raycast.capture(pose), raycast


@needs_render_device
@pytest.mark.parametrize(("env_id", "seed", "arm_in_view"), [("AgentAware/OpenOven-v0", 4, False),
                                                             ("AgentAware/CloseDishwasher-v0", 1, False),
                                                             ("AgentAware/OpenTable-v0", 2, True)])
def test_the_two_backends_see_the_same_scene(env_id, seed, arm_in_view):
    import open3d as o3d

    env, base = make(env_id, obs_mode="pointcloud", camera_backend="sapien")
    env.reset(seed=seed)
    # the arm stretched forward, low, in front of the camera: its visual meshes are not its collision ones
    if arm_in_view:
        q = base.agent.robot.get_qpos().clone()
        q[0, 3:] = torch.tensor([0.0, 0.9, 0.0, -0.6, 0.0, 1.6, 0.785])
        base.agent.robot.set_qpos(q)
    rendered, cast, raycast = _captures(base)
    both = rendered.valid & cast.valid
    assert both.sum() > 0.95 * max(rendered.valid.sum(), cast.valid.sum())
    points = rendered.points(np.flatnonzero(rendered.valid))
    scene = o3d.t.geometry.RaycastingScene()
    for body in raycast._bodies:
        pose = body.pose().astype(np.float32)
        scene.add_triangles(o3d.core.Tensor((body.vertices @ pose[:3, :3].T + pose[:3, 3]).astype(np.float32)),
                            o3d.core.Tensor(body.triangles))
    distance = scene.compute_distance(o3d.core.Tensor(points["xyz"])).numpy()
    assert np.mean(distance < 0.005) >= 0.95
    movable = SEGMENTATION_IDS["movable"]
    assert np.mean((rendered.segmentation[both] == movable) == (cast.segmentation[both] == movable)) >= 0.98
    if arm_in_view:
        assert np.sum(rendered.segmentation[rendered.valid] == SEGMENTATION_IDS["robot"]) > 1000
    env.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_depth_noise_moves_points_along_their_rays_and_drops_depth_edges(backend):
    from agent_aware_envs.sensors import DepthNoise
    from agent_aware_envs.sensors.camera import depth_edges

    noise = DepthNoise(sigma_m=0.002, sigma_per_m=0.0, edge_jump_m=0.05)
    exact, noisy = (make("AgentAware/OpenOven-v0", camera_backend=backend,
                         camera=DepthCameraConfig(depth_noise=model))[1] for model in (None, noise))
    for base in (exact, noisy):
        base.reset(seed=4)
    clean = exact.sensor.camera.capture(exact.sensor.camera_pose())
    rng = np.random.default_rng(0)
    shaken = noise.apply(clean, rng)
    kept = np.flatnonzero(shaken.valid)
    assert 0.9 * clean.valid.sum() < len(kept) < clean.valid.sum()  # the depth edges (door, handle, horizon) go
    assert np.std(shaken.depth[kept] - clean.depth[kept]) == pytest.approx(0.002, rel=0.05)
    # the dropped pixels are the depth edges: beside a jump to another surface, or to nothing
    dropped = clean.valid & ~shaken.valid
    assert np.array_equal(dropped.reshape(-1, clean.width),
                          depth_edges(np.where(clean.valid, clean.depth, np.inf).reshape(-1, clean.width), 0.05))
    edge = np.flatnonzero(dropped)
    row, column = np.divmod(edge, clean.width)
    depth = np.where(clean.valid, clean.depth, np.inf).reshape(-1, clean.width)
    steps = [np.abs(depth[np.clip(row + dr, 0, depth.shape[0] - 1), np.clip(column + dc, 0, clean.width - 1)]
                    - depth[row, column])
             for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))]
    assert np.all(np.max(steps, axis=0) > 0.05)
    # the env's clouds carry it: the same seed gives the same noisy cloud, and it differs from the exact one
    cloud = noisy.sensor.observe(np.random.default_rng(1))
    assert np.array_equal(cloud["xyz"], noisy.sensor.observe(np.random.default_rng(1))["xyz"])
    assert not np.array_equal(cloud["xyz"], exact.sensor.observe(np.random.default_rng(1))["xyz"])
    with pytest.raises(ValueError, match=">= 0"):
        DepthNoise(sigma_m=-1.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_drop_floor_puts_every_point_on_the_robot_or_the_object(backend):
    clouds = {}
    for drop in (False, True):
        env, base = make("AgentAware/OpenOven-v0", obs_mode="pointcloud", camera_backend=backend,
                         camera=DepthCameraConfig(drop_floor=drop))
        obs, _ = env.reset(seed=4)
        clouds[drop] = obs["segmentation"][0].numpy(), obs["movable_mask"][0].numpy()
        env.close()
    ground = SEGMENTATION_IDS["ground"]
    assert np.mean(clouds[False][0] == ground) > 0.5
    assert not np.any(clouds[True][0] == ground) and clouds[True][1].sum() > 3 * clouds[False][1].sum()


def _maniskill_style_consumer(obs: dict) -> dict:
    """What code written for ManiSkill's ``pointcloud`` observations reads, in its keys and shapes."""
    cloud = obs["pointcloud"]
    xyzw = cloud["xyzw"][0]
    points = xyzw[xyzw[:, 3] > 0, :3]  # ManiSkill marks the points that are returns with w = 1
    camera = next(iter(obs["sensor_param"].values()))
    homogeneous = torch.cat([points, torch.ones(len(points), 1)], dim=1)
    in_camera = homogeneous @ camera["extrinsic_cv"][0].T
    pixels = in_camera @ camera["intrinsic_cv"][0].T
    return dict(points=points, depth=in_camera[:, 2], pixels=pixels[:, :2] / pixels[:, 2:],
                rgb=cloud["rgb"][0], segmentation=cloud["segmentation"][0, :, 0], qpos=obs["agent"]["qpos"][0],
                cam2world_gl=camera["cam2world_gl"][0], extrinsic_cv=camera["extrinsic_cv"][0])


def test_code_written_for_maniskills_pointcloud_layout_runs_on_the_maniskill_layout():
    """The same cloud as the suite's layout, in ManiSkill's keys; the camera's parameters project it into its image."""
    env, base = make("AgentAware/CloseSafe-v0", obs_mode="pointcloud", pointcloud_layout="maniskill")
    obs, _ = env.reset(seed=2)
    read = _maniskill_style_consumer(obs)
    suite_env, _ = make("AgentAware/CloseSafe-v0", obs_mode="pointcloud")
    suite, _ = suite_env.reset(seed=2)
    assert (torch.equal(read["points"], suite["xyz"][0])
            and torch.equal(read["segmentation"].int(), suite["segmentation"][0]))
    config = base.camera_config
    assert bool((read["depth"] > 0).all())
    inside = (read["pixels"] >= 0) & (read["pixels"] <= torch.tensor([config.width, config.height]))
    assert bool(inside.all())  # every point seen through this camera, each at a pixel's centre
    assert float((read["pixels"] - 0.5 - (read["pixels"] - 0.5).round()).abs().max()) < 0.01
    to_gl = torch.diag(torch.tensor([1.0, -1.0, -1.0, 1.0]))
    world_to_camera = torch.linalg.inv(read["cam2world_gl"] @ to_gl)[:3]
    assert torch.allclose(world_to_camera, read["extrinsic_cv"], atol=1e-5)
    assert read["rgb"].dtype == torch.uint8 and read["qpos"].shape == (base.agent.robot.dof[0],)
    assert env.observation_space.contains({key: _numpy(value) for key, value in obs.items()})
    env.close()
    suite_env.close()


def _numpy(value):
    return {key: _numpy(entry) for key, entry in value.items()} if isinstance(value, dict) else value.numpy()
