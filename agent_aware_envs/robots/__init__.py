"""The suite's robots (:mod:`~agent_aware_envs.robots.agents`), their URDFs and low-level control.

This module names them without importing the simulator, for argument parsers and configs.
"""

MOBILE_PANDA_FINGER = "mobile_panda_finger"
"""Holonomic base + Panda arm + one fixed finger: the paper's robot, the default."""
FLOATING_FINGER = "floating_finger"
"""The same finger on a free 6-DoF base: the disembodied end effector of the EE-aware baseline."""
ROBOT_UIDS = (MOBILE_PANDA_FINGER, FLOATING_FINGER)
"""Every robot uid, the default first; :data:`~agent_aware_envs.robots.agents.ROBOTS` holds their classes."""
