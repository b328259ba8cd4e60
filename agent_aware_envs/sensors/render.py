"""Images without a render device: the ray-cast scene, shaded and coloured by segmentation.

``render_mode="rgb_array"`` on a machine with no Vulkan device draws the task from
a fixed viewpoint with :func:`shade`: each body's colour (:data:`SEGMENT_COLOURS`)
times a headlight Lambert term, over a sky-coloured background.
"""

from __future__ import annotations

import math

import numpy as np

from agent_aware_envs.sensors.camera import SEGMENTATION_IDS, DepthCameraConfig, DepthReturns

SEGMENT_COLOURS = {
    SEGMENTATION_IDS["ground"]: (200, 200, 192),
    SEGMENTATION_IDS["robot"]: (70, 90, 120),
    SEGMENTATION_IDS["object_base"]: (170, 160, 150),
    SEGMENTATION_IDS["movable"]: (230, 130, 40),
}
BACKGROUND = (235, 242, 250)
VIEW_EYE = (3.2, -2.2, 2.2)
VIEW_TARGET = (0.6, 0.0, 0.6)
VIEW_CAMERA = DepthCameraConfig(width=512, height=512, fov_x_deg=math.degrees(1.0), fov_y_deg=math.degrees(1.0),
                                near=0.01, far=20.0)
"""The viewpoint and camera of ``render()`` (the same as the SAPIEN render camera's)."""


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) camera frame (OpenCV axes: x right, y down, z forward) -> world, at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        raise ValueError(f"the view direction {forward} is parallel to up {up}")
    right /= np.linalg.norm(right)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([right, np.cross(forward, right), forward], axis=1)
    pose[:3, 3] = eye
    return pose


def segment_palette() -> np.ndarray:
    """(segments, 3) uint8: row i the colour of segmentation id i (:data:`SEGMENT_COLOURS`)."""
    palette = np.zeros((max(SEGMENT_COLOURS) + 1, 3), dtype=np.uint8)
    for segment, colour in SEGMENT_COLOURS.items():
        palette[segment] = colour
    return palette


def shade(hits: DepthReturns, config: DepthCameraConfig) -> np.ndarray:
    """An (H, W, 3) uint8 image of ray-cast returns.

    Each hit pixel is its segment colour x (0.35 + 0.65 cos) of the angle between surface and view ray; background
    where nothing was hit.
    """
    image = np.empty((config.height * config.width, 3), dtype=np.float32)
    image[:] = BACKGROUND
    pixels = np.flatnonzero(hits.valid)
    if len(pixels):
        points = hits.points(pixels)
        rays = hits.directions[pixels] / np.linalg.norm(hits.directions[pixels], axis=1, keepdims=True)
        light = 0.35 + 0.65 * np.abs((points["normal"] * rays).sum(-1))
        image[pixels] = segment_palette()[points["segmentation"]] * light[:, None]
    return image.clip(0, 255).astype(np.uint8).reshape(config.height, config.width, 3)
