"""The robot's depth camera: intrinsics, mounting, and the fixed-size point cloud it yields.

The paper observes the object from the robot's point of view with an Azure Kinect
on the mobile base. The default here is that sensor's narrow-field depth mode,
2x2 binned (320 x 288 px, 75 x 65 deg), mounted low on the front of the base
and tilted slightly up, so an object 1.75-3 m ahead at 0.5-1.2 m height fills the
middle of the image. Frames follow OpenCV: x right, y down, z forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SEGMENTATION_IDS = {"ground": 0, "robot": 1, "object_base": 2, "movable": 3}
"""Per-point segmentation ids of ``obs_mode="pointcloud"``; the movable part includes its handle."""

WHERE2ACT_POINTS = 10000
"""Points per cloud of the Where2Act network the paper builds on (its ``num_point_per_shape``)."""


@dataclass(frozen=True)
class DepthCameraConfig:
    """A pinhole depth camera fixed to the robot's base.

    Attributes:
        width, height: image size (px).
        fov_x_deg, fov_y_deg: horizontal and vertical field of view (deg).
        near, far: depth range (m); returns outside it are dropped, as a real sensor drops them.
        mount_xyz: camera centre in the base frame (m) (x forward, z up; the base is 0.6 m long
            with its top at 0.4 m, so the default sits just in front of it).
        tilt_deg: rotation of the optical axis above the base's forward direction (deg).
        num_points: points per observation, sampled uniformly from the valid returns (with
            repetition where there are fewer).
        link: the robot link the camera is fixed to.
    """

    width: int = 320
    height: int = 288
    fov_x_deg: float = 75.0
    fov_y_deg: float = 65.0
    near: float = 0.25
    far: float = 5.46
    mount_xyz: tuple[float, float, float] = (0.32, 0.0, 0.45)
    tilt_deg: float = 10.0
    num_points: int = WHERE2ACT_POINTS
    link: str = "base_link"

    def __post_init__(self):
        if self.width < 1 or self.height < 1 or self.num_points < 1:
            raise ValueError(f"width, height and num_points must be positive, got {self.width}, {self.height}, {self.num_points}")
        if not (0 < self.fov_x_deg < 180 and 0 < self.fov_y_deg < 180):
            raise ValueError(f"fields of view must lie in (0, 180) deg, got {self.fov_x_deg}, {self.fov_y_deg}")
        if not 0 < self.near < self.far:
            raise ValueError(f"need 0 < near < far, got near={self.near}, far={self.far}")

    @property
    def intrinsic(self) -> np.ndarray:
        """(3, 3) pinhole matrix K (principal point at the image centre)."""
        fx = self.width / 2 / math.tan(math.radians(self.fov_x_deg) / 2)
        fy = self.height / 2 / math.tan(math.radians(self.fov_y_deg) / 2)
        return np.array([[fx, 0.0, self.width / 2], [0.0, fy, self.height / 2], [0.0, 0.0, 1.0]])

    def mount_pose(self) -> np.ndarray:
        """(4, 4) camera frame (OpenCV axes) -> base-link frame."""
        tilt = math.radians(self.tilt_deg)
        forward = np.array([math.cos(tilt), 0.0, math.sin(tilt)])  # optical axis z
        right = np.array([0.0, -1.0, 0.0])  # image x: the base's -y (looking along +x)
        down = np.cross(forward, right)  # image y
        pose = np.eye(4)
        pose[:3, :3] = np.stack([right, down, forward], axis=1)
        pose[:3, 3] = self.mount_xyz
        return pose
