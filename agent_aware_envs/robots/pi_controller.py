"""Dynamically compensated PI joint-velocity controller (paper appendix, "Low-level controller").

The action is a joint-velocity reference u. The desired velocity qd_d moves toward
u at each joint's acceleration limit (the Panda's published limits; a step change
of u becomes a ramp qdd_d = +-a_max), and at every simulation sub-step the joint
torque is

    tau = M(q) qdd_d + C(q, qd_d) qd_d + g(q) - K_D (qd - qd_d) - K_I int(qd - qd_d) dt

computed with SAPIEN's Pinocchio model (one inverse-dynamics call). Where the
paper has positive diagonal gains, these are inertia-scaled, K_D = M(q) k_d and
K_I = M(q) k_i with scalar-per-joint k_d (1/s) and k_i (1/s^2): positive definite
instead of diagonal, which decouples the joints and keeps the explicit torque loop
stable at a 2 ms step on the light wrist links as well as on the 40 kg base.

For a holonomic base the first three entries of u may be given in the base frame
(vx, vy, yaw rate); they are rotated into the world-frame x/y joints here.
Torques are clipped to the joints' effort limits, so a finger can push only as
hard as the real motors allow.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from gymnasium import spaces
from mani_skill.agents.controllers.base_controller import BaseController, ControllerConfig


class PIJointVelController(BaseController):
    """Dynamically compensated PI joint-velocity controller: torques from a joint-velocity reference."""
    config: PIJointVelControllerConfig
    sets_target_qpos = False
    sets_target_qvel = False

    def _initialize_action_space(self):
        n = len(self.joints)
        low = np.float32(np.broadcast_to(self.config.lower, n))
        high = np.float32(np.broadcast_to(self.config.upper, n))
        self.single_action_space = spaces.Box(low, high, dtype=np.float32)

    def set_drive_property(self):
        """Zero the PhysX drive stiffness, damping, force limit and joint friction of every controlled joint."""
        # torque control: the PhysX drives must not add any force of their own
        for joint in self.joints:
            joint.set_drive_properties(0.0, 0.0, force_limit=0.0, mode="force")
            joint.set_friction(0.0)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        n = len(self.joints)
        self._n = n
        self._dt = 1.0 / (self._control_freq * self._sim_steps)
        self._kd = np.broadcast_to(np.asarray(self.config.kd, dtype=np.float64), n).copy()
        self._ki = np.broadcast_to(np.asarray(self.config.ki, dtype=np.float64), n).copy()
        self._effort = np.broadcast_to(np.asarray(self.config.effort_limit, dtype=np.float64), n).copy()
        self._accel = np.broadcast_to(np.asarray(self.config.acceleration_limit, dtype=np.float64), n).copy()
        self._models = [art.create_pinocchio_model() for art in self.articulation._objs]
        self._indices = self.active_joint_indices.cpu().numpy()
        self._all_joints = np.array_equal(self._indices, np.arange(self.articulation.max_dof))
        self._accel_step = self._accel * self._dt
        if self.config.base_frame_joints is not None:
            names = [j.name for j in self.joints]
            self._base_idx = [names.index(name) for name in self.config.base_frame_joints]

    def reset(self):
        """Zero the integrated velocity error, the desired velocity and the reference, shape (num_envs, n) each."""
        num_envs = self.scene.num_envs
        self._integral = np.zeros((num_envs, self._n))
        self._qd_d = np.zeros((num_envs, self._n))
        self._u_next = np.zeros((num_envs, self._n))

    def _to_joint_space(self, action: np.ndarray) -> np.ndarray:
        """Rotate base-frame (vx, vy) into world-frame joint velocities of the x/y joints."""
        if self.config.base_frame_joints is None:
            return action
        ix, iy, iyaw = self._base_idx
        yaw = self.articulation.get_qpos()[..., self._indices[iyaw]].cpu().numpy()
        c, s = np.cos(yaw), np.sin(yaw)
        joint = action.copy()
        joint[:, ix] = c * action[:, ix] - s * action[:, iy]
        joint[:, iy] = s * action[:, ix] + c * action[:, iy]
        return joint

    def set_action(self, action):
        """Take ``action`` as the velocity reference of the next control step, base-frame entries rotated to world."""
        action = self._preprocess_action(action)
        if isinstance(action, torch.Tensor):
            action = action.detach().cpu().numpy()
        action = np.asarray(action, dtype=np.float64)
        self._u_next = self._to_joint_space(action)

    @property
    def velocity_reference(self) -> np.ndarray:
        """The joint-space velocity reference of the current control step, shape (num_envs, n)."""
        return self._u_next

    def before_simulation_step(self):
        """Ramp the desired velocity toward the reference and apply the compensated PI torques, clipped to effort."""
        # rate-limited reference: the desired velocity follows u at the joints' acceleration limits
        # (np.minimum/np.maximum rather than np.clip: this runs at every sub-step, and small-array calls dominate)
        step = np.minimum(np.maximum(self._u_next - self._qd_d, -self._accel_step), self._accel_step)
        self._qd_d = self._qd_d + step
        feedforward = step / self._dt  # qdd_d
        gpu = self.scene.gpu_sim_enabled
        if gpu:
            qpos_all = self.articulation.get_qpos().cpu().numpy().astype(np.float64)
            qvel_all = self.articulation.get_qvel().cpu().numpy().astype(np.float64)
            tau_all = np.zeros_like(qpos_all)
        for env, (model, physx_art) in enumerate(zip(self._models, self.articulation._objs, strict=True)):
            # on the CPU backend read the PhysX articulation directly: the batched torch views cost more than the physics
            q, qd = (qpos_all[env], qvel_all[env]) if gpu else (physx_art.qpos.astype(np.float64), physx_art.qvel.astype(np.float64))
            qd_d = self._qd_d[env]
            err = (qd if self._all_joints else qd[self._indices]) - qd_d
            acceleration = feedforward[env] - self._kd * err - self._ki * self._integral[env]
            if self._all_joints:  # the controlled joints are the articulation's, in order: no scatter and gather
                qd_ref, acc = qd_d, acceleration
            else:
                qd_ref, acc = qd.copy(), np.zeros_like(q)
                qd_ref[self._indices], acc[self._indices] = qd_d, acceleration
            full = model.compute_inverse_dynamics(q, qd_ref, acc)
            if not self._all_joints:
                full = full[self._indices]
            scale = 1.0
            if (np.abs(full) > self._effort).any():
                # scale the whole acceleration down until every torque fits its limit: clipping joints one
                # by one would break the inertial decoupling and can drive the light wrist joints unstable
                bias = model.compute_inverse_dynamics(q, qd_ref, np.zeros_like(q))  # C qd_d + g
                if not self._all_joints:
                    bias = bias[self._indices]
                scale = self._feasible_scale(bias, full - bias)
                full = np.clip(bias + scale * (full - bias), -self._effort, self._effort)
            if scale >= 1.0:  # anti-windup: integrate only while the command is realizable
                limit = self.config.integral_limit
                self._integral[env] = np.minimum(np.maximum(self._integral[env] + err * self._dt, -limit), limit)
            if self._all_joints:
                tau = full
            else:
                tau = np.zeros_like(q)
                tau[self._indices] = full
            if gpu:
                tau_all[env] = tau
            else:
                physx_art.set_qf(tau.astype(np.float32))
        if gpu:
            self.articulation.set_qf(torch.as_tensor(tau_all, dtype=torch.float32, device=self.device))
            self.scene.px.gpu_apply_articulation_qf()

    def _feasible_scale(self, bias: np.ndarray, inertial: np.ndarray) -> float:
        """Largest s in [0, 1] with |bias + s * inertial| <= effort on every joint."""
        room = self._effort - np.sign(inertial) * bias
        demand = np.abs(inertial)
        limited = demand > 1e-9
        if not limited.any():
            return 1.0
        return float(np.clip((room[limited] / demand[limited]).min(), 0.0, 1.0))

    def get_state(self) -> dict:
        """Copies of the controller state: ``integral``, ``qd_d`` and ``u_next``, each (num_envs, n)."""
        return dict(integral=self._integral.copy(), qd_d=self._qd_d.copy(), u_next=self._u_next.copy())

    def set_state(self, state: dict):
        """Restore the controller state saved by :meth:`get_state`."""
        self._integral = np.array(state["integral"], dtype=np.float64)
        self._qd_d = np.array(state["qd_d"], dtype=np.float64)
        self._u_next = np.array(state["u_next"], dtype=np.float64)


@dataclass
class PIJointVelControllerConfig(ControllerConfig):
    """Configuration of :class:`PIJointVelController`.

    Attributes:
        joint_names: controlled joints, in action order.
        lower, upper: velocity-reference bounds per joint (m/s or rad/s); actions are clipped to them.
        kd: velocity-error gain k_d (1/s), scaled by M(q) into K_D.
        ki: integral gain k_i (1/s^2), scaled by M(q) into K_I.
        effort_limit: per-joint force/torque limit (N or N m).
        acceleration_limit: per-joint limit on the desired acceleration (m/s^2 or rad/s^2).
        integral_limit: anti-windup bound on the integrated velocity error (m or rad).
        base_frame_joints: names of the (x, y, yaw) joints whose first two action entries
            are base-frame velocities; None means every entry is a joint velocity.
        normalize_action: if True the action space is [-1, 1] and scaled to [lower, upper].
    """

    lower: Sequence[float] = ()
    upper: Sequence[float] = ()
    kd: float | Sequence[float] = 40.0
    ki: float | Sequence[float] = 200.0
    effort_limit: float | Sequence[float] = 100.0
    acceleration_limit: float | Sequence[float] = 10.0
    integral_limit: float = 0.2
    base_frame_joints: Sequence[str] | None = None
    normalize_action: bool = False
    controller_cls = PIJointVelController
