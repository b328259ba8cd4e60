"""ManiSkill's own wrappers over every id, as a ManiSkill user would apply them (its tests/test_wrappers.py's way)."""

from __future__ import annotations

import json

import gymnasium as gym
import h5py
import numpy as np
import pytest
from mani_skill.utils.wrappers.record import RecordEpisode

from agent_aware_envs import replay
from agent_aware_envs.tasks.registration import ENV_IDS

STEPS = 3


def _arrays(group: h5py.Group, prefix: str = "") -> dict[str, np.ndarray]:
    """Every dataset under ``group`` by its path."""
    found = {}
    for key, value in group.items():
        if isinstance(value, h5py.Group):
            found.update(_arrays(value, f"{prefix}{key}/"))
        else:
            found[prefix + key] = value[()]
    return found


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_record_episode_writes_the_video_and_the_trajectory_that_replay_gives_again(env_id, tmp_path):
    env = RecordEpisode(gym.make(env_id, render_mode="rgb_array"), str(tmp_path), info_on_video=True,
                        save_trajectory=True, trajectory_name="run", video_fps=10)
    env.reset(seed=0)
    actions = [env.action_space.sample() for _ in range(STEPS)]
    for action in actions:
        env.step(action)
    env.close()
    assert (tmp_path / "0.mp4").stat().st_size > 0
    episodes = json.loads((tmp_path / "run.json").read_text())["episodes"]
    assert [episode["elapsed_steps"] for episode in episodes] == [STEPS]
    with h5py.File(tmp_path / "run.h5") as trajectories:
        recorded = _arrays(trajectories["traj_0"])
    np.testing.assert_array_equal(recorded["actions"], np.array(actions).reshape(STEPS, -1))
    # ManiSkill's replay tool with the ids registered (agent_aware_envs.replay): every state again
    replay.main(["--traj-path", str(tmp_path / "run.h5"), "--save-traj", "--allow-failure"])
    (replayed_file,) = tmp_path.glob("run.state.*.h5")
    with h5py.File(replayed_file) as trajectories:
        replayed = _arrays(trajectories["traj_0"])
    states = [key for key in recorded if key.startswith("env_states/")]
    assert states and all(np.array_equal(recorded[key], replayed[key]) for key in [*states, "obs", "actions"])
