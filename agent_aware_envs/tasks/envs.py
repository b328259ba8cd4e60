"""The ten task envs: one class per task and category, registered with ManiSkill here.

Gymnasium knows the ids from :func:`agent_aware_envs.tasks.registration.register_ids`
(importing the package runs it); ``gym.make`` imports this module, and with it the
simulator, on first use.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from mani_skill.utils.registration import register

from agent_aware_envs.tasks.articulated import ArticulatedObjectEnv
from agent_aware_envs.tasks.registration import env_id


class ProtocolTimeLimit(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Truncate when ``elapsed_steps`` reaches the env's protocol time budget (batched, torch)."""

    def __init__(self, env: gym.Env):
        """Wrap ``env``, a task env whose ``max_episode_steps`` follows its protocol."""
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action):
        """Step the env; ``truncated`` also holds where the protocol's time is up."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        base = self.env.unwrapped
        limit_hit = base.elapsed_steps >= base.max_episode_steps
        if not isinstance(truncated, torch.Tensor):
            truncated = torch.as_tensor(truncated, device=limit_hit.device)
        truncated = truncated | limit_hit
        return obs, reward, terminated, truncated, info


class OpenOvenEnv(ArticulatedObjectEnv):
    """Open the bottom-hinged door of a procedural oven from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "oven", "open"


class OpenDishwasherEnv(ArticulatedObjectEnv):
    """Open the bottom-hinged door of a procedural compact dishwasher from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "dishwasher", "open"


class OpenSafeEnv(ArticulatedObjectEnv):
    """Open the side-hinged door of a procedural safe from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "safe", "open"


class OpenTableEnv(ArticulatedObjectEnv):
    """Open the drawer or side-hinged cabinet door of a procedural table from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "table", "open"


class OpenWashingMachineEnv(ArticulatedObjectEnv):
    """Open the round side-hinged porthole door of a procedural washing machine from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "washing_machine", "open"


class CloseOvenEnv(ArticulatedObjectEnv):
    """Close the bottom-hinged door of a procedural oven from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "oven", "close"


class CloseDishwasherEnv(ArticulatedObjectEnv):
    """Close the bottom-hinged door of a procedural compact dishwasher from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "dishwasher", "close"


class CloseSafeEnv(ArticulatedObjectEnv):
    """Close the side-hinged door of a procedural safe from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "safe", "close"


class CloseTableEnv(ArticulatedObjectEnv):
    """Close the drawer or side-hinged cabinet door of a procedural table from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "table", "close"


class CloseWashingMachineEnv(ArticulatedObjectEnv):
    """Close the round side-hinged porthole door of a procedural washing machine from its start value to the target.

    Everything else (randomizations, success, observations, rewards): :class:`ArticulatedObjectEnv`.
    """

    CATEGORY, TASK = "washing_machine", "close"


ENV_CLASSES: tuple[type[ArticulatedObjectEnv], ...] = (
    OpenOvenEnv,
    OpenDishwasherEnv,
    OpenSafeEnv,
    OpenTableEnv,
    OpenWashingMachineEnv,
    CloseOvenEnv,
    CloseDishwasherEnv,
    CloseSafeEnv,
    CloseTableEnv,
    CloseWashingMachineEnv,
)
"""Every task env class, in the order of :data:`~agent_aware_envs.tasks.registration.ENV_IDS`."""

for _cls in ENV_CLASSES:
    register(env_id(_cls.TASK, _cls.CATEGORY), _cls, max_episode_steps=None)
