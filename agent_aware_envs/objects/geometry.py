"""Geometric primitives shared by the object generators, the simulator builder and the object model.

A primitive is a box or a cylinder with a pose in some frame, stored as a 4x4
homogeneous transform. Cylinders follow SAPIEN's convention: the axis is the
primitive's local x axis.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import trimesh


def transform(position=(0.0, 0.0, 0.0), rotation: np.ndarray | None = None) -> np.ndarray:
    """4x4 transform from a position (3,) and an optional rotation matrix (3, 3)."""
    matrix = np.eye(4)
    matrix[:3, 3] = position
    if rotation is not None:
        matrix[:3, :3] = rotation
    return matrix


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` rad about the unit vector ``axis`` (Rodrigues)."""
    identity, k, k_squared = _rodrigues_terms(np.asarray(axis, dtype=np.float64).tobytes())
    return identity + np.sin(angle) * k + (1 - np.cos(angle)) * k_squared


@functools.lru_cache(maxsize=256)
def _rodrigues_terms(axis_bytes: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # per axis, kept: a controller step turns the same joint axis several times, and these cost more than the sum
    axis = np.frombuffer(axis_bytes, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    terms = (np.eye(3), k, k @ k)
    for term in terms:
        term.setflags(write=False)
    return terms


def frame_with_x_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix (3, 3) whose first column is the unit vector ``axis``."""
    x = np.asarray(axis, dtype=np.float64)
    x = x / np.linalg.norm(x)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


Y_AXIS_CYLINDER = frame_with_x_axis(np.array([0.0, 1.0, 0.0]))
Z_AXIS_CYLINDER = frame_with_x_axis(np.array([0.0, 0.0, 1.0]))


@dataclass(frozen=True)
class Box:
    """Box with half extents ``half_size`` (3,) at ``pose`` (4, 4)."""

    half_size: tuple[float, float, float]
    pose: np.ndarray = field(default_factory=lambda: np.eye(4), compare=False)
    name: str = ""

    def moved(self, matrix: np.ndarray) -> Box:
        """This box moved by ``matrix`` (4, 4): the same box at pose ``matrix @ pose``."""
        return Box(self.half_size, matrix @ self.pose, self.name)

    def corners(self) -> np.ndarray:
        """The 8 corners (8, 3) in the frame of ``pose``."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        local = signs * np.asarray(self.half_size)
        return local @ self.pose[:3, :3].T + self.pose[:3, 3]


@dataclass(frozen=True)
class Cylinder:
    """Cylinder of ``radius`` and ``half_length`` along its local x axis at ``pose`` (4, 4)."""

    radius: float
    half_length: float
    pose: np.ndarray = field(default_factory=lambda: np.eye(4), compare=False)
    name: str = ""

    def moved(self, matrix: np.ndarray) -> Cylinder:
        """This cylinder moved by ``matrix`` (4, 4): the same cylinder at pose ``matrix @ pose``."""
        return Cylinder(self.radius, self.half_length, matrix @ self.pose, self.name)

    def corners(self) -> np.ndarray:
        """Corners (8, 3) of the cylinder's bounding box, in the frame of ``pose``."""
        return Box((self.half_length, self.radius, self.radius), self.pose).corners()


Primitive = Box | Cylinder


@dataclass(frozen=True)
class MeshFile:
    """A mesh file of a loaded model, used as a collision mesh or as a visual mesh.

    As a collision mesh each connected piece of it is one convex shape; as a visual mesh it is drawn as it is.

    Attributes:
        path: the mesh file.
        pose: (4, 4) placement in the object frame (the movable part's at joint value 0), applied after ``scale``.
        scale: (3,) per-axis scale of the file's vertices.
        part: "base" or "movable" (a handle's meshes are the movable part's).
    """

    path: str
    pose: np.ndarray = field(compare=False)
    scale: tuple[float, float, float]
    part: str

    def moved(self, matrix: np.ndarray) -> MeshFile:
        """This mesh file moved by ``matrix`` (4, 4): the same file, scale and part at pose ``matrix @ pose``."""
        return MeshFile(self.path, matrix @ self.pose, self.scale, self.part)


def bounds(primitives) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lower (3,), upper (3,)) of a collection of primitives."""
    points = np.concatenate([p.corners() for p in primitives])
    return points.min(axis=0), points.max(axis=0)


CYLINDER_SECTIONS = 32
"""Sides of the polygon that stands for a cylinder in a triangle mesh."""


def turned_to_x(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A trimesh primitive built along z, turned so its axis is x (SAPIEN's cylinder and capsule axis)."""
    return mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0.0, 1.0, 0.0]))


def placed_mesh(mesh: trimesh.Trimesh, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float32 of ``mesh`` moved by ``pose`` (4, 4), and its triangles (F, 3) uint32."""
    vertices = np.asarray(mesh.vertices) @ pose[:3, :3].T + pose[:3, 3]
    return vertices.astype(np.float32), np.asarray(mesh.faces, dtype=np.uint32)


def primitive_mesh(primitive: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) in the primitive's frame of reference and triangles (F, 3) of a model box or cylinder."""
    if isinstance(primitive, Box):
        mesh = trimesh.creation.box(extents=2 * np.asarray(primitive.half_size))
    elif isinstance(primitive, Cylinder):
        mesh = turned_to_x(trimesh.creation.cylinder(radius=primitive.radius, height=2 * primitive.half_length,
                                                      sections=CYLINDER_SECTIONS))
    else:
        raise TypeError(f"no triangle mesh for primitive {type(primitive).__name__}")
    return placed_mesh(mesh, primitive.pose)
