"""The two robots of the suite, registered as ManiSkill agents.

* ``mobile_panda_finger``: holonomic base (virtual x, y, yaw joints) + Franka Panda
  arm + one fixed cylindrical finger (r = 8 mm, 7 cm). n_q = 10.
* ``floating_finger``: the same finger on a free 6-DoF base (x, y, z, yaw, pitch,
  roll joints; the finger points along the roll axis), no arm: the disembodied end
  effector of the EE-aware baseline.

Both build collision-only bodies when no render device exists (ManiSkill's URDF
loader skips visuals then) and load visuals too when one does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from copy import deepcopy

import numpy as np
import sapien
import torch
from mani_skill.agents.base_agent import BaseAgent, Keyframe
from mani_skill.agents.controllers import PDJointPosControllerConfig
from mani_skill.agents.registration import register_agent

from agent_aware_envs.robots import FLOATING_FINGER, MOBILE_PANDA_FINGER, RobotDescription, urdf
from agent_aware_envs.robots.pi_controller import PIJointVelController, PIJointVelControllerConfig

ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
BASE_JOINTS = ["base_x_joint", "base_y_joint", "base_yaw_joint"]
FLOAT_JOINTS = [f"float_{a}_joint" for a in ("x", "y", "z", "yaw", "pitch", "roll")]

ARM_VELOCITY_LIMIT = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
"""Panda joint speed limits (rad/s) from its URDF."""
ARM_EFFORT_LIMIT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Panda joint torque limits (N m) from its URDF."""
ARM_ACCELERATION_LIMIT = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
"""Panda joint acceleration limits (rad/s^2), from Franka's published specification."""
BASE_VELOCITY_LIMIT = np.array([0.5, 0.5, 1.0])
"""Base command bounds: vx, vy (m/s, base frame) and yaw rate (rad/s)."""
BASE_EFFORT_LIMIT = np.array([2000.0, 2000.0, 500.0])
WRIST_KD, WRIST_KI = 300.0, 2000.0
"""The wrist joints' (panda_joint5-7) PI gains (1/s, 1/s^2; inertia-scaled like the others), 5x the arm's: on the
light wrist links the arm's gains give so little torque that a door's reaction back-drives the wrist and the finger
slides off the handle (docs/experiments/2026-12-23-joint-physics.md); k_d dt = 0.6 at the 2 ms step, stable."""
BASE_ACCELERATION_LIMIT = np.array([2.0, 2.0, 4.0])
"""Base acceleration limits: m/s^2 (x, y) and rad/s^2 (yaw)."""

MAX_DEPENETRATION_SPEED = 1.0
"""How fast (m/s) PhysX may push a robot link out of a penetration. Its default (1e32) lets a wrist link that is
wedged against a part leave it within one 2 ms sub-step at tens of rad/s, which ends the episode's physics check."""

ARM_REST = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])
"""Arm tucked in front of the body, finger pointing forward-down."""

FINGER_MATERIAL = dict(static_friction=0.01, dynamic_friction=0.01, restitution=0.0)
"""Paper setting: low friction (0.01) between contacting surfaces."""


def _pi_modes(lower, upper, kd, ki, effort, acceleration, base_frame_joints, joints) -> dict:
    pi = PIJointVelControllerConfig(
        joint_names=joints,
        lower=lower,
        upper=upper,
        kd=kd,
        ki=ki,
        effort_limit=effort,
        acceleration_limit=acceleration,
        base_frame_joints=base_frame_joints,
        normalize_action=False,
    )
    normalized = deepcopy(pi)
    normalized.normalize_action = True
    delta_pos = PDJointPosControllerConfig(
        joints, lower=-0.05, upper=0.05, stiffness=2000.0, damping=200.0,
        force_limit=effort, normalize_action=True, use_delta=True,
    )
    return dict(pi_joint_vel=pi, pi_joint_vel_normalized=normalized, pd_joint_delta_pos=delta_pos)


class _FingerAgent(BaseAgent):
    """Shared parts: finger tip link, control modes and the low-friction material."""

    ee_link_name = "finger_tip"
    joint_names: list[str]
    disable_self_collisions = False

    urdf_file: Callable[[bool], str]
    """``urdf_file(visual)``: path of the generated URDF, with or without visual shapes."""

    def _load_articulation(self, initial_pose=None):
        # visuals only exist where a render device does
        self.urdf_path = self.urdf_file(self.scene.can_render())
        super()._load_articulation(initial_pose)
        for link in self.robot.links:
            for component in link._objs:
                component.max_depenetration_velocity = MAX_DEPENETRATION_SPEED

    @classmethod
    def control_modes(cls) -> list[str]:
        """Names of the control modes this robot offers; the first is the default."""
        return ["pi_joint_vel", "pi_joint_vel_normalized", "pd_joint_delta_pos"]

    def set_control_mode(self, control_mode=None):
        super().set_control_mode(control_mode)
        # ManiSkill switches gravity off on robot links for its PD controllers; the PI
        # controller compensates gravity itself, so the robot keeps its weight there.
        compensates = isinstance(self.controller, PIJointVelController)
        if not self.scene._gpu_sim_initialized:
            for link in self.robot.links:
                link.disable_gravity = not compensates

    def set_action(self, action):
        """ManiSkill's: reject a NaN action on the CPU backend, then hand it to the controller."""
        if not self.scene.gpu_sim_enabled:
            # on a NumPy view of the CPU tensor: one torch call, where the check in torch takes four
            values = action.numpy(force=True) if isinstance(action, torch.Tensor) else np.asarray(action)
            if np.isnan(values).any():
                raise ValueError("Action cannot be NaN. Environment received:", action)
        self.controller.set_action(action)

    def _after_init(self):
        self.ee_link = self.robot.links_map[self.ee_link_name]
        self.finger_link = self.robot.links_map["finger"]

    @property
    def n_q(self) -> int:
        return len(self.joint_names)

    @property
    def description(self) -> RobotDescription:
        """This robot as its kinematic model needs it (:class:`RobotDescription`)."""
        return RobotDescription(
            self.uid, self.urdf_path, tuple(self.joint_names), self.velocity_lower, self.velocity_upper,
            self._controller_configs["pi_joint_vel"].acceleration_limit, **self._posture_parts())

    def _posture_parts(self) -> dict:
        """:class:`RobotDescription`'s base, shoulder and posture fields (none for a robot without a base)."""
        return {}


@register_agent()
class MobilePandaFinger(_FingerAgent):
    """Holonomic base (virtual x, y, yaw joints), Franka Panda arm and one fixed finger: ``mobile_panda_finger``."""
    uid = MOBILE_PANDA_FINGER
    urdf_file = staticmethod(urdf.mobile_panda_finger_path)
    urdf_config = dict(
        _materials=dict(finger=FINGER_MATERIAL),
        link=dict(finger=dict(material="finger", patch_radius=0.01, min_patch_radius=0.01)),
    )
    joint_names = BASE_JOINTS + ARM_JOINTS
    keyframes = dict(rest=Keyframe(qpos=np.concatenate([[0.0, 0.0, 0.0], ARM_REST]), pose=sapien.Pose()))

    velocity_lower = -np.concatenate([BASE_VELOCITY_LIMIT, ARM_VELOCITY_LIMIT])
    velocity_upper = np.concatenate([BASE_VELOCITY_LIMIT, ARM_VELOCITY_LIMIT])

    def _posture_parts(self) -> dict:
        return dict(base_frame_joints=tuple(BASE_JOINTS), shoulder_link="panda_link2",
                    rest=self.keyframes["rest"].qpos, posture_joints=tuple(ARM_JOINTS))

    @property
    def _controller_configs(self):
        return _pi_modes(
            self.velocity_lower, self.velocity_upper,
            kd=np.array([20.0, 20.0, 20.0] + [60.0] * 4 + [WRIST_KD] * 3),
            ki=np.array([100.0, 100.0, 100.0] + [400.0] * 4 + [WRIST_KI] * 3),
            effort=np.concatenate([BASE_EFFORT_LIMIT, ARM_EFFORT_LIMIT]),
            acceleration=np.concatenate([BASE_ACCELERATION_LIMIT, ARM_ACCELERATION_LIMIT]),
            base_frame_joints=BASE_JOINTS,
            joints=self.joint_names,
        )


@register_agent()
class FloatingFinger(_FingerAgent):
    """The finger alone on a free 6-DoF base (x, y, z, yaw, pitch, roll joints): ``floating_finger``."""
    uid = FLOATING_FINGER
    urdf_file = staticmethod(urdf.floating_finger_path)
    urdf_config = MobilePandaFinger.urdf_config
    joint_names = FLOAT_JOINTS
    keyframes = dict(rest=Keyframe(qpos=np.zeros(6), pose=sapien.Pose()))

    velocity_lower = -np.array([0.5, 0.5, 0.5, 2.0, 2.0, 2.0])
    velocity_upper = np.array([0.5, 0.5, 0.5, 2.0, 2.0, 2.0])

    @staticmethod
    def qpos_at(tip: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """Joint values (6,) that put the finger tip at ``tip`` (3,), pointing along the unit ``direction`` (3,).

        The finger is a rod: its roll is left at zero.
        """
        yaw, pitch = math.atan2(direction[1], direction[0]), -math.asin(max(-1.0, min(1.0, float(direction[2]))))
        root = np.asarray(tip, dtype=float) - np.asarray(direction, dtype=float) * (
            urdf.FINGER_MOUNT_THICKNESS + urdf.FINGER_LENGTH)
        return np.array([*root, yaw, pitch, 0.0])

    @property
    def _controller_configs(self):
        return _pi_modes(
            self.velocity_lower, self.velocity_upper,
            kd=60.0, ki=400.0,
            effort=np.array([200.0, 200.0, 200.0, 20.0, 20.0, 20.0]),
            acceleration=np.array([3.0, 3.0, 3.0, 20.0, 20.0, 20.0]),
            base_frame_joints=None,
            joints=self.joint_names,
        )


ROBOTS = {cls.uid: cls for cls in (MobilePandaFinger, FloatingFinger)}
"""Robot uid -> agent class, for validation of ``robot_uids``.

Its keys are :data:`~agent_aware_envs.robots.ROBOT_UIDS`.
"""
