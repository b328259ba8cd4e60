"""Sensors: the robot's depth camera, its point cloud (``obs_mode="pointcloud"``) and images (``"rgbd"``, ...)."""

from agent_aware_envs.sensors.camera import SEGMENTATION_IDS, DepthCameraConfig, DepthNoise, DepthReturns
from agent_aware_envs.sensors.images import STATE_PARTS, TEXTURES, camera_images, image_mode_textures, image_spaces
from agent_aware_envs.sensors.pointcloud import (
    CLOUD_KEYS,
    MANISKILL_CAMERA,
    POINTCLOUD_LAYOUTS,
    EmptyCloudError,
    PointCloudSensor,
    camera_parameter_spaces,
    camera_parameters,
    cloud_spaces,
    maniskill_cloud_spaces,
    maniskill_layout,
    task_bodies,
)
from agent_aware_envs.sensors.raycast import RaycastCamera, component_bodies, primitive_bodies, shape_mesh
from agent_aware_envs.sensors.sapien_camera import SapienDepthCamera

__all__ = ["CLOUD_KEYS", "MANISKILL_CAMERA", "POINTCLOUD_LAYOUTS", "SEGMENTATION_IDS", "STATE_PARTS", "TEXTURES",
           "DepthCameraConfig", "DepthNoise", "DepthReturns", "EmptyCloudError", "PointCloudSensor",
           "RaycastCamera", "SapienDepthCamera",
           "camera_images", "camera_parameter_spaces", "camera_parameters", "cloud_spaces", "component_bodies",
           "image_mode_textures", "image_spaces", "maniskill_cloud_spaces", "maniskill_layout", "primitive_bodies",
           "shape_mesh", "task_bodies"]
