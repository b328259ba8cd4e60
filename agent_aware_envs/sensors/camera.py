"""The robot's depth camera: intrinsics, mounting, and the fixed-size point cloud it yields.

The paper observes the object from the robot's point of view with an Azure Kinect
on the mobile base. The default here is that sensor's narrow-field depth mode,
2x2 binned (320 x 288 px, 75 x 65 deg), mounted low on the front of the base
and tilted slightly up, so an object 1.75-3 m ahead at 0.5-1.2 m height fills the
middle of the image. Frames follow OpenCV: x right, y down, z forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

SEGMENTATION_IDS = {"ground": 0, "robot": 1, "object_base": 2, "movable": 3}
"""Per-point segmentation ids of ``obs_mode="pointcloud"``; the movable part includes its handle."""

WHERE2ACT_POINTS = 10000
"""Points per cloud of the Where2Act network the paper builds on (its ``num_point_per_shape``)."""


@dataclass(frozen=True)
class DepthNoise:
    """Depth noise of a time-of-flight camera such as the paper's Azure Kinect, applied per pixel.

    Each return's depth d becomes d + N(0, sigma(d)^2), sigma(d) = ``sigma_m + sigma_per_m * d``, along its
    pixel's ray; returns at a depth edge (:func:`depth_edges`) are dropped, as a time-of-flight sensor
    invalidates the mixed pixels there. The defaults (1 mm + 1.5 mm per metre: about 4 mm at the object's
    2-3 m) are a chosen model within the Azure Kinect DK's specified random error (standard deviation at
    most 17 mm), not a calibration. The ray caster's normals stay the geometry's; the SAPIEN camera's come
    from the noisy depth image.

    Attributes:
        sigma_m: standard deviation at zero depth (m).
        sigma_per_m: growth of the standard deviation per metre of depth.
        edge_jump_m: a pixel this far (m) off the surface through its neighbours is at an edge and dropped
            (:func:`depth_edges`); 0 keeps every pixel.
    """

    sigma_m: float = 0.001
    sigma_per_m: float = 0.0015
    edge_jump_m: float = 0.05

    def __post_init__(self):
        if self.sigma_m < 0 or self.sigma_per_m < 0 or self.edge_jump_m < 0:
            raise ValueError(f"depth noise settings must be >= 0, got {self}")

    def apply(self, returns: DepthReturns, rng: np.random.Generator) -> DepthReturns:
        """``returns`` with noisy depths and edge pixels marked invalid."""
        depth = returns.depth.copy()
        valid = returns.valid.copy()
        width = returns.width
        height = len(depth) // width
        if self.edge_jump_m > 0:
            valid &= ~depth_edges(np.where(valid, depth, np.inf).reshape(height, width), self.edge_jump_m).reshape(-1)
        noisy = np.flatnonzero(valid)
        depth[noisy] += (rng.standard_normal(len(noisy)).astype(np.float32)
                         * (self.sigma_m + self.sigma_per_m * depth[noisy]))
        return replace(returns, depth=depth, valid=valid)


def depth_edges(depth: np.ndarray, jump_m: float) -> np.ndarray:
    """(H, W) bool: the pixels of a depth image (H, W) (inf where nothing returned) at a depth edge.

    A pixel is at an edge where its depth lies more than ``jump_m`` from the depth its two neighbours along a
    row or a column predict for a plane through them (inverse depth is affine in pixel coordinates on a plane,
    so the prediction is the harmonic mean of theirs). A slanted surface, even the floor at a grazing angle,
    has no edge; a pixel beside a jump to a farther surface, or to nothing, has one. Border pixels never do.
    """
    inverse = 1.0 / depth
    edges = np.zeros(depth.shape, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for before, here, after in (((slice(None), slice(None, -2)), (slice(None), slice(1, -1)),
                                     (slice(None), slice(2, None))),
                                    ((slice(None, -2), slice(None)), (slice(1, -1), slice(None)),
                                     (slice(2, None), slice(None)))):
            predicted = 2.0 / (inverse[before] + inverse[after])
            edges[here] |= ~(np.abs(depth[here] - predicted) <= jump_m)
    return edges & np.isfinite(depth)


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
        depth_noise: a :class:`DepthNoise` model, or None for exact depths (the default).
        drop_floor: leave the floor's returns out, so the cloud's points land on the robot and the
            object (about 3/4 of a default cloud lies on the floor otherwise); off by default.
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
    depth_noise: DepthNoise | None = None
    drop_floor: bool = False

    def __post_init__(self):
        if self.width < 1 or self.height < 1 or self.num_points < 1:
            raise ValueError("width, height and num_points must be positive, "
                             f"got {self.width}, {self.height}, {self.num_points}")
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


@dataclass
class DepthReturns:
    """One depth image's returns, per pixel (H * W, row by row), from either camera backend.

    Attributes:
        origin: (3,) camera centre, world frame.
        directions: (H * W, 3) world-frame ray directions through the pixel centres (unit depth).
        depth: (H * W,) depth along the optical axis (m).
        valid: (H * W,) returns within the camera's [near, far].
        segmentation: (H * W,) int32 segmentation ids (:data:`SEGMENTATION_IDS`) where valid.
        width: W, the image's width (px).
        normal: (H * W, 3) world-frame surface normals (any length and sign), or None to take them from the
            depth image: at each pixel, the cross product of the differences to its horizontal and vertical
            neighbours, each on the side with the smaller depth step (as a real sensor's organised cloud
            gives them).
    """

    origin: np.ndarray
    directions: np.ndarray
    depth: np.ndarray
    valid: np.ndarray
    segmentation: np.ndarray
    width: int
    normal: np.ndarray | None = None

    def points(self, pixels: np.ndarray) -> dict[str, np.ndarray]:
        """The returns at valid pixel indices ``pixels`` (M,), as arrays keyed by name.

        They are ``xyz`` (M, 3) world frame, ``normal`` (M, 3) unit, facing the camera, and ``segmentation`` (M,)
        int32 body ids.
        """
        directions = self.directions[pixels]
        normal = self.normal[pixels] if self.normal is not None else self._image_normals(pixels)
        normal = normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
        normal = np.where(((normal * directions).sum(-1) > 0)[:, None], -normal, normal).clip(-1.0, 1.0)
        return dict(xyz=(self.origin + directions * self.depth[pixels, None]).astype(np.float32),
                    normal=normal.astype(np.float32), segmentation=self.segmentation[pixels].astype(np.int32))

    def _image_normals(self, pixels: np.ndarray) -> np.ndarray:
        """(M, 3) normals at ``pixels`` from the depth image (see ``normal``).

        A pixel with no valid neighbour on an axis faces the camera.
        """
        width, count = self.width, len(self.depth)
        row, column = np.divmod(pixels, width)
        depth = np.where(self.valid, self.depth, np.inf)
        here = self.directions[pixels] * self.depth[pixels, None]

        def along(step: int, inside_before: np.ndarray, inside_after: np.ndarray) -> np.ndarray:
            before, after = (np.where(inside_before, pixels - step, pixels),
                             np.where(inside_after, pixels + step, pixels))
            # inf where the neighbour is outside the image or invalid
            jump_before = np.where(inside_before, np.abs(depth[before] - depth[pixels]), np.inf)
            jump_after = np.where(inside_after, np.abs(depth[after] - depth[pixels]), np.inf)
            use_after = jump_after <= jump_before
            other = np.where(use_after, after, before)
            delta = self.directions[other] * self.depth[other, None] - here
            delta = np.where(use_after[:, None], delta, -delta)
            return np.where(np.isfinite(np.minimum(jump_before, jump_after))[:, None], delta, 0.0)

        horizontal = along(1, column > 0, column < width - 1)
        vertical = along(width, row > 0, pixels + width < count)
        normal = np.cross(horizontal, vertical)
        flat = np.linalg.norm(normal, axis=-1) < 1e-12
        normal[flat] = -self.directions[pixels][flat]
        return normal
