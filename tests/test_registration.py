"""Every registered id builds, passes Gymnasium's and SB3's checkers, and is reachable by module prefix."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import needs_render_device
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import agent_aware_envs
from agent_aware_envs.objects.physics import JointPhysics, resolve_joint_physics
from agent_aware_envs.sensors import DepthCameraConfig
from agent_aware_envs.tasks.envs import ProtocolTimeLimit
from agent_aware_envs.wrappers import NumpyGymWrapper, make_numpy_env

EXPECTED_IDS = {
    f"AgentAware/{task}{cat}-v0"
    for task in ("Open", "Close")
    for cat in ("Oven", "Dishwasher", "Safe", "Table", "WashingMachine")
}


def test_ten_ids_registered_with_gymnasium_and_maniskill():
    from mani_skill.utils.registration import REGISTERED_ENVS

    assert set(agent_aware_envs.ENV_IDS) == EXPECTED_IDS
    for env_id in EXPECTED_IDS:
        assert env_id in gym.registry and env_id in REGISTERED_ENVS
        assert REGISTERED_ENVS[env_id].asset_download_ids == []


IMAGE_MODES = ("rgbd", "rgb", "depth", "segmentation", "position", "rgb+depth+segmentation+position", "sensor_data",
               "rgb+state", "depth+state_dict")
"""The image modes checked: each named one, each texture alone, all four, and each way of adding the state."""
IMAGE_CAMERA = DepthCameraConfig(width=80, height=72)
OBSERVATIONS = {"state": {"obs_mode": "state"},
                "pointcloud-raycast": {"obs_mode": "pointcloud", "camera_backend": "raycast"},
                "pointcloud-sapien": {"obs_mode": "pointcloud", "camera_backend": "sapien"},
                "pointcloud-maniskill": {"obs_mode": "pointcloud", "pointcloud_layout": "maniskill"},
                **{f"images-{mode}": {"obs_mode": mode, "camera": IMAGE_CAMERA} for mode in IMAGE_MODES}}
"""Observation modes and camera backends; every id in every mode runs under ``-m slow``. By default: state mode on
one id per category (open and close in turn), each point-cloud backend and ManiSkill's layout on one task, and three
image modes on one task each."""
DEFAULT_CHECKS = ("AgentAware/OpenOven-v0-state", "AgentAware/CloseDishwasher-v0-state", "AgentAware/OpenSafe-v0-state",
                  "AgentAware/CloseTable-v0-state", "AgentAware/OpenWashingMachine-v0-state",
                  "AgentAware/OpenTable-v0-pointcloud-sapien", "AgentAware/CloseWashingMachine-v0-pointcloud-raycast",
                  "AgentAware/CloseSafe-v0-pointcloud-maniskill", "AgentAware/OpenDishwasher-v0-images-rgbd",
                  "AgentAware/CloseOven-v0-images-sensor_data", "AgentAware/OpenWashingMachine-v0-images-rgb+state")


def _check_cases():
    for env_id in sorted(EXPECTED_IDS):
        for name in OBSERVATIONS:
            marks = [] if f"{env_id}-{name}" in DEFAULT_CHECKS else [pytest.mark.slow]
            if name.endswith("sapien"):
                marks.append(needs_render_device)
            yield pytest.param(env_id, name, marks=marks, id=f"{env_id}-{name}")


@pytest.mark.parametrize(("env_id", "observation"), list(_check_cases()))
def test_gymnasium_and_sb3_check_env(env_id, observation):
    obs_mode = OBSERVATIONS[observation]["obs_mode"]
    env = make_numpy_env(env_id, **OBSERVATIONS[observation])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=False)
    if observation == "pointcloud-maniskill":
        space, (obs, _) = env.observation_space, env.reset(seed=0)
        assert list(space.keys()) == ["agent", "extra", "pointcloud", "sensor_param"] and space.contains(obs)
        assert space["pointcloud"]["xyzw"].shape == (10000, 4) and space["pointcloud"]["rgb"].dtype == np.uint8
    elif observation.startswith("images"):
        space, (obs, _) = env.observation_space, env.reset(seed=0)
        assert set(space["sensor_data"]["camera"].keys()) == set(obs["sensor_data"]["camera"]) and space.contains(obs)
    elif obs_mode == "pointcloud":
        # the space describes the cloud exactly: its shapes, dtypes and bounds
        space, (obs, _) = env.observation_space, env.reset(seed=0)
        assert list(space.keys()) == ["state", "xyz", "normal", "segmentation", "movable_mask"]
        assert space["xyz"].shape == (10000, 3) and space["normal"].high.max() == 1.0
        assert space["segmentation"].dtype == np.int32 and space["segmentation"].high.max() == 3
        assert space["movable_mask"].dtype == np.bool_ and space.contains(obs)
    env.close()


PHYSICS_CASES = [(env_id, physics) for env_id, physics in zip(sorted(EXPECTED_IDS), [
    "paper", "calibrated", "paper-balanced", "friction-weighted", "firm-balanced", "paper-weighted",
    JointPhysics(friction=5.0, damping=1.0, counterbalanced=False), "calibrated-weighted", "friction-balanced",
    "damping-weighted"], strict=True)]


@pytest.mark.parametrize(("env_id", "joint_physics"), PHYSICS_CASES, ids=[i for i, _ in PHYSICS_CASES])
def test_joint_physics_on_every_id_passes_both_check_envs_and_is_recorded(env_id, joint_physics):
    env = make_numpy_env(env_id, obs_mode="state", joint_physics=joint_physics)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=False)
    env.reset(seed=1)
    spec = env.unwrapped.object_spec
    name, physics = resolve_joint_physics(joint_physics, spec.joint.type)
    assert spec.physics == physics
    assert spec.params["joint_physics"] == dict(name=name, **physics.as_json())
    env.close()


@pytest.mark.parametrize("obs_mode", ["state_dict"])
def test_check_env_dict_observations(obs_mode):
    env = make_numpy_env("AgentAware/CloseTable-v0", obs_mode=obs_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=False)
    assert set(env.observation_space.keys()) == {"agent", "extra"}
    env.close()


def test_bare_module_prefix_make_in_fresh_interpreter():
    code = (
        "import gymnasium as gym; e = gym.make('agent_aware_envs:AgentAware/OpenOven-v0'); "
        "o, _ = e.reset(seed=0); print(type(e.unwrapped).__name__, tuple(o.shape))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "OpenOvenEnv (1, 24)" in out.stdout


def test_make_returns_maniskill_env_with_protocol_time_limit():
    env = gym.make("AgentAware/OpenSafe-v0", protocol="full")
    assert isinstance(env, ProtocolTimeLimit)
    base = env.unwrapped
    assert base.max_episode_steps == int(340 * base.control_freq)
    assert gym.make("AgentAware/OpenSafe-v0").unwrapped.max_episode_steps == int(70 * base.control_freq)
    assert isinstance(make_numpy_env("AgentAware/OpenSafe-v0"), NumpyGymWrapper)


def test_time_limit_truncates_at_protocol_budget():
    env = gym.make("AgentAware/OpenOven-v0")
    base = env.unwrapped
    env.reset(seed=0)
    base._elapsed_steps[:] = base.max_episode_steps - 1
    *_, truncated, _ = env.step(None)
    assert bool(truncated[0])


def test_user_max_episode_steps_still_applies():
    env = gym.make("AgentAware/OpenOven-v0", max_episode_steps=3)
    env.reset(seed=0)
    results = [env.step(None)[3] for _ in range(3)]
    assert [bool(t) for t in results] == [False, False, True]


def test_stable_baselines3_trains_on_a_task():
    from stable_baselines3 import PPO

    env = make_numpy_env("AgentAware/OpenDishwasher-v0", control_mode="pi_joint_vel_normalized")
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(action)
