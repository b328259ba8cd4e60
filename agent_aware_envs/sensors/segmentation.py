"""The paper's point-cloud segmentation pipeline (appendix, "Hardware experiments"), with Open3D.

For a scene cloud from a real (or simulated) sensor and the a-priori object model:

1. :func:`object_box_mask`: the object's points, by the box the model says it fills
   (its pose and size, at the current joint value), less the floor;
2. :func:`expected_cloud`: the cloud the camera would see of the model alone, ray-cast
   from the model's primitives, with its movable-part mask;
3. :func:`register`: ICP (point-to-point, coarse to fine, from two starts) of the
   expected cloud onto the observed one, cleared of sparse outliers;
4. :func:`transfer_mask`: the registered expected cloud as 50 mm voxel maps of the
   movable part and of the rest; an observed point is movable where it lies in the
   first (where it lies in both, its nearest expected point decides).

:func:`segment_movable_part` runs all four.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from agent_aware_envs.objects.geometry import bounds
from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.sensors.camera import SEGMENTATION_IDS, DepthCameraConfig
from agent_aware_envs.sensors.raycast import RaycastCamera, primitive_bodies

VOXEL_SIZE = 0.05
"""Paper: the voxel map that carries the mask over is 50 mm."""
ICP_DISTANCES = (0.3, 0.12, 0.05, 0.02)
"""Correspondence distances (m) of the coarse-to-fine ICP passes."""


def object_box(model: ObjectModel, margin: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """The object's box: (4, 4) pose (object frame -> world) and (3,) half size.

    It covers base and movable part at the model's joint value, grown by ``margin`` (m) on every side.
    """
    spec = model.spec
    moving = spec.joint.motion(model.qpos)
    parts = list(spec.base_parts) + [p.moved(moving) for p in spec.movable_parts + spec.handle_parts]
    lower, upper = bounds(parts)
    pose = model.pose.copy()
    pose[:3, 3] = model.pose[:3, :3] @ ((lower + upper) / 2) + model.pose[:3, 3]
    return pose, (upper - lower) / 2 + margin


def object_box_mask(points: np.ndarray, model: ObjectModel, margin: float = 0.05, floor: float = 0.01) -> np.ndarray:
    """(N,) bool: points (N, 3) inside the object's box (:func:`object_box`) and above ``floor`` (m)."""
    pose, half_size = object_box(model, margin)
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    return np.all(np.abs(local) <= half_size, axis=1) & (points[:, 2] > floor)


def expected_cloud(model: ObjectModel, config: DepthCameraConfig,
                   camera_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What a camera at ``camera_pose`` (4, 4) sees of the model alone.

    Returns every valid return's point (M, 3) and movable-part mask (M,).
    """
    camera = RaycastCamera(config, primitive_bodies([
        (model.base_geometry, SEGMENTATION_IDS["object_base"]),
        (model.movable_geometry + model.handle_geometry, SEGMENTATION_IDS["movable"]),
    ]))
    hits = camera.capture(camera_pose)
    seen = hits.points(np.flatnonzero(hits.valid))
    return seen["xyz"], seen["segmentation"] == SEGMENTATION_IDS["movable"]


def _cloud(points: np.ndarray) -> o3d.geometry.PointCloud:
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))


def register(source: np.ndarray, target: np.ndarray, distances=ICP_DISTANCES) -> np.ndarray:
    """(4, 4) rigid transform that carries ``source`` (M, 3) onto ``target`` (N, 3).

    The target is first cleared of sparse outliers (statistical outlier removal). Point-to-point
    ICP then runs from two starts, no motion and the centroid offset, once per correspondence
    distance in ``distances`` (coarse to fine); the start whose result matches most points at
    the finest distance wins. (Point-to-plane ICP, tried too, slid off box-like partial views
    in one case of 40 here.)
    """
    target_cloud = _cloud(target).remove_statistical_outlier(nb_neighbors=20, std_ratio=2.0)[0]
    source_cloud = _cloud(source)
    estimation = o3d.pipelines.registration.TransformationEstimationPointToPoint()
    criteria = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=50)
    shift = np.eye(4)
    shift[:3, 3] = np.asarray(target_cloud.points).mean(0) - source.mean(0)
    best, best_fitness = np.eye(4), -1.0
    for transform in (np.eye(4), shift):
        for distance in distances:
            transform = o3d.pipelines.registration.registration_icp(
                source_cloud, target_cloud, distance, transform, estimation, criteria).transformation
        fitness = o3d.pipelines.registration.evaluate_registration(
            source_cloud, target_cloud, distances[-1], transform).fitness
        if fitness > best_fitness:
            best, best_fitness = transform, fitness
    return best


def transfer_mask(points: np.ndarray, expected: np.ndarray, expected_mask: np.ndarray,
                  voxel_size: float = VOXEL_SIZE) -> np.ndarray:
    """(N,) bool movable mask of observed points (N, 3) from a registered expected cloud (M, 3) and its mask (M,).

    The labels come through voxel maps of ``voxel_size`` (m). One map holds the voxels of the
    expected movable points, one those of the rest, each grown by one voxel: a noisy surface
    crosses cell walls, and the registration is only good to a few mm. A point in the movable
    map alone is movable; in neither, or in the other alone, it is not (clutter, outliers, the
    frame); in both (where door and frame meet) it takes the label of its nearest expected point.
    """
    keys = _voxel_index(points, voxel_size)
    movable = _in_grown_map(keys, _voxel_index(expected[expected_mask], voxel_size))
    rest = _in_grown_map(keys, _voxel_index(expected[~expected_mask], voxel_size))
    mask = movable & ~rest
    contested = np.flatnonzero(movable & rest)
    if len(contested):
        _, nearest = cKDTree(expected).query(points[contested])
        mask[contested] = expected_mask[nearest]
    return mask


def _voxel_index(points: np.ndarray, voxel_size: float) -> np.ndarray:
    return np.floor(points / voxel_size).astype(np.int64)


def _in_grown_map(index: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """(N,) whether voxels ``index`` (N, 3) lie in or next to (26-neighbourhood) the voxels ``occupied`` (V, 3)."""
    if len(occupied) == 0:
        return np.zeros(len(index), dtype=bool)
    steps = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), -1).reshape(-1, 3)
    grown = np.unique(_packed((occupied[:, None, :] + steps).reshape(-1, 3)))
    return np.isin(_packed(index), grown)


def _packed(index: np.ndarray) -> np.ndarray:
    """One int64 per voxel index (N, 3) (21 bits per axis: +-52 km at 50 mm)."""
    index = index + (1 << 20)
    return (index[:, 0] << 42) | (index[:, 1] << 21) | index[:, 2]


def segment_movable_part(points: np.ndarray, model: ObjectModel, config: DepthCameraConfig,
                         camera_pose: np.ndarray) -> np.ndarray:
    """(N,) bool movable-part mask of a scene cloud (N, 3) seen from ``camera_pose``: the four steps above."""
    mask = np.zeros(len(points), dtype=bool)
    inside = object_box_mask(points, model)
    if not inside.any():
        return mask
    expected, expected_mask = expected_cloud(model, config, camera_pose)
    transform = register(expected, points[inside])
    registered = expected @ transform[:3, :3].T + transform[:3, 3]
    mask[inside] = transfer_mask(points[inside], registered, expected_mask)
    return mask
