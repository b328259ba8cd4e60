"""agent-aware-envs: open/close articulated objects with a finger-only mobile manipulator.

Importing the package registers the ten task ids with Gymnasium, so
``gymnasium.make("agent_aware_envs:AgentAware/OpenOven-v0")`` works in a fresh
interpreter. The simulator is imported on the first ``gym.make``; that import
registers the robots (``mobile_panda_finger``, ``floating_finger``) and the ids
with ManiSkill too.

Before anything else it pins the numeric libraries' code paths (:mod:`agent_aware_envs.numerics`), so that an
episode gives the same numbers on any x86-64 CPU; ``AAE_NUMERICS=native`` keeps each library's own choice.
"""

from agent_aware_envs.numerics import pin_paths

pin_paths()  # before numpy is loaded, where this is the first import; torch and MKL read theirs later

from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.objects.physics import JOINT_PHYSICS_PRESETS, JointPhysics
from agent_aware_envs.objects.procedural import CATEGORIES, ObjectSpec, sample_object
from agent_aware_envs.protocols import PROTOCOLS, TASKS
from agent_aware_envs.robots import ROBOT_UIDS
from agent_aware_envs.tasks.registration import ENV_IDS, env_id, register_ids

register_ids()

__all__ = ["CATEGORIES", "ENV_IDS", "JOINT_PHYSICS_PRESETS", "PROTOCOLS", "ROBOT_UIDS", "TASKS", "JointPhysics",
           "ObjectModel", "ObjectSpec", "env_id", "sample_object"]
__version__ = "0.1.0"
