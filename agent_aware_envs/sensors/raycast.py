"""Depth images and point clouds by ray casting the simulator's collision geometry with Open3D.

The render-device-free backend: every collision shape of the scene's bodies (robot
links, the object's base and movable part, the ground plane), or every primitive of
an object model, becomes a triangle mesh once, in its body's frame; each capture
moves the meshes to the bodies' current poses, builds one Open3D ``RaycastingScene``
and casts one ray per pixel. Returns carry the hit point, the surface normal
(facing the camera) and the segmentation id of the body hit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import sapien.physx as physx
import trimesh

from agent_aware_envs.objects.geometry import CYLINDER_SECTIONS, placed_mesh, primitive_mesh, turned_to_x
from agent_aware_envs.sensors.camera import DepthCameraConfig, DepthReturns

GROUND_HALF_EXTENT = 25.0
"""Half side (m) of the square that stands for the ground plane."""


def shape_mesh(shape: physx.PhysxCollisionShape) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) in the body frame and triangles (F, 3) of one PhysX collision shape."""
    if isinstance(shape, physx.PhysxCollisionShapeBox):
        mesh = trimesh.creation.box(extents=2 * np.asarray(shape.half_size))
    elif isinstance(shape, physx.PhysxCollisionShapeCylinder):
        mesh = turned_to_x(trimesh.creation.cylinder(radius=shape.radius, height=2 * shape.half_length,
                                                      sections=CYLINDER_SECTIONS))
    elif isinstance(shape, physx.PhysxCollisionShapeCapsule):
        mesh = turned_to_x(trimesh.creation.capsule(height=2 * shape.half_length, radius=shape.radius))
    elif isinstance(shape, physx.PhysxCollisionShapeSphere):
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=shape.radius)
    elif isinstance(shape, physx.PhysxCollisionShapeConvexMesh | physx.PhysxCollisionShapeTriangleMesh):
        mesh = trimesh.Trimesh(np.asarray(shape.get_vertices()) * np.asarray(shape.get_scale()),
                               np.asarray(shape.get_triangles()), process=False)
    elif isinstance(shape, physx.PhysxCollisionShapePlane):
        # the plane's normal is its local x; a large square in local y-z stands for it
        e = GROUND_HALF_EXTENT
        vertices = np.array([[0.0, -e, -e], [0.0, e, -e], [0.0, e, e], [0.0, -e, e]])
        mesh = trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), process=False)
    else:
        raise TypeError(f"no triangle mesh for collision shape {type(shape).__name__}")
    return placed_mesh(mesh, shape.get_local_pose().to_transformation_matrix())


@dataclass
class Body:
    """A rigid body as the ray caster sees it.

    Attributes:
        vertices: (V, 3) body-frame vertices; triangles: (F, 3) indices into them.
        segment: segmentation id of its returns.
        pose: returns the body's (4, 4) world pose now.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    segment: int
    pose: Callable[[], np.ndarray]


def _merged(meshes) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes[:-1]])
    triangles = [t + np.uint32(o) for (_, t), o in zip(meshes, offsets, strict=True)]
    return np.concatenate([v for v, _ in meshes]), np.concatenate(triangles)


def component_bodies(components) -> list[Body]:
    """Bodies of (PhysX rigid component, segmentation id) pairs: their collision shapes, at their current poses."""
    bodies = []
    for component, segment in components:
        meshes = [shape_mesh(shape) for shape in component.get_collision_shapes()]
        if meshes:
            bodies.append(Body(*_merged(meshes), int(segment),
                               lambda c=component: c.entity_pose.to_transformation_matrix()))
    return bodies


def primitive_bodies(parts) -> list[Body]:
    """Static bodies of (world-frame primitives, segmentation id) pairs, e.g. an ObjectModel's geometry."""
    return [Body(*_merged([primitive_mesh(p) for p in primitives]), int(segment), lambda: np.eye(4))
            for primitives, segment in parts if primitives]


class RaycastCamera:
    """A depth camera over a set of bodies (:func:`component_bodies`, :func:`primitive_bodies`)."""

    def __init__(self, config: DepthCameraConfig, bodies: list[Body]):
        self.config = config
        self._intrinsic = o3d.core.Tensor(config.intrinsic)
        self._bodies = list(bodies)
        if not self._bodies:
            raise ValueError("a ray-cast camera needs at least one body with geometry")
        self._triangle_segment = np.concatenate([np.full(len(b.triangles), b.segment, dtype=np.int32)
                                                 for b in self._bodies])

    def capture(self, camera_pose: np.ndarray) -> DepthReturns:
        """Cast one ray per pixel from camera pose (4, 4) (camera frame, OpenCV axes -> world)."""
        vertices, triangles, offset = [], [], 0
        for body in self._bodies:
            pose = body.pose().astype(np.float32)
            vertices.append(body.vertices @ pose[:3, :3].T + pose[:3, 3])
            triangles.append(body.triangles + np.uint32(offset))
            offset += len(body.vertices)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(np.concatenate(vertices)), o3d.core.Tensor(np.concatenate(triangles)))
        # Open3D builds the rays (through pixel centres, unit depth): a numpy product here would be
        # several times slower on a busy machine (BLAS threads)
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            self._intrinsic, o3d.core.Tensor(np.linalg.inv(camera_pose)), self.config.width, self.config.height)
        rays = rays.reshape((-1, 6))
        hits = scene.cast_rays(rays)
        depth = hits["t_hit"].numpy()  # directions have unit depth: the ray parameter is the depth
        valid = (depth >= self.config.near) & (depth <= self.config.far)  # inf (no hit) fails both
        # a miss has an invalid primitive id: its segment is never read (it is not valid)
        primitive = np.minimum(hits["primitive_ids"].numpy(), len(self._triangle_segment) - 1)
        return DepthReturns(camera_pose[:3, 3].astype(np.float32), rays[:, 3:].numpy(), depth, valid,
                            self._triangle_segment[primitive], self.config.width, hits["primitive_normals"].numpy())
