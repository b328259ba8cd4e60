"""``render_mode="rgb_array"``: SAPIEN's shaded image with a render device, else ray-cast images; ``"sensors"``.

Without one the images are ray-cast and shaded by segmentation (``render_backend="none"`` here, and a hidden device in
a subprocess).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make, needs_render_device

from agent_aware_envs.sensors.render import BACKGROUND, SEGMENT_COLOURS, VIEW_CAMERA, look_at
from agent_aware_envs.wrappers import make_numpy_env


def test_rgb_array_is_a_shaded_segmentation_image():
    env = make_numpy_env("AgentAware/OpenOven-v0", render_mode="rgb_array", render_backend="none")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (VIEW_CAMERA.height, VIEW_CAMERA.width, 3) and image.dtype == np.uint8
    # sky above the horizon, and the door's orange (lit somewhere between 35% and 100%) on screen
    assert np.all(image[0] == BACKGROUND)
    orange = np.array(SEGMENT_COLOURS[3], dtype=float)
    ratio = image.reshape(-1, 3) / orange
    door = (np.ptp(ratio, axis=1) < 0.05) & (ratio[:, 0] > 0.3)
    assert door.sum() > 200
    # the image follows the scene: driving the robot changes it
    before = image.copy()
    for _ in range(20):
        env.step(np.array([0.5] + [0.0] * 9, dtype=np.float32))
    assert np.any(env.render() != before)


@needs_render_device
def test_rgb_array_with_a_render_device_is_sapiens_shaded_image():
    env = make_numpy_env("AgentAware/OpenOven-v0", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (VIEW_CAMERA.height, VIEW_CAMERA.width, 3) and image.dtype == np.uint8
    cast = make_numpy_env("AgentAware/OpenOven-v0", render_mode="rgb_array", render_backend="none")
    cast.reset(seed=0)
    # SAPIEN's lit materials over its own background, not the ray caster's segment colours over its sky
    assert not np.all(image[0] == BACKGROUND) and np.abs(image.astype(int) - cast.render()).mean() > 10
    # the door's blue material is on screen
    blue = (image[..., 2].astype(int) - image[..., 0] > 60)
    assert blue.sum() > 200
    before = image.copy()
    for _ in range(20):
        env.step(np.array([0.5] + [0.0] * 9, dtype=np.float32))
    assert np.any(env.render() != before)


def test_without_a_render_device_every_image_and_cloud_is_ray_cast():
    """A process that finds no Vulkan device (the device hidden, as on a machine without one)."""
    import os
    import subprocess
    import sys

    code = """
import numpy as np, pytest, gymnasium as gym, agent_aware_envs
from agent_aware_envs.tasks.articulated import render_device_available
assert not render_device_available()
env = gym.make("AgentAware/OpenOven-v0", obs_mode="pointcloud", render_mode="rgb_array")
obs, _ = env.reset(seed=0)
assert env.unwrapped.camera_backend == "raycast" and obs["xyz"].shape == (1, 10000, 3)
assert env.render().shape == (1, 512, 512, 3)
with pytest.raises(RuntimeError, match="camera_backend='sapien' needs a SAPIEN render device"):
    gym.make("AgentAware/OpenOven-v0", camera_backend="sapien")
print("ray-cast everywhere")
"""
    hidden = {**os.environ, "VK_ICD_FILENAMES": "/nonexistent/no-such-icd.json"}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=hidden, timeout=300)
    assert run.returncode == 0 and "ray-cast everywhere" in run.stdout, run.stderr[-3000:]


def test_look_at_points_the_optical_axis_at_the_target():
    pose = look_at((3.0, -2.0, 2.0), (0.0, 0.0, 0.5))
    assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3))
    assert np.isclose(np.linalg.det(pose[:3, :3]), 1.0)
    forward = pose[:3, 2]
    assert np.allclose(forward, -np.array([3.0, -2.0, 1.5]) / np.linalg.norm([3.0, -2.0, 1.5]))
    assert pose[2, 1] < 0  # image y (down) points down in the world
    with pytest.raises(ValueError, match="parallel"):
        look_at((0.0, 0.0, 2.0), (0.0, 0.0, 0.0))


def test_raw_env_renders_batched():
    env, _ = make("AgentAware/CloseSafe-v0", render_mode="rgb_array")
    env.reset(seed=2)
    assert tuple(env.render().shape) == (1, VIEW_CAMERA.height, VIEW_CAMERA.width, 3)


def test_point_scores_plot(tmp_path):
    from agent_aware_envs.sensors.plots import plot_point_scores

    rng = np.random.default_rng(0)
    points = rng.uniform(-0.3, 0.3, size=(500, 3))
    path = plot_point_scores(points, rng.uniform(size=500), str(tmp_path / "scores.png"), title="t",
                             marker=points[0], context=points[:50] + 0.5)
    assert (tmp_path / "scores.png").stat().st_size > 10_000 and path.endswith("scores.png")
    with pytest.raises(ValueError, match="points"):
        plot_point_scores(points[:, :2], np.zeros(500), str(tmp_path / "bad.png"))
    narrow = 0.4 + 0.1 * rng.uniform(size=500)
    plot_point_scores(points, narrow, str(tmp_path / "own_range.png"), score_range=None)
    assert (tmp_path / "own_range.png").stat().st_size > 10_000


def test_score_limits_take_the_range_given_or_the_scores_own():
    from agent_aware_envs.sensors.plots import score_limits

    scores = np.array([0.42, 0.47, 0.45])
    assert score_limits(scores, (0.0, 1.0)) == (0.0, 1.0)
    assert score_limits(scores, None) == (0.42, 0.47)
    low, high = score_limits(np.full(4, 0.3), None)  # all equal: a hair either way, not an empty scale
    assert low < 0.3 < high and high - low < 1e-5
    with pytest.raises(ValueError, match="low < high"):
        score_limits(scores, (0.5, 0.5))


def test_gymnasium_record_video_writes_an_mp4(tmp_path):
    import gymnasium as gym
    import imageio.v2 as imageio

    env = gym.wrappers.RecordVideo(make_numpy_env("AgentAware/OpenOven-v0", render_mode="rgb_array"),
                                   str(tmp_path / "videos"), episode_trigger=lambda episode: True)
    env.reset(seed=0)
    for _ in range(15):
        env.step(np.zeros(10, dtype=np.float32))
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    assert imageio.get_reader(video).count_frames() == 16  # the reset frame and one per step


@pytest.mark.parametrize("render_backend", ["auto", "none"])
def test_sensors_render_mode_shows_the_robot_cameras_picture(render_backend):
    """ManiSkill's ``render_mode="sensors"``: the depth camera's view, with a render device and without.

    ``auto`` takes the SAPIEN camera where a render device exists; ``none`` ray-casts.
    """
    env, _ = make("AgentAware/OpenOven-v0", render_mode="sensors", render_backend=render_backend)
    env.reset(seed=0)
    image = env.render().numpy()
    config = env.unwrapped.sensor.config
    assert image.shape == (1, config.height, config.width, 3) and image.dtype == np.uint8
    seen = (image[0] != np.array(BACKGROUND, dtype=np.uint8)).any(-1)
    assert seen.mean() > 0.1  # the object and the floor, not an empty frame
    env.close()
