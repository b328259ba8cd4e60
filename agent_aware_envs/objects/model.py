"""The controller's a-priori knowledge of the object (the paper assumes it is known).

:class:`ObjectModel` is a snapshot in the world frame: joint type, axis, origin,
limits, current value, and the collision geometry of the base, the movable part
and its handle at the current joint value. It is derived from the
:class:`ObjectSpec` and the object's root pose and joint state only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent_aware_envs.objects.geometry import Primitive
from agent_aware_envs.objects.physics import JointPhysics
from agent_aware_envs.objects.procedural import ObjectSpec


@dataclass(frozen=True)
class ObjectModel:
    """World-frame model of the articulated object at one instant.

    Attributes:
        category: object category.
        joint_type: "revolute" or "prismatic".
        axis: (3,) joint axis in the world frame; positive motion opens.
        origin: (3,) a point on the joint axis in the world frame.
        limits: (closed, open) joint values.
        qpos: current joint value (rad or m).
        qvel: current joint velocity.
        pose: (4, 4) object frame -> world.
        base_geometry: primitives of the fixed body, world frame.
        movable_geometry: primitives of the movable part at ``qpos``, world frame.
        handle_geometry: primitives of the handle at ``qpos``, world frame.
        handle_point: (3,) centre of the handle's front face at ``qpos``, world frame.
        handle_normal: (3,) outward normal there.
        hook_point: (3,) free space behind the handle where the finger fits to pull it, world frame.
        hook_direction: (3,) direction along which the finger enters it.
        physics: joint friction and damping.
        spec: the generator's full description (object frame).
    """

    category: str
    joint_type: str
    axis: np.ndarray
    origin: np.ndarray
    limits: tuple[float, float]
    qpos: float
    qvel: float
    pose: np.ndarray
    base_geometry: tuple[Primitive, ...]
    movable_geometry: tuple[Primitive, ...]
    handle_geometry: tuple[Primitive, ...]
    handle_point: np.ndarray
    handle_normal: np.ndarray
    hook_point: np.ndarray
    hook_direction: np.ndarray
    physics: JointPhysics
    spec: ObjectSpec

    @classmethod
    def from_state(cls, spec: ObjectSpec, pose: np.ndarray, qpos: float, qvel: float) -> ObjectModel:
        """The model of ``spec`` at root pose ``pose`` (4, 4), joint value ``qpos`` and joint velocity ``qvel``."""
        moving = pose @ spec.joint.motion(qpos)
        rotation = pose[:3, :3]
        return cls(
            category=spec.category,
            joint_type=spec.joint.type,
            axis=rotation @ spec.joint.axis,
            origin=pose[:3, :3] @ spec.joint.origin + pose[:3, 3],
            limits=spec.joint.limits,
            qpos=float(qpos),
            qvel=float(qvel),
            pose=pose,
            base_geometry=tuple(p.moved(pose) for p in spec.base_parts),
            movable_geometry=tuple(p.moved(moving) for p in spec.movable_parts),
            handle_geometry=tuple(p.moved(moving) for p in spec.handle_parts),
            handle_point=moving[:3, :3] @ spec.handle_point + moving[:3, 3],
            handle_normal=moving[:3, :3] @ spec.handle_normal,
            hook_point=moving[:3, :3] @ spec.hook_point + moving[:3, 3],
            hook_direction=moving[:3, :3] @ spec.hook_direction,
            physics=spec.physics,
            spec=spec,
        )

    def movable_transform(self, q: float) -> np.ndarray:
        """Transform (4, 4) taking the movable part's closed placement (object frame) to world at value ``q``."""
        return self.pose @ self.spec.joint.motion(q)
