"""ManiSkill's state API on the tasks: the flat and dict forms round-trip, and recorded episodes replay."""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
import torch
from conftest import make

import baselines
from policies.policy import MPPIPolicy


def _random_steps(env, base, steps: int) -> None:
    base.action_space.seed(0)
    for _ in range(steps):
        env.step(base.action_space.sample())


@pytest.mark.parametrize("flat", [True, False], ids=["get_state", "get_state_dict"])
def test_a_restored_state_gives_the_observation_back_bit_for_bit(flat):
    env, base = make("AgentAware/OpenOven-v0")
    env.reset(seed=4)
    _random_steps(env, base, 10)
    state = base.get_state() if flat else base.get_state_dict()
    observation, info = base.get_obs(), base.get_info()
    _random_steps(env, base, 5)
    (base.set_state if flat else base.set_state_dict)(state)
    assert torch.equal(base.get_obs(), observation)
    assert all(torch.equal(base.get_info()[key], info[key]) for key in ("success", "progress", "object_qpos"))
    assert int(base.elapsed_steps[0]) == 10  # the time limit goes on from the restored step
    env.close()


def test_the_flat_state_is_the_dict_flattened_and_rejects_another_length():
    env, base = make("AgentAware/CloseSafe-v0")
    env.reset(seed=2)
    state = base.get_state_dict()
    assert set(state) == {"articulations", "controller", "task"}
    assert set(state["task"]) == {"start_qpos", "target_qpos", "elapsed_steps", "hold_anchor"}
    with pytest.raises(ValueError, match="state vector of this task has"):
        base.set_state(base.get_state()[:, :-1])
    env.close()


def test_a_restored_state_gives_the_same_point_cloud():
    env, base = make("AgentAware/OpenDishwasher-v0", obs_mode="pointcloud")
    env.reset(seed=4)
    _random_steps(env, base, 10)
    state, observation = base.get_state(), base.get_obs()
    _random_steps(env, base, 5)
    base.set_state(state)
    restored = base.get_obs()
    for key in ("state", "normal", "segmentation", "movable_mask"):
        assert torch.equal(restored[key], observation[key]), key
    # link poses recomputed from the restored joint values differ from the simulated ones in float32's last bits
    assert float((restored["xyz"] - observation["xyz"]).abs().max()) < 1e-5
    env.close()


def test_a_recorded_episode_replays_with_maniskills_replay_tool_to_the_same_object_angle(tmp_path):
    from mani_skill.utils.wrappers.record import RecordEpisode

    from agent_aware_envs import replay

    env, _ = make("AgentAware/CloseOven-v0", protocol="full", joint_physics="calibrated")  # a door the push moves
    env = RecordEpisode(env, str(tmp_path), save_trajectory=True, save_video=False, trajectory_name="close",
                        save_on_reset=False)
    obs, info = env.reset(seed=1)
    policy = MPPIPolicy(baselines.make_agent("oracle"), env, seed=1)
    policy.reset(obs, info)
    for _ in range(450):  # the finger reaches the door at about 7 s and closes it by 9.4 s
        obs, *_ = env.step(policy.act(obs))
    recorded = float(env.unwrapped.object.get_qpos()[0, 0])
    env.flush_trajectory()
    env.close()
    assert (json.loads((tmp_path / "close.json").read_text())["env_info"]["env_kwargs"]
            == {"protocol": "full", "joint_physics": "calibrated"})
    replay.main(["--traj-path", str(tmp_path / "close.h5"), "--save-traj", "--allow-failure"])
    (replayed_file,) = tmp_path.glob("close.state.*.h5")
    with h5py.File(replayed_file) as replayed:
        # an articulation's state: root pose (7), root velocity (6), then the joint values
        final = float(replayed["traj_0"]["env_states"]["articulations"]["object-0"][-1][13])
    assert math.degrees(abs(final - recorded)) < 0.5
    assert abs(recorded - math.pi / 2) > math.radians(5)  # the replayed motion is not trivial
    np.testing.assert_allclose(final, recorded, atol=1e-6)


def test_the_state_observation_is_maniskills_flattening_of_its_dict():
    from mani_skill.utils import common

    env, base = make("AgentAware/OpenOven-v0")
    env.reset(seed=2)
    _random_steps(env, base, 5)
    flat, unflattened = base.get_obs(), base.get_obs(unflattened=True)
    assert torch.equal(flat, common.flatten_state_dict(unflattened, use_torch=True))
    # the CPU observation and evaluation read PhysX's arrays: they equal ManiSkill's batched views
    assert torch.equal(unflattened["agent"]["qpos"], base.agent.robot.get_qpos())
    assert torch.equal(unflattened["extra"]["object_qvel"], base.object.get_qvel())
    assert torch.equal(base.get_info()["object_qpos"], base.object.get_qpos()[:, 0])
    env.close()
