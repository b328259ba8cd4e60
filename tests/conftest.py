"""Shared helpers: small, fast envs on the CPU backend with no render device."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import agent_aware_envs  # noqa: F401  (registers the ids)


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
