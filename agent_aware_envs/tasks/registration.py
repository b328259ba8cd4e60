"""Registration of the ten task ids with ManiSkill (and through it, Gymnasium).

Ids are ``AgentAware/{Open,Close}{Oven,Dishwasher,Safe,Table,WashingMachine}-v0``.
The time limit depends on the ``protocol`` kwarg, so the ids are registered without
a fixed ``max_episode_steps`` and :class:`ProtocolTimeLimit` (ManiSkill's batched
time-limit semantics) reads the limit from the env. A ``max_episode_steps`` given
to ``gym.make`` still applies on top.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from gymnasium.envs.registration import WrapperSpec
from mani_skill.utils.registration import register_env

from agent_aware_envs.tasks.articulated import ArticulatedObjectEnv

CATEGORY_NAMES = dict(oven="Oven", dishwasher="Dishwasher", safe="Safe", table="Table",
                      washing_machine="WashingMachine")
TASK_NAMES = dict(open="Open", close="Close")


class ProtocolTimeLimit(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Truncate when ``elapsed_steps`` reaches the env's protocol time budget (batched, torch)."""

    def __init__(self, env: gym.Env):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        base = self.env.unwrapped
        limit_hit = base.elapsed_steps >= base.max_episode_steps
        truncated = torch.as_tensor(truncated, device=limit_hit.device) | limit_hit
        return obs, reward, terminated, truncated, info


def env_id(task: str, category: str) -> str:
    return f"AgentAware/{TASK_NAMES[task]}{CATEGORY_NAMES[category]}-v0"


def _make_task_class(task: str, category: str) -> type:
    name = f"{TASK_NAMES[task]}{CATEGORY_NAMES[category]}Env"
    doc = (
        f"{TASK_NAMES[task]} the movable part of a procedural {category.replace('_', ' ')}.\n\n"
        + ArticulatedObjectEnv.__doc__
    )
    return type(name, (ArticulatedObjectEnv,), dict(CATEGORY=category, TASK=task, __doc__=doc,
                                                   __module__=__name__))


TASK_CLASSES: dict[str, type] = {}
for _task in TASK_NAMES:
    for _category in CATEGORY_NAMES:
        _id = env_id(_task, _category)
        _cls = _make_task_class(_task, _category)
        globals()[_cls.__name__] = _cls
        register_env(_id, max_episode_steps=None)(_cls)
        # replace ManiSkill's fixed-length wrapper by the protocol-aware one
        gym.registry[_id].additional_wrappers = (
            WrapperSpec("ProtocolTimeLimit", f"{__name__}:ProtocolTimeLimit", kwargs={}),
        )
        TASK_CLASSES[_id] = _cls

ENV_IDS = tuple(TASK_CLASSES)
"""All registered task ids."""
