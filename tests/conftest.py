"""Shared helpers: small, fast envs on the CPU backend, and the marks of tests that need a render device."""

from __future__ import annotations

# isort: off
import agent_aware_envs  # noqa: F401  first: it pins the numeric libraries' paths before numpy loads; registers the ids
# isort: on
import gymnasium as gym
import numpy as np
import pytest

from agent_aware_envs.tasks.articulated import render_device_available

needs_render_device = pytest.mark.skipif(not render_device_available(),
                                         reason="needs a SAPIEN render device (a GPU, or Mesa's lavapipe >= 24.3)")
"""For tests of what SAPIEN renders; the render-device-free path is tested everywhere (``render_backend="none"``)."""


@pytest.fixture(scope="session", autouse=True)
def convex_cache(tmp_path_factory):
    """The convex-piece cache in a folder of the run's own (workers inherit it), not the user's."""
    import os

    from agent_aware_envs.objects.convex import CACHE_ENV

    before = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp("cache"))
    yield os.environ[CACHE_ENV]
    if before is None:
        os.environ.pop(CACHE_ENV)
    else:
        os.environ[CACHE_ENV] = before


def make(env_id: str = "AgentAware/OpenOven-v0", **kwargs):
    """``gym.make`` returning (wrapped env, unwrapped task)."""
    env = gym.make(env_id, **kwargs)
    return env, env.unwrapped


def zero_action(base) -> np.ndarray:
    return np.zeros(base.single_action_space.shape, dtype=np.float32)


def run_substeps_with(base, hook, control_steps: int, action=None):
    """Step ``control_steps`` times, calling ``hook()`` before every physics sub-step."""
    original = base._before_simulation_step

    def patched():
        original()
        hook()

    base._before_simulation_step = patched
    try:
        for _ in range(control_steps):
            base.step(zero_action(base) if action is None else action)
    finally:
        base._before_simulation_step = original


@pytest.fixture
def oven():
    env, base = make()
    env.reset(seed=0)
    yield env, base
    env.close()


def configurations_in_front(base, robot, count: int, generator, x=(0.5, 1.2)):
    """Robot joint values (count, n) with the base in front of the object, facing it, and the arm anywhere.

    The base x is in ``x`` (m) in front of the object, |y| < 0.2 m, facing it (as it starts); the arm is anywhere
    within its limits.
    """
    import torch

    q = base.agent.robot.get_qpos()[0].expand(count, -1).clone()
    q[:, 0] = x[0] + (x[1] - x[0]) * torch.rand(count, generator=generator)
    q[:, 1] = 0.4 * torch.rand(count, generator=generator) - 0.2
    arm = slice(3, robot.n)
    span = robot.joint_upper[arm] - robot.joint_lower[arm]
    q[:, arm] = robot.joint_lower[arm] + span * torch.rand(count, robot.n - 3, generator=generator)
    return q


def synthetic_collection(directory, rewards, reached=None, sample_success=None) -> None:
    """An ``aae collect --task open --robot floating_finger`` folder, in the collector's format.

    It holds one shard of ``len(rewards)`` episodes on as many objects (random 200-point clouds) with these rewards,
    every pose reached unless ``reached`` says otherwise; records carry ``sample_success`` only where it is given
    (as records written before it was kept).
    """
    import dataclasses

    from baselines.affordance.collect import CollectedEpisode, Collection, cloud_checksum
    from baselines.affordance.config import CollectConfig
    from baselines.affordance.record import EpisodeRecord, PoseOutcome

    collection = Collection.create(directory, CollectConfig(task="open", robot="floating_finger", episodes=len(rewards),
                                                            shard_size=len(rewards)))
    rng = np.random.default_rng(0)
    for i, reward in enumerate(rewards):
        cloud = dict(xyz=rng.uniform(-0.3, 0.3, (200, 3)).astype(np.float16),
                     normal=np.tile(np.float16([1, 0, 0]), (200, 1)), movable=np.arange(200) < 100)
        outcome = PoseOutcome(reward=int(reward), reached=True if reached is None else bool(reached[i]), moved_deg=0.0,
                              reach_moved_deg=0.0, sample_success=False if sample_success is None else
                              bool(sample_success[i]))
        record = EpisodeRecord.of(
            outcome, point=i, rotation=np.eye(3, dtype=np.float32), task=np.float32(0.5), start_object=0.0,
            target=1.0, start_robot=np.zeros(6, np.float32), episode=i, seed=i,
            params={"width": 0.5 + i / 100, "category": "oven"}, wall_s=2.0, cloud_points=200,
            cloud_sha256=cloud_checksum(cloud))
        # no motions, and the sample success only where given (as records written before it was kept)
        record = dataclasses.replace(record, moved_deg=None, reach_moved_deg=None,
                                     sample_success=None if sample_success is None else record.sample_success)
        collection.save_episode(0, i, CollectedEpisode(cloud, record))
    collection.finish_shard(0)
