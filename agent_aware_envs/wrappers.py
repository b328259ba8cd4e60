"""Gymnasium-API view of a task: ManiSkill's ``CPUGymWrapper`` that Gymnasium can re-create.

``gym.make(id)`` returns the ManiSkill env (batched torch tensors, leading dim
``num_envs``). Code written for the plain Gymnasium API (numpy, unbatched), such
as Gymnasium's and Stable-Baselines3's ``check_env``, wraps it::

    env = NumpyGymWrapper(gym.make("AgentAware/OpenOven-v0"))

This is ManiSkill's CPUGymWrapper plus Gymnasium's RecordConstructorArgs, so
``env.spec.make()`` rebuilds the whole stack (Gymnasium's checker does that).
"""

from __future__ import annotations

import gymnasium as gym
from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper


class NumpyGymWrapper(CPUGymWrapper, gym.utils.RecordConstructorArgs):
    """Single-env numpy API over a CPU-backend task (see the module docstring)."""

    def __init__(self, env: gym.Env, ignore_terminations: bool = False, record_metrics: bool = False):
        gym.utils.RecordConstructorArgs.__init__(
            self, ignore_terminations=ignore_terminations, record_metrics=record_metrics
        )
        CPUGymWrapper.__init__(self, env, ignore_terminations=ignore_terminations, record_metrics=record_metrics)


def make_numpy_env(env_id: str, **kwargs) -> NumpyGymWrapper:
    """``gym.make(env_id, **kwargs)`` wrapped in :class:`NumpyGymWrapper`."""
    return NumpyGymWrapper(gym.make(env_id, **kwargs))
