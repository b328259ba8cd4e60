"""The ``physx`` rollout model: the physics engine as the model, as in the paper.

One plain SAPIEN scene (PhysX CPU, collision shapes only) holds K copies of the
robot and the object, ``spacing`` metres apart, so one ``scene.step()`` advances
all samples. Each rollout copies the state in (robot joints and velocities,
object joint value), then steps every copy under its own input sequence:

* the robot is loaded from its URDF with gravity off (the real robot's low-level
  controller compensates gravity) and velocity-tracking joint drives; the drive
  targets follow the inputs at the controller's acceleration limits, as the PI
  controller's reference does (base inputs rotated from the base frame by the
  copy's current yaw);
* the object is built from the :class:`~agent_aware_envs.ObjectModel` (its spec
  and pose) with the same joint physics as the task's: its holding friction's
  anchor dragged and its viscous damping applied as a joint force every sub-step,
  its weight on or counterbalanced;
* finger-object contact, and every other contact, is PhysX's.

The copies are built only from the object model and the robot model, never from
the task's simulator. The clearance for the collision cost comes from the robot
model's spheres on the simulated joint trajectories, as in the kinematic model.
Shapes: K samples, T steps, n inputs.
"""

from __future__ import annotations

import numpy as np
import sapien
import sapien.physx as physx
import torch

from agent_aware_envs.objects.builder import CONTACT_MATERIAL, GROUND_PLANE_POSE, build_physx_object
from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.objects.physics import HOLD_BAND, dragged_anchor
from policies.costs import Rollout
from policies.dynamics import KinematicDynamics, State, evaluated_steps
from policies.robot_model import RobotModel

DRIVE_DAMPING = 1e4
"""Joint-drive damping (N s/m or N m s/rad): stiff velocity tracking, as the PI controller gives."""


class PhysxDynamics:
    """K physics copies of robot and object (see the module docstring).

    Args:
        robot: the robot model (its URDF, inputs and acceleration limits).
        object_model: the object snapshot (spec and pose).
        num_copies: K, the samples one rollout simulates.
        sim_freq: physics rate (Hz); each input step is split into whole sub-steps near it. The
            default, two sub-steps per 0.015 s input step, runs ~3x faster than 500 Hz; measured
            here, the joints then follow exact integration of the inputs within 3.4 mrad (1.7 at
            500 Hz, 6.8 with one sub-step), and a finger lifting a door is predicted as at 500 Hz.
        spacing: distance (m) between copies along x.
    """

    def __init__(self, robot: RobotModel, object_model: ObjectModel, num_copies: int, sim_freq: float = 133.3,
                 spacing: float = 20.0):
        self.robot = robot
        self.num_copies = num_copies
        self.sim_freq = sim_freq
        self.damping = np.float32(object_model.spec.physics.damping)
        self.hold_band = np.float32(HOLD_BAND[object_model.joint_type])
        self.kinematic = KinematicDynamics(robot, object_model)  # for the sphere clearance
        self.scene = sapien.Scene([physx.PhysxCpuSystem()])
        ground = self.scene.create_actor_builder()
        ground.add_plane_collision(GROUND_PLANE_POSE, material=physx.PhysxMaterial(**CONTACT_MATERIAL))
        ground.build_static()
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        builders, actors, _ = loader.parse(robot.urdf_path)
        if len(builders) != 1 or actors:
            raise ValueError(f"{robot.urdf_path}: expected one articulation, "
                             f"got {len(builders)} and {len(actors)} actors")
        for link in builders[0].link_builders:
            link.visual_records = []  # collision-only copies: this scene has no render system to hold visuals
        self.robots, self.objects = [], []
        for k in range(num_copies):
            offset = np.eye(4)
            offset[0, 3] = k * spacing
            self.objects.append(build_physx_object(self.scene, object_model.spec, offset @ object_model.pose))
            copy = builders[0].build()
            copy.set_root_pose(sapien.Pose(p=offset[:3, 3].astype(np.float32)))
            for link in copy.get_links():
                link.disable_gravity = True
            joints = copy.get_active_joints()
            if [j.name for j in joints] != robot.chain.active_joint_names:
                raise ValueError(f"URDF joints {[j.name for j in joints]} differ from the robot model's")
            for joint in joints:
                joint.set_drive_properties(stiffness=0.0, damping=DRIVE_DAMPING, force_limit=1e6, mode="force")
            self.robots.append((copy, joints))

    def rollout(self, state: State, inputs: torch.Tensor, step_s: float, interacting: bool) -> Rollout:
        """Simulate input sequences (K, T, n); physics always acts, ``interacting`` only drops the clearance."""
        K, T, n = inputs.shape
        if K != self.num_copies:
            raise ValueError(f"this model has {self.num_copies} copies, got {K} input sequences")
        substeps = max(1, round(step_s * self.sim_freq))
        self.scene.set_timestep(step_s / substeps)
        q0 = state.q.numpy().astype(np.float32)
        velocity = np.zeros((K, n), dtype=np.float32) if state.qd is None else np.tile(state.qd.numpy(), (K, 1))
        start_velocity = self._joint_velocity(q0[None], velocity[:1])[0]
        for (copy, _), part in zip(self.robots, self.objects, strict=True):
            copy.set_qpos(q0)
            copy.set_qvel(start_velocity)
            part.set_qpos(np.array([state.object_q], dtype=np.float32))
            part.set_qvel(np.zeros(1, dtype=np.float32))
        anchors = np.full((K, 1), state.object_q, dtype=np.float32)
        object_joints = [part.get_active_joints()[0] for part in self.objects]
        u = inputs.numpy()
        change = None if self.robot.acceleration_limit is None else self.robot.acceleration_limit.numpy() * step_s
        q = np.empty((K, T, n), dtype=np.float32)
        object_q = np.empty((K, T), dtype=np.float32)
        for t in range(T):
            velocity = u[:, t] if change is None else velocity + np.clip(u[:, t] - velocity, -change, change)
            targets = self._joint_velocity(np.stack([copy.get_qpos() for copy, _ in self.robots]), velocity)
            for (_, joints), target in zip(self.robots, targets, strict=True):
                for joint, value in zip(joints, target, strict=True):
                    joint.set_drive_velocity_target(float(value))
            for _ in range(substeps):
                for k, (part, joint) in enumerate(zip(self.objects, object_joints, strict=True)):
                    anchors[k] = dragged_anchor(anchors[k], part.get_qpos(), self.hold_band)
                    joint.set_drive_target(anchors[k])
                    part.set_qf(-self.damping * part.get_qvel())
                self.scene.step()
            for k, ((copy, _), part) in enumerate(zip(self.robots, self.objects, strict=True)):
                q[k, t] = copy.get_qpos()
                object_q[k, t] = part.get_qpos()[0]
        # simulated at every step, evaluated at the kinematic model's steps
        index, weight = evaluated_steps(T, self.kinematic.cost_stride)
        q = torch.from_numpy(q[:, index.numpy()]).to(inputs.dtype)
        frames = self.robot.chain.frames(q)
        object_q = torch.from_numpy(object_q[:, index.numpy()]).to(inputs.dtype)
        return Rollout(q=q, ee_pose=self.robot.ee_pose(frames), object_q=object_q,
                       clearance=None if interacting else self.kinematic.frame_clearance(frames, object_q),
                       reach=self.robot.reach(frames), step_weight=weight.to(inputs.dtype))

    def _joint_velocity(self, q: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Joint velocities (K, n) for inputs (K, n) at joint values ``q`` (K, n) (base inputs are base-frame)."""
        matrices = self.robot.input_to_joint_velocity(torch.as_tensor(q, dtype=self.robot.dtype))
        return (matrices @ torch.as_tensor(inputs, dtype=self.robot.dtype)[..., None])[..., 0].numpy()
