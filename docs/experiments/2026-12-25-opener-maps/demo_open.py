"""A checkpoint as `agent_aware` on the README demo's opening episode (its oven, seed 1, closed loop), one backend.

Usage: python demo_open.py CHECKPOINT BACKEND   (BACKEND: sapien or raycast, the robot camera's ``camera_backend``)
"""

import agent_aware_envs  # noqa: F401, I001  (first: pins the numeric paths before numpy loads, registers the ids)

import sys

import gymnasium as gym
import numpy as np
import torch

from baselines.registry import make_agent
from policies.episode import run_episode
from policies.policy import MPPIPolicy

DEMO_SEED = 1
"""`aae demo`'s default seed."""


def main(checkpoint: str, backend: str) -> None:
    """Run the episode and print its outcome."""
    torch.set_num_threads(1)
    env = gym.make("AgentAware/OpenOven-v0", protocol="full", camera_backend=backend)
    agent = make_agent("agent_aware", checkpoint=checkpoint)
    result = run_episode(env, MPPIPolicy(agent, env, closed_loop=True, seed=DEMO_SEED), DEMO_SEED, "agent_aware")
    print(f"{backend}: success {result.success}, final {np.degrees(result.final):.1f} deg, "
          f"{result.interactions} interactions, {result.motions} motions, {result.reason}, {result.time_s:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
