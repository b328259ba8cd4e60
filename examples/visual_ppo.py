"""Visual RL on this suite: Stable-Baselines3's PPO learns from the robot camera's images, on the CPU.

The floating finger (6 joint velocities) must close a table's door or drawer. The state holds the finger's joints and
the part's opening, not where the table stands (it is placed anew each episode), so the policy finds it in the
picture: ``obs_mode="rgb"`` of a small camera, flattened by ManiSkill's ``FlattenRGBDObservationWrapper`` (as its
own PPO baseline on RGB does) into ``rgb`` (H, W, 3) uint8 for a CNN and ``state`` for an MLP. Training reward: the
env's ``normalized_dense`` (progress toward the target, plus 1 on success, halved) plus a reaching term
(:class:`ReachShaping`).

At the end the trained policy (deterministic) and a random policy run the same unseen episodes, and ManiSkill's
``RecordEpisode`` saves the trained policy's first ones as videos with the reward and success on each frame::

    .venv/bin/python examples/visual_ppo.py --steps 250000 --out results/visual_ppo

writes ``results/visual_ppo/results.json`` (both policies' success rates and returns, the settings, the CPU and
its code paths),
``model.zip`` and ``video/*.mp4``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

import agent_aware_envs  # noqa: F401  registers the ids
from agent_aware_envs.numerics import numerics
from agent_aware_envs.sensors import DepthCameraConfig
from agent_aware_envs.wrappers import NumpyGymWrapper

EVALUATION_SEEDS = 10_000
"""Evaluation episodes use env seeds from here on: training draws its own from 0."""


@dataclass(frozen=True)
class VisualPPOConfig:
    """One run.

    Attributes:
        env_id, robot: the task and robot.
        image_size: the camera's width and height (px); NatureCNN needs 36 or more.
        episode_steps: control steps per episode (50 per second).
        steps: environment steps of training.
        n_steps, batch_size, epochs, learning_rate: PPO's rollout length, minibatch, epochs per rollout, step size.
        evaluation_episodes: unseen episodes each policy runs at the end; video_episodes of them are recorded.
        reach_weight: :class:`ReachShaping`'s weight, per metre, in training (the evaluation counts the env's
            success only).
        seed: PPO's and the training env's seed.
    """

    env_id: str = "AgentAware/CloseTable-v0"
    robot: str = "floating_finger"
    image_size: int = 64
    episode_steps: int = 400
    steps: int = 250_000
    n_steps: int = 1000
    batch_size: int = 250
    epochs: int = 4
    learning_rate: float = 3e-4
    evaluation_episodes: int = 50
    video_episodes: int = 3
    reach_weight: float = 1.0
    seed: int = 0


class ReachShaping(gym.Wrapper):
    """Adds ``weight * (d_before - d_after)`` to each step's reward.

    d: the finger tip's distance (m) to the movable part.

    The env's own reward pays only once the part moves, which random actions seldom make it do. This term pays for
    coming nearer, the same per metre at any distance (the finger starts 1.3 to 2.9 m away), and sums over an
    episode to the distance covered: a potential-based shaping, which leaves the best policy of the env's reward the
    best (Ng, Harada and Russell, 1999). The part is the camera's cloud of it at reset, carried along with the
    part's link. Privileged, for training only: the policy still sees the images and the state.
    """

    def __init__(self, env: gym.Env, weight: float = 1.0):
        super().__init__(env)
        self.weight = weight

    def reset(self, **kwargs):
        """The env's reset; the movable part's points as the camera sees them now."""
        obs, info = self.env.reset(**kwargs)
        cloud = self.env.unwrapped.sensor.observe(np.random.default_rng(0))
        self._points = cloud["xyz"][cloud["movable_mask"]].astype(np.float64)
        self._start = self._link_pose()
        self._distance = self.distance()
        return obs, info

    def step(self, action):
        """The env's step, the reaching term added to its reward."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        before, self._distance = self._distance, self.distance()
        return obs, reward + self.weight * (before - self._distance), terminated, truncated, info

    def distance(self) -> float:
        """The finger tip's distance (m) to the nearest point of the movable part, now."""
        moved = self._link_pose() @ np.linalg.inv(self._start)
        points = self._points @ moved[:3, :3].T + moved[:3, 3]
        tip = self.env.unwrapped.agent.ee_link.pose.p[0].numpy().astype(np.float64)
        return float(np.min(np.linalg.norm(points - tip, axis=1))) if len(points) else 0.0

    def _link_pose(self) -> np.ndarray:
        return (self.env.unwrapped.object.links_map["movable"].pose.to_transformation_matrix()[0].numpy()
                .astype(np.float64))


def make_env(config: VisualPPOConfig, video_dir: Path | None = None, shaped: bool = False) -> gym.Env:
    """The task with camera observations flattened for SB3 (numpy, one env).

    With ``video_dir`` its episodes are recorded there; ``shaped`` adds :class:`ReachShaping` (for training).
    """
    from mani_skill.utils.wrappers.flatten import FlattenRGBDObservationWrapper
    from mani_skill.utils.wrappers.record import RecordEpisode

    camera = DepthCameraConfig(width=config.image_size, height=config.image_size)
    env = gym.make(config.env_id, robot_uids=config.robot, obs_mode="rgb", camera=camera,
                   control_mode="pi_joint_vel_normalized", reward_mode="normalized_dense",
                   max_episode_steps=config.episode_steps, render_mode="rgb_array" if video_dir else None)
    if shaped:
        env = ReachShaping(env, config.reach_weight)
    env = FlattenRGBDObservationWrapper(env, rgb=True, depth=False, state=True)
    if video_dir is not None:
        env = RecordEpisode(env, str(video_dir), save_trajectory=False, info_on_video=True,
                            max_steps_per_video=config.episode_steps)
    return NumpyGymWrapper(env)


def evaluate(env: gym.Env, act, seeds: range) -> tuple[list[bool], list[float]]:
    """Each episode's success and return under ``act(obs) -> action``, one episode per env seed of ``seeds``."""
    successes, returns = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        total, done, info = 0.0, False, {}
        while not done:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            total += float(reward)
            done = terminated or truncated
        successes.append(bool(info["success"]))
        returns.append(total)
    return successes, returns


def summary(outcomes: tuple[list[bool], list[float]]) -> dict:
    """Success rate, mean return and episode count of :func:`evaluate`'s outcomes."""
    successes, returns = outcomes
    return dict(success_rate=float(np.mean(successes)), mean_return=float(np.mean(returns)), episodes=len(returns))


def train(config: VisualPPOConfig, out: Path) -> dict:
    """Train PPO, evaluate it and a random policy on the same unseen episodes, save everything; returns the results."""
    from stable_baselines3 import PPO

    out.mkdir(parents=True, exist_ok=True)
    env = make_env(config, shaped=True)
    model = PPO("MultiInputPolicy", env, n_steps=config.n_steps, batch_size=config.batch_size,
                n_epochs=config.epochs, learning_rate=config.learning_rate, seed=config.seed, device="cpu", verbose=1)
    started = time.perf_counter()
    model.learn(total_timesteps=config.steps)
    seconds = time.perf_counter() - started
    model.save(out / "model.zip")
    env.close()

    seeds = range(EVALUATION_SEEDS, EVALUATION_SEEDS + config.evaluation_episodes)
    recorded = min(config.video_episodes, len(seeds))

    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    filmed, plain = make_env(config, video_dir=out / "video"), make_env(config)
    first, rest = evaluate(filmed, policy, seeds[:recorded]), evaluate(plain, policy, seeds[recorded:])
    trained = summary((first[0] + rest[0], first[1] + rest[1]))
    generator = np.random.default_rng(config.seed)
    space = plain.action_space
    uniform = summary(evaluate(plain, lambda obs: generator.uniform(space.low, space.high).astype(space.dtype), seeds))
    filmed.close()
    plain.close()
    machine = numerics()
    results = dict(config=dataclasses.asdict(config), trained=trained, random=uniform, training_seconds=seconds,
                   cpu=machine.cpu, numerics=machine.summary())
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    return results


def main(argv: list[str] | None = None) -> dict:
    """The command line: each :class:`VisualPPOConfig` field as an option; prints both policies' rates."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for field in dataclasses.fields(VisualPPOConfig):
        parser.add_argument(f"--{field.name.replace('_', '-')}", type=type(field.default), default=field.default)
    parser.add_argument("--out", type=Path, default=Path("results/visual_ppo"))
    arguments = vars(parser.parse_args(argv))
    out = arguments.pop("out")
    results = train(VisualPPOConfig(**arguments), out)
    for name in ("trained", "random"):
        row = results[name]
        print(f"{name}: success {row['success_rate']:.0%}, mean return {row['mean_return']:.2f} "
              f"over {row['episodes']} unseen episodes")
    print(f"training: {results['config']['steps']} steps in {results['training_seconds']:.0f} s on {results['cpu']}; "
          f"{out}")
    return results


if __name__ == "__main__":
    main()
