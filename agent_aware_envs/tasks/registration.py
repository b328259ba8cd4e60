"""The ten task ids and their registration with Gymnasium.

Ids are ``AgentAware/{Open,Close}{Oven,Dishwasher,Safe,Table,WashingMachine}-v0``.
Each id's entry point names its class in :mod:`agent_aware_envs.tasks.envs`, so
registering costs no simulator import: the first ``gym.make`` imports the
simulator, and that module registers the same ids with ManiSkill.

The time limit depends on the ``protocol`` kwarg, so the ids are registered without
a fixed ``max_episode_steps``; :class:`~agent_aware_envs.tasks.envs.ProtocolTimeLimit`
(ManiSkill's batched time-limit semantics) reads the limit from the env. A
``max_episode_steps`` given to ``gym.make`` still applies on top.
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec

from agent_aware_envs.objects.procedural import CATEGORIES
from agent_aware_envs.protocols import TASKS

ENVS_MODULE = "agent_aware_envs.tasks.envs"
"""The module holding the env classes and the time-limit wrapper."""


def _camel(name: str) -> str:
    return "".join(word.capitalize() for word in name.split("_"))


def env_id(task: str, category: str) -> str:
    """The id of ``task`` ("open" or "close") on ``category``, e.g. ``AgentAware/OpenOven-v0``."""
    return f"AgentAware/{_camel(task)}{_camel(category)}-v0"


def env_class_name(task: str, category: str) -> str:
    """The name of the env class of ``task`` on ``category`` in :mod:`agent_aware_envs.tasks.envs`."""
    return f"{_camel(task)}{_camel(category)}Env"


ENV_IDS = tuple(env_id(task, category) for task in TASKS for category in CATEGORIES)
"""All task ids."""


def register_ids() -> None:
    """Register every id with Gymnasium (an id already registered is left as it is)."""
    for task in TASKS:
        for category in CATEGORIES:
            name = env_id(task, category)
            if name in gym.registry:
                continue
            gym.register(
                name,
                entry_point=f"{ENVS_MODULE}:{env_class_name(task, category)}",
                max_episode_steps=None,
                disable_env_checker=True,  # ManiSkill's observation spaces are batched; check_env runs on the wrapper
                additional_wrappers=(WrapperSpec("ProtocolTimeLimit", f"{ENVS_MODULE}:ProtocolTimeLimit", kwargs={}),),
            )
