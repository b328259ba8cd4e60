"""Sensors: the robot's depth camera and the point-cloud observation (``obs_mode="pointcloud"``)."""

from agent_aware_envs.sensors.camera import SEGMENTATION_IDS, DepthCameraConfig, DepthNoise, DepthReturns
from agent_aware_envs.sensors.pointcloud import (
    CLOUD_KEYS,
    POINTCLOUD_LAYOUTS,
    EmptyCloudError,
    PointCloudSensor,
    cloud_spaces,
    maniskill_cloud_spaces,
    maniskill_layout,
    task_bodies,
)
from agent_aware_envs.sensors.raycast import RaycastCamera, component_bodies, primitive_bodies, shape_mesh
from agent_aware_envs.sensors.sapien_camera import SapienDepthCamera

__all__ = ["CLOUD_KEYS", "POINTCLOUD_LAYOUTS", "SEGMENTATION_IDS", "DepthCameraConfig", "DepthNoise", "DepthReturns", "EmptyCloudError", "PointCloudSensor", "RaycastCamera", "SapienDepthCamera",
           "cloud_spaces", "component_bodies", "maniskill_cloud_spaces", "maniskill_layout", "primitive_bodies", "shape_mesh", "task_bodies"]
