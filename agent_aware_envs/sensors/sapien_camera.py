"""Depth images from a SAPIEN camera: the render-device backend of the robot's depth camera.

:class:`SapienDepthCamera` adds a SAPIEN ``RenderCameraComponent`` (``minimal``
shader: a depth buffer and a per-pixel entity id) to the task's scene, with the
:class:`~agent_aware_envs.sensors.DepthCameraConfig`'s intrinsics and depth range.
Each capture moves it to the camera pose, renders, and returns the same
:class:`~agent_aware_envs.sensors.camera.DepthReturns` as the ray caster: depth
from the (float) depth buffer, segmentation from SAPIEN's per-pixel entity ids
(mapped to :data:`~agent_aware_envs.sensors.SEGMENTATION_IDS`), and normals from
the depth image (the cross product of neighbouring points, taken on the side with
the smaller depth step, as an organised cloud from a real sensor gives them).
The camera sees the scene's visual shapes, which for procedural objects are the
collision primitives themselves.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import sapien

from agent_aware_envs.sensors.camera import DepthCameraConfig, DepthReturns

SHADER_DIR = Path(sapien.__file__).parent / "vulkan_shader"
"""SAPIEN's shader packs; a camera takes one by its full path."""

OPENCV_TO_SAPIEN = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
"""Columns: a SAPIEN camera's axes (x forward, y left, z up) in OpenCV camera axes (x right, y down, z forward)."""


class SapienDepthCamera:
    """A depth camera rendered by SAPIEN over a scene's visual shapes.

    Args:
        config: the camera (size, field of view, depth range).
        scene: the ``sapien.Scene`` to render (it must have a render system).
        segments: SAPIEN entity ``per_scene_id`` -> segmentation id, for every entity the camera may see;
            pixels of other entities (and of the background) are not valid returns.
        shader: the SAPIEN shader pack (``minimal`` renders positions and ids, and nothing it does not need).
    """

    def __init__(self, config: DepthCameraConfig, scene: sapien.Scene, segments: dict[int, int],
                 shader: str = "minimal"):
        self.config = config
        self.entity = sapien.Entity()
        self.entity.set_name("depth_camera")
        self.camera = sapien.render.RenderCameraComponent(config.width, config.height, str(SHADER_DIR / shader))
        K = config.intrinsic
        self.camera.set_perspective_parameters(config.near, config.far, K[0, 0], K[1, 1], K[0, 2], K[1, 2], 0.0)
        self.entity.add_component(self.camera)
        scene.add_entity(self.entity)
        self.scene = scene
        self._segment = np.full(max(segments, default=0) + 1, -1, dtype=np.int32)  # entity id 0: the background
        for entity_id, segment in segments.items():
            self._segment[entity_id] = segment
        # camera-frame rays through the pixel centres (unit depth), as the picture's positions lie on them
        u, v = np.meshgrid(np.arange(config.width) + 0.5, np.arange(config.height) + 0.5)
        self._rays_x = ((u - K[0, 2]) / K[0, 0]).reshape(-1, 1).astype(np.float32)
        self._rays_y = ((v - K[1, 2]) / K[1, 1]).reshape(-1, 1).astype(np.float32)

    def capture(self, camera_pose: np.ndarray) -> DepthReturns:
        """Render from camera pose (4, 4) (camera frame, OpenCV axes -> world)."""
        config = self.config
        pose = np.asarray(camera_pose, dtype=np.float64)
        mount = pose.copy()
        mount[:3, :3] = pose[:3, :3] @ OPENCV_TO_SAPIEN
        self.entity.set_pose(sapien.Pose(mount.astype(np.float32)))
        self.scene.update_render()
        self.camera.take_picture()
        # the depth buffer, in [0, 1] from near to far, is float (the shader's positions are whole millimetres)
        buffer = self.camera.get_picture("GbufferDepth").reshape(-1)
        near, far = config.near, config.far
        depth = np.float32(near * far) / (np.float32(far) - buffer * np.float32(far - near))
        ids = self.camera.get_picture("PositionSegmentation")[..., 3].reshape(-1)  # the entity's per-scene id
        # the picture format may be integer or float; a float one holds the id's bits
        entity = ids if np.issubdtype(ids.dtype, np.integer) else ids.view(np.int32)
        known = (entity > 0) & (entity < len(self._segment))
        segmentation = self._segment[np.where(known, entity, 0)]
        valid = (segmentation >= 0) & (buffer < 1.0) & (depth >= near) & (depth <= far)
        # world rays R (x, y, 1): elementwise, as a BLAS product is several times slower on a busy machine
        rotation = pose[:3, :3].astype(np.float32)
        directions = self._rays_x * rotation[:, 0] + self._rays_y * rotation[:, 1] + rotation[:, 2]
        return DepthReturns(pose[:3, 3].astype(np.float32), directions, np.where(valid, depth, np.inf),
                            valid, segmentation, config.width)
