"""The point-cloud observation of a task: the robot's depth camera over the scene, a fixed number of points.

:class:`PointCloudSensor` sees the task's robot links, the object's base and movable
part and the ground (segmentation ids :data:`SEGMENTATION_IDS`) through a camera
backend fixed to a robot link (a SAPIEN camera where a render device exists, else
a ray caster of the collision geometry), and returns ``num_points`` of the valid
returns, drawn uniformly (with repetition only where there are fewer), by a
generator the caller seeds: the same episode seed and step give the same cloud.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import sapien.physx as physx
from gymnasium import spaces

from agent_aware_envs.sensors.camera import SEGMENTATION_IDS, DepthCameraConfig, DepthReturns
from agent_aware_envs.sensors.render import segment_palette

CLOUD_KEYS = ("xyz", "normal", "segmentation", "movable_mask")
POINTCLOUD_LAYOUTS = ("suite", "maniskill")
"""``pointcloud_layout=`` values: this suite's flat keys, or ManiSkill's nested ``pointcloud`` / ``sensor_param``."""
MANISKILL_CAMERA = "camera"
"""The robot's depth camera's name under ``sensor_param`` in ManiSkill's layout."""
_OPENCV_TO_OPENGL = np.diag([1.0, -1.0, -1.0, 1.0])  # x right, y down, z forward -> x right, y up, z backward


def cloud_spaces(num_points: int) -> dict[str, spaces.Box]:
    """The exact spaces of one cloud's arrays (no batch dimension)."""
    return dict(
        xyz=spaces.Box(-np.inf, np.inf, shape=(num_points, 3), dtype=np.float32),
        normal=spaces.Box(-1.0, 1.0, shape=(num_points, 3), dtype=np.float32),
        segmentation=spaces.Box(0, max(SEGMENTATION_IDS.values()), shape=(num_points,), dtype=np.int32),
        movable_mask=spaces.Box(0, 1, shape=(num_points,), dtype=np.bool_),
    )


def maniskill_layout(cloud: dict[str, np.ndarray], camera_pose: np.ndarray,
                     config: DepthCameraConfig) -> dict[str, dict[str, np.ndarray]]:
    """One cloud of :meth:`PointCloudSensor.observe` in ManiSkill's ``pointcloud`` layout, this suite's extras added.

    ``pointcloud``: ``xyzw`` (N, 4) float32, world frame, w = 1 (every point is a return); ``rgb`` (N, 3) uint8, the
    point's segment colour (the camera measures depth, not colour); ``segmentation`` (N, 1) int16, the ids of
    :data:`SEGMENTATION_IDS` (ManiSkill's are per actor); and ``normal`` (N, 3), ``movable_mask`` (N,).
    ``sensor_param[MANISKILL_CAMERA]``: ``extrinsic_cv`` (3, 4), ``cam2world_gl`` (4, 4), ``intrinsic_cv`` (3, 3),
    float32, from ``camera_pose`` (4, 4, OpenCV axes, camera -> world).
    """
    xyz = cloud["xyz"].astype(np.float32)
    points = dict(xyzw=np.concatenate([xyz, np.ones((len(xyz), 1), dtype=np.float32)], axis=1),
                  rgb=segment_palette()[cloud["segmentation"]],
                  segmentation=cloud["segmentation"].astype(np.int16)[:, None],
                  normal=cloud["normal"], movable_mask=cloud["movable_mask"])
    return dict(pointcloud=points, sensor_param=camera_parameters(camera_pose, config))


def camera_parameters(camera_pose: np.ndarray, config: DepthCameraConfig) -> dict[str, dict[str, np.ndarray]]:
    """ManiSkill's ``sensor_param`` of the robot's camera at ``camera_pose`` (4, 4, OpenCV axes, camera -> world).

    ``{MANISKILL_CAMERA: {extrinsic_cv (3, 4), cam2world_gl (4, 4), intrinsic_cv (3, 3)}}``, float32.
    """
    camera = dict(extrinsic_cv=np.linalg.inv(camera_pose)[:3].astype(np.float32),
                  cam2world_gl=(camera_pose @ _OPENCV_TO_OPENGL).astype(np.float32),
                  intrinsic_cv=config.intrinsic.astype(np.float32))
    return {MANISKILL_CAMERA: camera}


def camera_parameter_spaces() -> spaces.Dict:
    """The exact space of :func:`camera_parameters` (no batch dimension)."""
    camera = spaces.Dict({name: spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float32)
                          for name, shape in (("extrinsic_cv", (3, 4)), ("cam2world_gl", (4, 4)),
                                              ("intrinsic_cv", (3, 3)))})
    return spaces.Dict({MANISKILL_CAMERA: camera})


def maniskill_cloud_spaces(num_points: int) -> dict[str, spaces.Dict]:
    """The exact spaces of :func:`maniskill_layout`'s arrays (no batch dimension)."""
    flat = cloud_spaces(num_points)
    ids = max(SEGMENTATION_IDS.values())
    points = spaces.Dict(
        xyzw=spaces.Box(-np.inf, np.inf, shape=(num_points, 4), dtype=np.float32),
        rgb=spaces.Box(0, 255, shape=(num_points, 3), dtype=np.uint8),
        segmentation=spaces.Box(0, ids, shape=(num_points, 1), dtype=np.int16),
        normal=flat["normal"], movable_mask=flat["movable_mask"])
    return dict(pointcloud=points, sensor_param=camera_parameter_spaces())


def task_bodies(task) -> list[tuple[physx.PhysxRigidBaseComponent, int]]:
    """(component, segmentation id) of every body of a single-scene task: robot links, object links, ground."""
    bodies = [(link._objs[0], SEGMENTATION_IDS["robot"]) for link in task.agent.robot.links]
    for link in task.object.links:
        bodies.append((link._objs[0], SEGMENTATION_IDS["movable" if link.name == "movable" else "object_base"]))
    bodies.append((task.ground._objs[0].find_component_by_type(physx.PhysxRigidStaticComponent),
                   SEGMENTATION_IDS["ground"]))
    return bodies


class EmptyCloudError(RuntimeError):
    """The depth camera has no return within its depth range.

    Something closer than ``near`` fills the view, or it faces away from everything.
    """


class PointCloudSensor:
    """A depth camera on a robot link, giving fixed-size clouds.

    Args:
        config: the camera (its ``depth_noise`` and ``drop_floor`` apply here, to either backend).
        camera: the backend that renders it: a :class:`~agent_aware_envs.sensors.RaycastCamera` or a
            :class:`~agent_aware_envs.sensors.SapienDepthCamera`; anything whose ``capture(camera_pose)``
            returns :class:`~agent_aware_envs.sensors.camera.DepthReturns`.
        mount: returns the (4, 4) world pose of the frame the camera is fixed to (``config.mount_pose()``
            places it there), now.
    """

    def __init__(self, config: DepthCameraConfig, camera, mount: Callable[[], np.ndarray]):
        self.config = config
        self.camera = camera
        self._mount = mount
        self._mount_pose = config.mount_pose()

    def camera_pose(self) -> np.ndarray:
        """(4, 4) camera frame (OpenCV axes) -> world, now."""
        return self._mount() @ self._mount_pose

    def capture(self, rng: np.random.Generator) -> DepthReturns:
        """One depth image's returns from where the camera is now.

        With the config's ``depth_noise`` drawn by ``rng``.
        """
        hits = self.camera.capture(self.camera_pose())
        return hits if self.config.depth_noise is None else self.config.depth_noise.apply(hits, rng)

    def observe(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """One cloud of N points, as arrays keyed by name.

        They are ``xyz`` (N, 3) world frame, ``normal`` (N, 3) unit and facing the camera, ``segmentation`` (N,)
        int32 ids, ``movable_mask`` (N,) bool. Raises :class:`EmptyCloudError` when no pixel has a return within the
        depth range.
        """
        config = self.config
        hits = self.capture(rng)
        returned = hits.valid & (hits.segmentation != SEGMENTATION_IDS["ground"]) if config.drop_floor else hits.valid
        valid = np.flatnonzero(returned)
        if len(valid) == 0:
            raise EmptyCloudError(f"the depth camera sees nothing within [{config.near}, {config.far}] m"
                                  f"{' off the floor' if config.drop_floor else ''}; "
                                  f"check its mount ({config.mount_xyz}, tilt {config.tilt_deg} deg)")
        n = config.num_points
        if len(valid) > n:
            # n distinct returns, uniformly: the n smallest of uniform keys (cheaper than a permutation)
            chosen = valid[np.argpartition(rng.random(len(valid)), n)[:n]]
        else:
            chosen = np.concatenate([valid, rng.choice(valid, size=n - len(valid), replace=True)])
        cloud = hits.points(chosen)
        cloud["movable_mask"] = cloud["segmentation"] == SEGMENTATION_IDS["movable"]
        return cloud
