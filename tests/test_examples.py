"""The examples in ``examples/``, each run for a few hundred steps as a user would run it."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import visual_ppo  # noqa: E402


def test_visual_ppo_trains_evaluates_and_films_the_policy(tmp_path):
    results = visual_ppo.main(["--steps", "200", "--n-steps", "100", "--batch-size", "50", "--epochs", "1",
                               "--episode-steps", "30", "--evaluation-episodes", "2", "--video-episodes", "1",
                               "--out", str(tmp_path)])
    assert json.loads((tmp_path / "results.json").read_text()) == results
    assert results["trained"]["episodes"] == results["random"]["episodes"] == 2
    assert 0.0 <= results["trained"]["success_rate"] <= 1.0 and results["config"]["steps"] == 200
    (video,) = (tmp_path / "video").glob("*.mp4")
    assert video.stat().st_size > 0
    from stable_baselines3 import PPO

    env = visual_ppo.make_env(visual_ppo.VisualPPOConfig(episode_steps=30))
    obs, _ = env.reset(seed=0)
    assert obs["rgb"].shape == (64, 64, 3) and obs["rgb"].dtype == np.uint8 and obs["state"].shape == (16,)
    action, _ = PPO.load(tmp_path / "model.zip", device="cpu").predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    env.close()


def test_the_reaching_term_pays_the_distance_the_finger_comes_nearer_to_the_part():
    config = visual_ppo.VisualPPOConfig(episode_steps=200)
    shaped, plain = visual_ppo.make_env(config, shaped=True), visual_ppo.make_env(config)
    for env in (shaped, plain):
        env.reset(seed=4)
    task = shaped.unwrapped
    shaping = next(wrapper for wrapper in _stack(shaped) if isinstance(wrapper, visual_ppo.ReachShaping))
    start, terms = shaping.distance(), []
    for _ in range(120):  # straight at the object: the finger starts pointing at the world origin
        heading = -np.asarray(task.agent.robot.get_qpos()[0, :2].numpy(), dtype=np.float64)
        action = np.zeros(6, np.float32)
        action[:2] = heading / np.linalg.norm(heading)
        (_, shaped_reward, *_), (_, reward, *_) = shaped.step(action), plain.step(action)
        terms.append(shaped_reward - reward)
    assert shaping.distance() < start - 0.5
    assert sum(terms) == pytest.approx(config.reach_weight * (start - shaping.distance()), abs=1e-4)
    nearest, back = shaping.distance(), []
    for _ in range(40):  # and away again: it pays back what it was paid
        (_, shaped_reward, *_), (_, reward, *_) = shaped.step(-action), plain.step(-action)
        back.append(shaped_reward - reward)
    assert sum(back) == pytest.approx(config.reach_weight * (nearest - shaping.distance()), abs=1e-4)
    assert sum(back) < -0.2
    shaped.close()
    plain.close()


def _stack(env):
    """The wrappers of ``env``'s stack, outermost first."""
    import gymnasium as gym

    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env
