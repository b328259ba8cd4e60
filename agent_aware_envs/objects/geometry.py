"""Geometric primitives shared by the object generators, the simulator builder and the object model.

A primitive is a box or a cylinder with a pose in some frame, stored as a 4x4
homogeneous transform. Cylinders follow SAPIEN's convention: the axis is the
primitive's local x axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def transform(position=(0.0, 0.0, 0.0), rotation: np.ndarray | None = None) -> np.ndarray:
    """4x4 transform from a position (3,) and an optional rotation matrix (3, 3)."""
    matrix = np.eye(4)
    matrix[:3, 3] = position
    if rotation is not None:
        matrix[:3, :3] = rotation
    return matrix


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` rad about the unit vector ``axis`` (Rodrigues)."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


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
        return Cylinder(self.radius, self.half_length, matrix @ self.pose, self.name)

    def corners(self) -> np.ndarray:
        """Corners (8, 3) of the cylinder's bounding box, in the frame of ``pose``."""
        return Box((self.half_length, self.radius, self.radius), self.pose).corners()


Primitive = Box | Cylinder


def bounds(primitives) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lower (3,), upper (3,)) of a collection of primitives."""
    points = np.concatenate([p.corners() for p in primitives])
    return points.min(axis=0), points.max(axis=0)
