"""agent-aware-envs: open/close articulated objects with a finger-only mobile manipulator.

Importing the package registers the ten task ids with Gymnasium, so
``gymnasium.make("agent_aware_envs:AgentAware/OpenOven-v0")`` works in a fresh
interpreter. The simulator is imported on the first ``gym.make``; that import
registers the robots (``mobile_panda_finger``, ``floating_finger``) and the ids
with ManiSkill too.
"""

from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.objects.procedural import CATEGORIES, ObjectSpec, sample_object
from agent_aware_envs.protocols import PROTOCOLS, TASKS
from agent_aware_envs.robots import ROBOT_UIDS
from agent_aware_envs.tasks.registration import ENV_IDS, env_id, register_ids

register_ids()

__all__ = ["CATEGORIES", "ENV_IDS", "PROTOCOLS", "ROBOT_UIDS", "TASKS", "ObjectModel", "ObjectSpec", "env_id",
           "sample_object"]
__version__ = "0.1.0"
