"""The suite's robots (:mod:`~agent_aware_envs.robots.agents`), their URDFs and low-level control.

This module names and describes them without importing the simulator, for argument parsers, configs and the
controller's kinematic model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MOBILE_PANDA_FINGER = "mobile_panda_finger"
"""Holonomic base + Panda arm + one fixed finger: the paper's robot, the default."""
FLOATING_FINGER = "floating_finger"
"""The same finger on a free 6-DoF base: the disembodied end effector of the EE-aware baseline."""
ROBOT_UIDS = (MOBILE_PANDA_FINGER, FLOATING_FINGER)
"""Every robot uid, the default first; :data:`~agent_aware_envs.robots.agents.ROBOTS` holds their classes."""


@dataclass(frozen=True, eq=False)
class RobotDescription:
    """What a kinematic model of a robot is built from (``policies.robot_model.RobotModel.from_description``).

    Attributes:
        uid: the agent's uid.
        urdf_path: the generated URDF the simulator loaded.
        joint_names: the controlled joints, in command order (n,).
        velocity_lower, velocity_upper: (n,) command bounds (m/s, rad/s; the base's in its own frame).
        acceleration_limit: (n,) the PI controller's acceleration limits.
        base_frame_joints: the holonomic base's x, y, yaw joints (commanded in the base frame), or None.
        shoulder_link: the arm's shoulder link (the arm-reach cost's centre), or None.
        rest: (n,) the posture the posture cost pulls toward, or None.
        posture_joints: the joints the posture cost counts.
    """

    uid: str
    urdf_path: str
    joint_names: tuple[str, ...]
    velocity_lower: np.ndarray
    velocity_upper: np.ndarray
    acceleration_limit: np.ndarray
    base_frame_joints: tuple[str, ...] | None = None
    shoulder_link: str | None = None
    rest: np.ndarray | None = None
    posture_joints: tuple[str, ...] = ()
