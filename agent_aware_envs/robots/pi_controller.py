"""Dynamically compensated PI joint-velocity controller (paper appendix, "Low-level controller").

The action is a joint-velocity reference u. The desired velocity qd_d moves toward
u at each joint's acceleration limit (the Panda's published limits; a step change
of u becomes a ramp qdd_d = +-a_max), and at every simulation sub-step the joint
torque is

    tau = M(q) qdd_d + C(q, qd_d) qd_d + g(q) - K_D (qd - qd_d) - K_I int(qd - qd_d) dt

computed by one inverse-dynamics pass. Where the
paper has positive diagonal gains, these are inertia-scaled, K_D = M(q) k_d and
K_I = M(q) k_i with scalar-per-joint k_d (1/s) and k_i (1/s^2): positive definite
instead of diagonal, which decouples the joints and keeps the explicit torque loop
stable at a 2 ms step on the light wrist links as well as on the 40 kg base.

For a holonomic base the first three entries of u may be given in the base frame
(vx, vy, yaw rate); they are rotated into the world-frame x/y joints here.
Torques are clipped to the joints' effort limits, so a finger can push only as
hard as the real motors allow.

The sub-step runs in C (``pi_controller.c``: the same formulas, with a recursive
Newton-Euler pass over the articulation's links for the inverse dynamics) where a C
compiler builds it and the controller drives all of the articulation's joints in order;
otherwise in NumPy with SAPIEN's Pinocchio model, which defines it.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from mani_skill.agents.controllers.base_controller import BaseController, ControllerConfig

from agent_aware_envs import native

SOURCE = Path(__file__).with_name("pi_controller.c")
MAX_LINKS = 64
"""The kernel's largest articulation (links); larger ones take the NumPy code."""
JOINT_TYPES = {"fixed": 0, "revolute": 1, "revolute_unwrapped": 1, "prismatic": 2}
"""PhysX joint types the kernel models, with its codes."""


@functools.cache
def library() -> ctypes.CDLL | None:
    """The compiled ``pi_controller.c``, or None (with a warning) where no C compiler builds it."""
    lib = native.load(SOURCE, "the PI controller runs its slower NumPy code")
    if lib is None:
        return None
    pointer = ctypes.c_void_p
    lib.pi_substep.argtypes = [ctypes.c_int, pointer, pointer, pointer, pointer, pointer]
    lib.pi_substep.restype = None
    lib.joint_forces.argtypes = [pointer] * 6
    lib.joint_forces.restype = None
    return lib


def native_model(articulation, gravity, kd, ki, effort, accel_step, dt: float, integral_limit: float):
    """The kernel's model of a PhysX ``articulation`` and the gains: (ints int32, doubles float64), or None.

    None where the articulation has a joint type the kernel does not model or more than :data:`MAX_LINKS` links.
    ``gravity`` (3,) is in the world frame; the kernel works in the root link's frame. See ``pi_controller.c``.
    """
    links = articulation.get_links()
    if len(links) > MAX_LINKS:
        return None
    dofs = {joint.name: i for i, joint in enumerate(articulation.get_active_joints())}
    parents, dof_index, types, rows = [], [], [], []
    for i, link in enumerate(links):
        joint, parent = link.joint, (-1 if link.parent is None else link.parent.index)
        if joint.type not in JOINT_TYPES or link.index != i or parent >= i:  # the kernel walks parents first
            return None
        parents.append(parent)
        dof_index.append(dofs.get(joint.name, -1) if joint.type != "fixed" else -1)
        types.append(JOINT_TYPES[joint.type])
        in_parent = joint.pose_in_parent.to_transformation_matrix()
        child = joint.pose_in_child.inv().to_transformation_matrix()
        centre = link.cmass_local_pose.to_transformation_matrix()
        inertia = centre[:3, :3] @ np.diag(link.inertia) @ centre[:3, :3].T
        rows.append(np.concatenate([in_parent[:3, :3].ravel(), in_parent[:3, 3], child[:3, :3].ravel(), child[:3, 3],
                                    [link.mass], centre[:3, 3], inertia.ravel()]))
    root_rotation = articulation.get_root_pose().to_transformation_matrix()[:3, :3]
    ints = np.array([len(links), len(dofs), *parents, *dof_index, *types], dtype=np.int32)
    doubles = np.concatenate([np.concatenate(rows), root_rotation.T @ np.asarray(gravity, dtype=np.float64),
                              kd, ki, effort, accel_step, [dt, integral_limit]])
    return ints, doubles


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
        self._indices = self.active_joint_indices.cpu().numpy()
        self._all_joints = np.array_equal(self._indices, np.arange(self.articulation.max_dof))
        self._accel_step = self._accel * self._dt
        if self.config.base_frame_joints is not None:
            names = [j.name for j in self.joints]
            self._base_idx = [names.index(name) for name in self.config.base_frame_joints]
        num_envs = self.scene.num_envs
        # the controller state (qd_d, integral, u_next per env) and the kernel's buffers, which it reads and writes
        self._state = np.zeros((num_envs, 3, n))
        self._qd_d, self._integral, self._u_next = self._state[:, 0], self._state[:, 1], self._state[:, 2]
        self._measured = np.zeros((num_envs, 2, n), dtype=np.float32)
        self._tau = np.zeros((num_envs, n), dtype=np.float32)
        self._kernel = self._native_substep()
        self._cpu_substep = None if self.scene.gpu_sim_enabled else self._one_cpu_env_substep()

    def _native_substep(self):
        """The kernel's sub-step as a call without arguments, or None for the NumPy code."""
        lib = library() if self._all_joints else None
        if lib is None:
            return None
        model = native_model(self.articulation._objs[0], self.config.gravity, self._kd, self._ki, self._effort,
                             self._accel_step, self._dt, self.config.integral_limit)
        if model is None:
            return None
        self._model = model  # kept alive: the kernel reads it through the pointers below
        pointers = [array.ctypes.data for array in (*model, self._measured, self._state, self._tau)]
        return functools.partial(lib.pi_substep, self.scene.num_envs, *pointers)

    def _one_cpu_env_substep(self):
        """:meth:`before_simulation_step` of ManiSkill's one CPU env as a call without arguments.

        It reads and drives the PhysX articulation directly (the batched torch views cost more than the physics),
        with what it touches looked up once: it runs ten times a control step.
        """
        physx_art = self.articulation._objs[0]
        measured_q, measured_qd, tau = self._measured[0, 0], self._measured[0, 1], self._tau[0]
        torques = self._kernel if self._kernel is not None else self._numpy_torques
        set_qf = physx_art.set_qf

        def substep():
            measured_q[:] = physx_art.qpos
            measured_qd[:] = physx_art.qvel
            torques()
            set_qf(tau)

        return substep

    def reset(self):
        """Zero the integrated velocity error, the desired velocity and the reference, shape (num_envs, n) each."""
        self._state[:] = 0.0

    def _to_joint_space(self, action: np.ndarray) -> np.ndarray:
        """Rotate base-frame (vx, vy) into world-frame joint velocities of the x/y joints."""
        if self.config.base_frame_joints is None:
            return action
        ix, iy, iyaw = self._base_idx
        if self.scene.gpu_sim_enabled:
            yaw = self.articulation.get_qpos()[..., self._indices[iyaw]].cpu().numpy()
        else:  # one CPU env: the PhysX articulation's own array
            yaw = self.articulation._objs[0].qpos[self._indices[iyaw] : self._indices[iyaw] + 1]
        c, s = np.cos(yaw), np.sin(yaw)
        joint = action.copy()
        joint[:, ix] = c * action[:, ix] - s * action[:, iy]
        joint[:, iy] = s * action[:, ix] + c * action[:, iy]
        return joint

    def set_action(self, action):
        """Take ``action`` as the velocity reference of the next control step, base-frame entries rotated to world."""
        action = self._preprocess_action(action)
        if isinstance(action, torch.Tensor):
            action = action.numpy(force=True)  # detached, in CPU memory: one torch call
        action = np.asarray(action, dtype=np.float64)
        self._u_next[:] = self._to_joint_space(action)

    @property
    def velocity_reference(self) -> np.ndarray:
        """The joint-space velocity reference of the current control step, shape (num_envs, n) (a copy)."""
        return self._u_next.copy()

    def before_simulation_step(self):
        """Ramp the desired velocity toward the reference and apply the compensated PI torques, clipped to effort."""
        if self._cpu_substep is not None:
            self._cpu_substep()
            return
        self._measured[:, 0] = self.articulation.get_qpos().cpu().numpy()
        self._measured[:, 1] = self.articulation.get_qvel().cpu().numpy()
        if self._kernel is not None:
            self._kernel()
        else:
            self._numpy_torques()
        self.articulation.set_qf(torch.from_numpy(self._tau).to(self.device))
        self.scene.px.gpu_apply_articulation_qf()

    @functools.cached_property
    def _models(self) -> list:
        """SAPIEN's Pinocchio model of each env's articulation, made on first use (a few ms per reset otherwise)."""
        return [art.create_pinocchio_model() for art in self.articulation._objs]

    def _numpy_torques(self):
        """The sub-step in NumPy with Pinocchio's inverse dynamics: updates the state, writes ``_tau``."""
        # rate-limited reference: the desired velocity follows u at the joints' acceleration limits
        # (np.minimum/np.maximum rather than np.clip: small-array calls dominate)
        step = np.minimum(np.maximum(self._u_next - self._qd_d, -self._accel_step), self._accel_step)
        self._qd_d += step
        feedforward = step / self._dt  # qdd_d
        for env, model in enumerate(self._models):
            q, qd = self._measured[env].astype(np.float64)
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
                self._tau[env] = full
            else:
                self._tau[env] = 0.0
                self._tau[env, self._indices] = full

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
        self._integral[:] = state["integral"]
        self._qd_d[:] = state["qd_d"]
        self._u_next[:] = state["u_next"]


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
        gravity: the world's gravity (m/s^2) that the inverse dynamics compensates (Pinocchio's default, the scene's).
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
    gravity: Sequence[float] = (0.0, 0.0, -9.81)
    base_frame_joints: Sequence[str] | None = None
    normalize_action: bool = False
    controller_cls = PIJointVelController
