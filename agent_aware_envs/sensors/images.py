"""The robot's camera in ManiSkill's visual observation modes (``obs_mode="rgbd"``, ``"rgb+depth"``, ...).

ManiSkill's visual modes put each camera's images under ``sensor_data[name]`` and its matrices under
``sensor_param[name]``, beside the ``agent`` and ``extra`` state. Here there is one camera, the robot's depth
camera (:data:`~agent_aware_envs.sensors.pointcloud.MANISKILL_CAMERA`), rendered by either backend, so the images
are the same with a render device (SAPIEN renders depth and segmentation) and without (the collision geometry is
ray-cast). Its textures, in ManiSkill's formats, each (H, W, C) per sub-scene:

- ``depth`` (H, W, 1) int16: depth along the optical axis in whole millimetres, 0 where nothing returned;
- ``segmentation`` (H, W, 1) int16: the ids of :data:`~agent_aware_envs.sensors.SEGMENTATION_IDS` (ManiSkill's
  are per actor), 0 where nothing returned (the ground's id: the floor is the background here);
- ``position`` (H, W, 3) int16: the point in the camera's OpenGL frame (x right, y up, z backward), millimetres;
- ``rgb`` (H, W, 3) uint8: each body's segment colour shaded by a headlight
  (:func:`~agent_aware_envs.sensors.render.shade`). The paper's sensor is a depth camera and the procedural
  objects have no textures, so this picture, not a material render, is the same on every machine.

``sensor_data`` gives the untransformed textures as ManiSkill's ``minimal`` shader names them: ``Color`` (H, W, 4)
float32 in [0, 1] and ``PositionSegmentation`` (H, W, 4) int16. ManiSkill's ``normal`` and ``albedo`` textures are
not offered (:data:`REFUSED_TEXTURES` says why).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from agent_aware_envs.sensors.camera import SEGMENTATION_IDS, DepthCameraConfig, DepthReturns
from agent_aware_envs.sensors.render import shade

TEXTURES = ("rgb", "depth", "segmentation", "position")
"""The camera's textures; an image obs mode joins some with ``+`` (``"rgb+depth"``), in any order."""
NAMED_MODES = {"rgbd": ("rgb", "depth"), "sensor_data": ()}
"""Image obs modes with a name of their own (ManiSkill's): ``rgbd`` is ``rgb+depth``; ``sensor_data`` the raw
textures."""
STATE_PARTS = ("state", "state_dict")
"""Parts an image obs mode may add (``"rgb+state"``): the flat state vector, or its ``agent`` / ``extra`` dicts."""
REFUSED_TEXTURES = {
    "normal": "the camera's normals come with obs_mode='pointcloud', per point",
    "albedo": "the objects are untextured primitives: the camera has no material colour",
}
"""ManiSkill textures this suite's camera does not give, and why."""
RAW_TEXTURES = ("Color", "PositionSegmentation")
"""The raw textures of ``obs_mode="sensor_data"`` (ManiSkill's ``minimal`` shader's names)."""


def image_mode_textures(obs_mode: str) -> tuple[str, ...] | None:
    """The textures an image obs mode asks for, in :data:`TEXTURES` order (``()``: ``sensor_data``'s raw ones).

    None for a mode that is not an image mode (``state``, ``pointcloud``, ...). Raises ``ValueError`` naming a part
    that is no texture, and the valid textures for one this camera does not give.
    """
    parts = obs_mode.split("+")
    if obs_mode in NAMED_MODES:
        return NAMED_MODES[obs_mode]
    if not set(parts) & (set(TEXTURES) | set(REFUSED_TEXTURES)):
        return None
    textures = {part for part in parts if part in TEXTURES}
    for part in parts:
        if part in REFUSED_TEXTURES:
            raise ValueError(f"obs_mode {obs_mode!r}: the robot's camera has no {part!r} texture "
                             f"({REFUSED_TEXTURES[part]}); its textures: {list(TEXTURES)}")
        if part not in TEXTURES and part not in STATE_PARTS:
            raise ValueError(f"obs_mode {obs_mode!r}: unknown part {part!r}")
    return tuple(texture for texture in TEXTURES if texture in textures)


def camera_images(hits: DepthReturns, config: DepthCameraConfig, textures: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The images of one capture: each texture of ``textures`` (or, for ``()``, :data:`RAW_TEXTURES`) by name."""
    shape = (config.height, config.width)
    position = _camera_position_mm(hits, config)
    segmentation = np.where(hits.valid, hits.segmentation, SEGMENTATION_IDS["ground"]).astype(np.int16)
    if not textures:
        colour = np.concatenate([shade(hits, config).astype(np.float32) / 255.0,
                                 np.ones((*shape, 1), np.float32)], axis=-1)
        return dict(Color=colour, PositionSegmentation=np.concatenate(
            [position.reshape(*shape, 3), segmentation.reshape(*shape, 1)], axis=-1))
    images = dict(rgb=lambda: shade(hits, config), depth=lambda: -position[:, 2:].reshape(*shape, 1),
                  segmentation=lambda: segmentation.reshape(*shape, 1), position=lambda: position.reshape(*shape, 3))
    return {texture: images[texture]() for texture in textures}


def _camera_position_mm(hits: DepthReturns, config: DepthCameraConfig) -> np.ndarray:
    """(H * W, 3) int16: each pixel's return in the camera's OpenGL frame, whole millimetres; 0 where none."""
    K = config.intrinsic
    u, v = np.meshgrid(np.arange(config.width) + 0.5, np.arange(config.height) + 0.5)
    depth = np.where(hits.valid, hits.depth, 0.0).reshape(-1)
    opencv = np.stack([(u.reshape(-1) - K[0, 2]) / K[0, 0] * depth, (v.reshape(-1) - K[1, 2]) / K[1, 1] * depth,
                       depth], axis=1)
    return np.rint(opencv * np.array([1000.0, -1000.0, -1000.0])).astype(np.int16)


def image_spaces(config: DepthCameraConfig, textures: tuple[str, ...]) -> spaces.Dict:
    """The exact spaces of :func:`camera_images` (no batch dimension)."""
    h, w = config.height, config.width
    far_mm = int(np.ceil(config.far * 1000))
    int16 = np.iinfo(np.int16)
    if not textures:
        return spaces.Dict(Color=spaces.Box(0.0, 1.0, (h, w, 4), np.float32),
                           PositionSegmentation=spaces.Box(int16.min, int16.max, (h, w, 4), np.int16))
    every = dict(rgb=spaces.Box(0, 255, (h, w, 3), np.uint8), depth=spaces.Box(0, far_mm, (h, w, 1), np.int16),
                 segmentation=spaces.Box(0, max(SEGMENTATION_IDS.values()), (h, w, 1), np.int16),
                 position=spaces.Box(int16.min, int16.max, (h, w, 3), np.int16))
    return spaces.Dict({texture: every[texture] for texture in textures})
