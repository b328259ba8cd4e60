"""Same seed -> same episode (object variant, start/target, observation) and, on CPU, the same trajectory."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import make


@pytest.mark.parametrize("env_id", ["AgentAware/OpenOven-v0", "AgentAware/CloseTable-v0"])
def test_same_seed_same_episode_and_trajectory(env_id):
    env_a, base_a = make(env_id)
    env_b, base_b = make(env_id)
    obs_a, _ = env_a.reset(seed=7)
    obs_b, _ = env_b.reset(seed=7)
    assert torch.equal(obs_a, obs_b)
    assert base_a.object_spec.params == base_b.object_spec.params
    assert np.allclose(base_a.object_model.pose, base_b.object_model.pose)
    rng = np.random.default_rng(0)
    actions = rng.uniform(base_a.single_action_space.low, base_a.single_action_space.high, size=(50, 10))
    for action in actions.astype(np.float32):
        obs_a, *_ = env_a.step(action)
        obs_b, *_ = env_b.step(action)
        assert torch.equal(obs_a, obs_b)


def test_different_seeds_give_different_episodes():
    env, base = make()
    keys = set()
    for seed in range(5):
        env.reset(seed=seed)
        keys.add((base.object_spec.variant_key, float(base.start_qpos[0]), float(base.target_qpos[0])))
    assert len(keys) == 5


def test_reset_without_seed_continues_the_seeded_stream():
    env_a, base_a = make()
    env_b, base_b = make()
    env_a.reset(seed=3)
    env_b.reset(seed=3)
    env_a.reset()
    env_b.reset()
    assert base_a.object_spec.params == base_b.object_spec.params


@pytest.mark.parametrize("robot_uid", ["mobile_panda_finger", "floating_finger"])
def test_the_cpu_sub_step_loop_leaves_the_simulator_where_maniskills_does(robot_uid):
    """One CPU env's own sub-step loop against ManiSkill's ``_step_action``, from the same state.

    The same to the bit.
    """
    from mani_skill.envs.sapien_env import BaseEnv

    (env_a, ours), (env_b, theirs) = make(robot_uids=robot_uid), make(robot_uids=robot_uid)
    env_a.reset(seed=5)
    env_b.reset(seed=5)
    rng = np.random.default_rng(1)
    low, high = ours.single_action_space.low, ours.single_action_space.high
    for action in rng.uniform(low, high, size=(30, *low.shape)).astype(np.float32):
        applied = ours._step_action(action)
        assert torch.equal(applied, BaseEnv._step_action(theirs, action))  # both return the batched tensor
        for a, b in ((ours.agent.robot, theirs.agent.robot), (ours.object, theirs.object)):
            assert torch.equal(a.get_qpos(), b.get_qpos()) and torch.equal(a.get_qvel(), b.get_qvel())
    assert float(ours.object.get_qvel().abs().max()) + float(ours.agent.robot.get_qvel().abs().max()) > 0  # it moved


def test_an_agent_hook_set_on_the_instance_runs_at_every_sub_step():
    """The CPU sub-step loop binds the controller's hook only where the agent's is ManiSkill's own.

    A profiler's is not.
    """
    env, base = make()
    env.reset(seed=0)
    calls = []
    original = base.agent.before_simulation_step

    def counted():
        calls.append(1)
        original()

    base.agent.before_simulation_step = counted
    env.step(np.zeros(base.single_action_space.shape, dtype=np.float32))
    assert len(calls) == base._sim_steps_per_control
