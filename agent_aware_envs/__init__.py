"""agent-aware-envs: open/close articulated objects with a finger-only mobile manipulator.

Importing the package registers the robots (``mobile_panda_finger``,
``floating_finger``) with ManiSkill and the ten task ids with ManiSkill and
Gymnasium, so ``gymnasium.make("agent_aware_envs:AgentAware/OpenOven-v0")`` works
in a fresh interpreter.
"""

from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.objects.procedural import CATEGORIES, ObjectSpec, sample_object
from agent_aware_envs.protocols import PROTOCOLS, TASKS
from agent_aware_envs.robots import agents as _agents  # noqa: F401  (registers the robots)
from agent_aware_envs.tasks.registration import ENV_IDS, env_id

__all__ = ["CATEGORIES", "ENV_IDS", "PROTOCOLS", "TASKS", "ObjectModel", "ObjectSpec", "env_id", "sample_object"]
__version__ = "0.1.0"
