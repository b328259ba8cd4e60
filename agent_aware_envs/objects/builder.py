"""Turn an :class:`ObjectSpec` into a SAPIEN/ManiSkill articulation.

The base link is fixed; the movable link's frame coincides with the object frame
when the joint is at 0, so every primitive keeps the pose the generator gave it.
Visual shapes are added only when the scene can render.
"""

from __future__ import annotations

import numpy as np
import sapien
import sapien.physx as physx

from agent_aware_envs.objects.geometry import Box, Primitive, frame_with_x_axis
from agent_aware_envs.objects.physics import HOLD_BAND, HOLD_TIME_S
from agent_aware_envs.objects.procedural import ObjectSpec

CONTACT_MATERIAL = dict(static_friction=0.01, dynamic_friction=0.01, restitution=0.0)
"""Paper setting: low friction (0.01) between contacting surfaces."""

GROUND_PLANE_POSE = sapien.Pose(q=[0.7071068, 0.0, -0.7071068, 0.0])
"""The floor plane at z = 0 (SAPIEN planes have their normal along local +x)."""

BASE_COLOR = (0.75, 0.75, 0.78, 1.0)
MOVABLE_COLOR = (0.25, 0.45, 0.75, 1.0)
HANDLE_COLOR = (0.85, 0.35, 0.2, 1.0)


def _pose(matrix: np.ndarray) -> sapien.Pose:
    return sapien.Pose(matrix.astype(np.float32))


def _add(link_builder, part: Primitive, material, density: float, color, visual: bool, collision: bool = True) -> None:
    pose = _pose(part.pose)
    if isinstance(part, Box):
        if collision:
            link_builder.add_box_collision(pose, half_size=part.half_size, material=material, density=density)
        if visual:
            link_builder.add_box_visual(pose, half_size=part.half_size,
                                        material=sapien.render.RenderMaterial(base_color=color))
    else:
        if collision:
            link_builder.add_cylinder_collision(pose, radius=part.radius, half_length=part.half_length,
                                                material=material, density=density)
        if visual:
            link_builder.add_cylinder_visual(pose, radius=part.radius, half_length=part.half_length,
                                             material=sapien.render.RenderMaterial(base_color=color))


def _describe(builder, spec: ObjectSpec, visual: bool) -> None:
    """Links, shapes and joint of ``spec`` into an (empty) articulation builder.

    Collision comes from the spec's mesh files where it has them (a loaded model: each connected piece a
    convex shape), else from its primitives; visuals (with a render device) from its visual mesh files where
    it has them (a loaded model's own, textures included), else from the primitives.
    """
    material = physx.PhysxMaterial(**CONTACT_MATERIAL)
    meshes = bool(spec.collision_meshes)
    visual_files = visual and bool(spec.visual_meshes)
    visual = visual and not visual_files
    base = builder.create_link_builder()
    base.set_name("base")
    for part in spec.base_parts:
        _add(base, part, material, spec.base_density, BASE_COLOR, visual, collision=not meshes)
    movable = builder.create_link_builder(base)
    movable.set_name("movable")
    for part in spec.movable_parts:
        _add(movable, part, material, spec.movable_density, MOVABLE_COLOR, visual, collision=not meshes)
    for part in spec.handle_parts:
        _add(movable, part, material, spec.movable_density, HANDLE_COLOR, visual, collision=not meshes)
    for mesh in spec.collision_meshes:
        link, density = (base, spec.base_density) if mesh.part == "base" else (movable, spec.movable_density)
        link.add_multiple_convex_collisions_from_file(mesh.path, _pose(mesh.pose), mesh.scale, material, density)
    for mesh in spec.visual_meshes if visual_files else ():
        (base if mesh.part == "base" else movable).add_visual_from_file(mesh.path, _pose(mesh.pose), mesh.scale)
    joint_frame = np.eye(4)
    joint_frame[:3, :3] = frame_with_x_axis(spec.joint.axis)
    joint_frame[:3, 3] = spec.joint.origin
    movable.set_joint_name("object_joint")
    movable.set_joint_properties(
        spec.joint.type,
        limits=[list(spec.joint.limits)],
        pose_in_parent=_pose(joint_frame),
        pose_in_child=_pose(joint_frame),
        friction=0.0,
        damping=0.0,
    )


def _finish(spec: ObjectSpec, joint, links) -> None:
    """Joint friction, counterbalance and link damping of a built object (SAPIEN or ManiSkill handles)."""
    physics, band = spec.physics, HOLD_BAND[spec.joint.type]
    # the holding friction: a spring at the anchor (set every sub-step), saturating at the friction value
    stiffness = physics.friction / band
    joint.set_drive_properties(stiffness=stiffness, damping=stiffness * HOLD_TIME_S, force_limit=physics.friction,
                               mode="force")
    # SAPIEN's joint takes a float (given an array, numpy 2.3 converts it with a deprecation warning); ManiSkill's
    # handle an array
    joint.set_drive_velocity_target(0.0 if isinstance(joint, physx.PhysxArticulationJoint) else np.zeros(1))
    for link in links:
        if link.name == "movable":
            link.disable_gravity = physics.counterbalanced
        # PhysX's default link damping would add an undocumented drag on top of the calibrated joint damping
        link.set_linear_damping(0.0)
        link.set_angular_damping(0.0)


def build_object(scene, spec: ObjectSpec, name: str, scene_idxs=None):
    """Build ``spec`` into ``scene`` (a ManiSkillScene); returns the ManiSkill Articulation."""
    builder = scene.create_articulation_builder()
    if scene_idxs is not None:
        builder.set_scene_idxs(scene_idxs)
    builder.initial_pose = sapien.Pose(p=[0.0, 0.0, float(np.mean(spec.center_z_range))])
    _describe(builder, spec, scene.can_render())
    articulation = builder.build(name=name, fix_root_link=True)
    _finish(spec, articulation.active_joints[0], articulation.links)
    return articulation


def build_physx_object(scene: sapien.Scene, spec: ObjectSpec, pose: np.ndarray) -> physx.PhysxArticulation:
    """Build ``spec`` at world ``pose`` (4, 4) into a plain SAPIEN scene (collision only).

    The physx rollout model's copies.
    """
    builder = scene.create_articulation_builder()
    builder.initial_pose = _pose(pose)
    _describe(builder, spec, visual=False)
    articulation = builder.build(fix_root_link=True)
    _finish(spec, articulation.get_active_joints()[0], articulation.get_links())
    return articulation
