"""Open/close tasks on one-DoF articulated objects, as ManiSkill3 ``BaseEnv`` subclasses."""

from __future__ import annotations

import dataclasses
import functools
import gc
import hashlib
import inspect
import logging
import math
import warnings
from pathlib import Path
from typing import Any

import mani_skill
import numpy as np
import sapien
import sapien.physx as physx
import torch
from gymnasium import spaces
from gymnasium.utils import seeding
from mani_skill.agents.base_agent import BaseAgent
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import common, sapien_utils
from mani_skill.utils.structs import Articulation
from mani_skill.utils.structs.pose import Pose
from mani_skill.utils.structs.types import DefaultMaterialsConfig, SceneConfig, SimConfig

from agent_aware_envs.objects.builder import CONTACT_MATERIAL, GROUND_PLANE_POSE, build_object
from agent_aware_envs.objects.convex import COACD_THRESHOLD
from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.objects.partnet import (
    ASSET_SOURCES,
    SPLIT_NAMES,
    AssetError,
    cached_object,
    find_model,
    models_of_split,
    read_category,
    scaled_object,
)
from agent_aware_envs.objects.physics import (
    DEFAULT_JOINT_PHYSICS,
    HOLD_BAND,
    JointPhysics,
    dragged_anchor,
    resolve_joint_physics,
)
from agent_aware_envs.objects.procedural import CATEGORIES, ObjectSpec, sample_object
from agent_aware_envs.protocols import get_protocol, moved_toward_target, per_degree
from agent_aware_envs.robots.agents import ARM_REST, ROBOTS
from agent_aware_envs.sensors import (
    CLOUD_KEYS,
    MANISKILL_CAMERA,
    POINTCLOUD_LAYOUTS,
    STATE_PARTS,
    TEXTURES,
    DepthCameraConfig,
    PointCloudSensor,
    RaycastCamera,
    SapienDepthCamera,
    camera_images,
    camera_parameter_spaces,
    camera_parameters,
    cloud_spaces,
    component_bodies,
    image_mode_textures,
    image_spaces,
    maniskill_cloud_spaces,
    maniskill_layout,
    task_bodies,
)
from agent_aware_envs.sensors.render import VIEW_CAMERA, VIEW_EYE, VIEW_TARGET, look_at, shade
from agent_aware_envs.tasks.cpu_shortcut import CpuShortcut
from agent_aware_envs.tasks.view import EnvTaskView

SIM_FREQ = 500
CONTROL_FREQ = 50
ROBOT_DISTANCE = (1.75, 3.0)
"""Paper: the robot starts this far (m) from the world origin, facing it."""
ROBOT_BEARING_DEG = 20.0
"""Paper: the robot's bearing arctan(y, x) is uniform in +-20 degrees."""
OBJECT_Y = (-0.3, 0.3)
MAX_ROBOT_SPEED = 50.0
MAX_OBJECT_SPEED = 50.0
CAMERA_BACKENDS = ("auto", "sapien", "raycast")
"""The robot camera's backends: ``auto`` renders with SAPIEN where a render device exists, else ray-casts."""


@functools.cache
def default_render_backend() -> str:
    """The ManiSkill ``render_backend`` for SAPIEN's default Vulkan device in this process.

    It is ``gpu`` for a CUDA one, ``cpu`` for another (Mesa's lavapipe, say, where ManiSkill's ``gpu`` would look
    for CUDA first and warn before falling back to it), or ``none`` where there is no device.
    """
    try:
        device = sapien.render.RenderSystem().device
    except RuntimeError:
        return "none"
    return "gpu" if device.is_cuda() else "cpu"


def render_device_available() -> bool:
    """Whether SAPIEN finds a Vulkan render device in this process."""
    return default_render_backend() != "none"


_KEPT_RENDER_SYSTEMS: list = []
"""The first env's render system, kept for the life of the process: SAPIEN's render context lives while a
render system does, and a new context compiles its shaders again (seconds on a CPU device) for the next env."""


def procedural_object(category: str, seed: int) -> ObjectSpec:
    """The procedural object of ``category`` that an episode reset with ``seed`` builds."""
    return sample_object(category, np.random.default_rng([seed, 0]))


def _split_like(vector: torch.Tensor, template: dict) -> dict:
    """``vector`` (N, D) cut into a nested dict shaped like ``template`` (leaves (N, d)), in flattening order."""
    out, start = {}, 0

    def fill(node: dict, into: dict) -> None:
        nonlocal start
        for key, value in node.items():
            if isinstance(value, dict):
                into[key] = {}
                fill(value, into[key])
            else:
                width = value.shape[-1] if value.ndim > 1 else 1
                into[key] = vector[:, start:start + width]
                start += width

    fill(template, out)
    return out


def _batched(value, device):
    """``value`` (an array, or dicts of them) as tensors with a leading num_envs dim of 1, on ``device``."""
    if isinstance(value, dict):
        return {key: _batched(entry, device) for key, entry in value.items()}
    return torch.from_numpy(np.ascontiguousarray(value))[None].to(device)


OBS_MODES = ("state", "state_dict", "none", "pointcloud", "sensor_data", "rgbd")
"""The obs modes by name; the image modes join :data:`~agent_aware_envs.sensors.TEXTURES` with ``+`` besides."""
MAX_IMAGE_DEPTH_M = np.iinfo(np.int16).max / 1000
"""The farthest depth an image mode's int16 millimetres hold (m)."""


def _image_textures(obs_mode: str) -> tuple[str, ...] | None:
    """The textures of an image obs mode, None for the other modes; ``ValueError`` naming the valid modes."""
    if obs_mode in ("state", "state_dict", "none", "pointcloud"):
        return None
    valid = (f"valid obs modes: {list(OBS_MODES)}, or the camera's textures {list(TEXTURES)} joined by '+' "
             f"(e.g. 'rgb+depth'), optionally with one of {list(STATE_PARTS)}")
    try:
        textures = image_mode_textures(obs_mode)
    except ValueError as error:
        raise ValueError(f"{error}; {valid}") from None
    if textures is None:
        raise ValueError(f"unknown obs_mode {obs_mode!r}; {valid}")
    return textures


def _flat_state(state: dict) -> torch.Tensor:
    """The state observation (``agent`` and ``extra`` dicts of (N, d) float tensors) as (N, D).

    The same vector as ManiSkill's ``flatten_state_dict`` in one concatenation.
    """
    return torch.cat([leaf for part in state.values() for leaf in part.values()], dim=-1)


MANISKILL_SOURCES = {
    "BaseEnv._step_action": "d4c4b61095cfaf36742ad010168f37d37291011611a6f1003bd8c41cfbd9cbb2",
    "BaseEnv._clear": "c200de69719ed3507ad42cbab8e028b3260759689c276e402f5914d628b8ef19",
    "BaseAgent.before_simulation_step": "b523d154e6c2e974a8d014953538cfbe0be566cb25f66ace52641361f508c246",
}
"""SHA-256 of the source of the ManiSkill methods (mani-skill 3.0.1) that this env's two CPU shortcuts stand in for or
lean on: ``_step_action``'s sub-step loop and ``_clear``'s deferred garbage collection. Where the installed ManiSkill's
differ, the shortcut is off and ManiSkill's own code runs (:func:`maniskill_unchanged`)."""


@functools.cache
def maniskill_unchanged(name: str) -> bool:
    """Whether ManiSkill's method ``name`` (a key of :data:`MANISKILL_SOURCES`) is the one the shortcuts lean on.

    Warns once where it is not.
    """
    owner, method = name.split(".")
    source = inspect.getsource(getattr({"BaseEnv": BaseEnv, "BaseAgent": BaseAgent}[owner], method))
    if hashlib.sha256(source.encode()).hexdigest() == MANISKILL_SOURCES[name]:
        return True
    warnings.warn(f"mani-skill {mani_skill.__version__}'s {name} is not the one this env's CPU shortcut was written "
                  "against (mani-skill 3.0.1): the shortcut is off and ManiSkill's own code runs", stacklevel=2)
    return False


FULL_COLLECTION_EVERY = 20
"""A CPU env's reset to a new scene runs Python's full garbage collection every this many resets in the process
(ManiSkill runs it at every one)."""
_clears_without_collection = 0


def _no_full_collection(generation: int = 2) -> int:
    """Stands in for ``gc.collect`` while a CPU scene is cleared (see ``ArticulatedObjectEnv._clear``)."""
    return 0


class ArticulatedObjectEnv(BaseEnv):
    """Move the movable part of a one-DoF articulated object from its start value to a target value.

    **Task Description:**
    A mobile manipulator with one cylindrical finger (``mobile_panda_finger``), or the
    bare finger (``floating_finger``), must move the movable part of a one-DoF
    articulated object (door or drawer) from its start value to a target value:
    larger for ``open`` tasks, smaller for ``close`` tasks.

    **Randomizations:**
    - a new procedural object variant of the task's category every reset
      (dimensions, handle type and placement, hinge side);
    - object centre x = 0, y ~ U(-0.3, 0.3) m, z from the category's range
      (U(0.75, 0.95) m for ovens; floor-standing objects stand on the floor);
    - robot at distance U(1.75, 3.0) m from the world origin, bearing U(-20, 20) deg,
      facing the origin; arm in its rest pose;
    - start and target joint values drawn by the ``protocol`` (sample / full / vatmart).

    **Success Conditions:**
    Depends on the protocol: ``sample``: the object moved >= 5 deg toward the target;
    ``full``: |o - o*| <= 5 deg; ``vatmart``: |o - o*| <= 15% of |start - target|.
    Prismatic joints use the same fraction of their range (5 deg of 90 deg = 1/18).
    The episode also ends (``fail``) when ``physics_ok`` turns false.
    """

    SUPPORTED_ROBOTS = list(ROBOTS)
    SUPPORTED_OBS_MODES = ["state", "state_dict", "none", "sensor_data", "any_textures", "pointcloud"]
    """ManiSkill's: ``any_textures`` stands for the image modes, textures of :data:`~agent_aware_envs.sensors.TEXTURES`
    joined by ``+`` (``rgbd`` is ``rgb+depth``; see :mod:`agent_aware_envs.sensors.images`)."""
    SUPPORTED_REWARD_MODES = ["normalized_dense", "dense", "sparse", "none"]
    CATEGORY: str = "oven"
    TASK: str = "open"

    def __init__(
        self,
        *args,
        protocol: str = "sample",
        asset_source: str = "procedural",
        asset_ids=None,
        asset_path=None,
        asset_joint: str | None = None,
        asset_front: str | None = None,
        asset_convex_threshold: float = COACD_THRESHOLD,
        joint_physics: str | JointPhysics | None = None,
        camera: DepthCameraConfig | None = None,
        camera_backend: str = "auto",
        pointcloud_layout: str = "suite",
        robot_uids: str = "mobile_panda_finger",
        obs_mode: str | None = None,
        control_mode: str | None = None,
        num_envs: int = 1,
        sim_backend: str = "auto",
        render_backend: str = "auto",
        reconfiguration_freq: int | None = None,
        cpu_shortcut: bool = True,
        **kwargs,
    ):
        self.protocol = get_protocol(protocol)
        self._cpu_shortcut = cpu_shortcut
        if self.CATEGORY not in CATEGORIES:
            raise ValueError(f"unknown object category {self.CATEGORY!r}; valid categories: {list(CATEGORIES)}")
        if robot_uids not in ROBOTS:
            raise ValueError(f"unknown robot {robot_uids!r}; valid robots: {list(ROBOTS)}")
        modes = ROBOTS[robot_uids].control_modes()
        if control_mode is not None and control_mode not in modes:
            raise ValueError(f"unknown control mode {control_mode!r} for {robot_uids}; valid control modes: {modes}")
        self._image_textures = None if obs_mode is None else _image_textures(obs_mode)
        self._asset_options = (asset_joint, asset_front, asset_convex_threshold)
        if joint_physics is not None:
            resolve_joint_physics(joint_physics, "revolute")  # a bad name fails here, naming the valid ones
        self._joint_physics = joint_physics
        self._models = self._asset_models(asset_source, asset_ids, asset_path)
        if (obs_mode == "pointcloud" or self._image_textures is not None) and num_envs > 1:
            raise ValueError(f"obs_mode={obs_mode!r} captures the robot's camera in one scene; use num_envs=1 and "
                             "worker processes for more")
        self.camera_config = DepthCameraConfig() if camera is None else camera
        if not isinstance(self.camera_config, DepthCameraConfig):
            raise TypeError(f"camera must be a DepthCameraConfig, got {type(camera).__name__}")
        if self._image_textures is not None and self.camera_config.far > MAX_IMAGE_DEPTH_M:
            raise ValueError(f"obs_mode={obs_mode!r} gives depth in int16 millimetres, up to {MAX_IMAGE_DEPTH_M} m; "
                             f"the camera's far is {self.camera_config.far} m")
        if camera_backend not in CAMERA_BACKENDS:
            raise ValueError(f"unknown camera_backend {camera_backend!r}; "
                             f"valid camera backends: {list(CAMERA_BACKENDS)}")
        self._camera_backend = camera_backend
        if pointcloud_layout not in POINTCLOUD_LAYOUTS:
            raise ValueError(f"unknown pointcloud_layout {pointcloud_layout!r}; valid: {list(POINTCLOUD_LAYOUTS)}")
        self._pointcloud_layout = pointcloud_layout
        self._sensor: PointCloudSensor | None = None
        self._view: RaycastCamera | None = None
        if num_envs > 1 and not torch.cuda.is_available():
            raise RuntimeError(
                f"num_envs={num_envs} needs ManiSkill's GPU backend (physx_cuda), but no CUDA device is available. "
                "Use num_envs=1 (CPU backend) and parallelize with worker processes, "
                "e.g. gymnasium.vector.AsyncVectorEnv."
            )
        if render_backend == "auto":
            render_backend = default_render_backend()
        if render_backend == "none" and camera_backend == "sapien":
            raise RuntimeError("camera_backend='sapien' needs a SAPIEN render device (Vulkan) and none was found; "
                               "camera_backend='raycast' (or 'auto') ray-casts the collision geometry instead")
        if render_backend == "none" and kwargs.get("render_mode") not in (None, "rgb_array", "sensors"):
            raise RuntimeError(
                f"render_mode={kwargs['render_mode']!r} needs a SAPIEN render device (Vulkan) and none was found; "
                "render_mode='rgb_array' and 'sensors' work without one (ray-cast images)"
            )
        if reconfiguration_freq is None:
            # one new object per episode; on the GPU backend the parallel scenes keep theirs
            reconfiguration_freq = 1 if num_envs == 1 else 0
        self._specs: list[ObjectSpec] = []
        super().__init__(
            *args, robot_uids=robot_uids, obs_mode=obs_mode, control_mode=control_mode, num_envs=num_envs,
            sim_backend=sim_backend, render_backend=render_backend,
            reconfiguration_freq=reconfiguration_freq, **kwargs,
        )

    def _asset_models(self, source: str, ids, path) -> list[str]:
        """The model sources of a ``partnet`` env (directories or URDFs); empty for procedural objects.

        Each is loaded once here so a bad one fails at ``gym.make``.
        """
        if source not in ASSET_SOURCES:
            raise ValueError(f"unknown asset_source {source!r}; valid asset sources: {list(ASSET_SOURCES)}")
        if path is not None:
            if ids is not None:
                raise ValueError("give asset_path= (one model) or asset_ids= (models found by id), not both")
            models = [str(Path(path))]
        elif source == "partnet":
            if not ids:
                raise ValueError("asset_source='partnet' needs asset_ids=[...] "
                                 "(ids under AAE_ASSET_DIR or MS_ASSET_DIR) "
                                 f"or a split name ({', '.join(SPLIT_NAMES)})")
            if isinstance(ids, str) and ids in SPLIT_NAMES:
                models = [str(p) for p in models_of_split(ids, self.CATEGORY)]
            else:
                models = [str(find_model(i)) for i in ([ids] if isinstance(ids, str | int) else ids)]
        elif ids is not None:
            raise ValueError(f"asset_ids= needs asset_source='partnet' (got asset_source={source!r})")
        else:
            return []
        for model in models:
            if Path(model).is_dir() and read_category(model) != self.CATEGORY:
                raise AssetError(f"{model}: a {read_category(model)} model; this task needs a {self.CATEGORY}")
            cached_object(model, self.CATEGORY, *self._asset_options)
        return models

    # ------------------------------------------------------------------ config

    @property
    def _default_sim_config(self):
        return SimConfig(
            sim_freq=SIM_FREQ,
            control_freq=CONTROL_FREQ,
            scene_config=SceneConfig(solver_position_iterations=15, solver_velocity_iterations=1),
            default_materials_config=DefaultMaterialsConfig(**CONTACT_MATERIAL),
        )

    @property
    def _default_human_render_camera_configs(self):
        if not self.scene.can_render():
            return []
        pose = sapien_utils.look_at(eye=list(VIEW_EYE), target=list(VIEW_TARGET))
        return CameraConfig("render_camera", pose=pose, width=VIEW_CAMERA.width, height=VIEW_CAMERA.height,
                            fov=math.radians(VIEW_CAMERA.fov_y_deg), near=VIEW_CAMERA.near, far=VIEW_CAMERA.far)

    @property
    def max_episode_steps(self) -> int:
        """Control steps in the protocol's time budget (reach + interact)."""
        return int(round(self.protocol.time_limit_s * self.control_freq))

    # ------------------------------------------------------------------ scene

    def _setup_scene(self):
        # without a render device, rgb_array images are ray-cast: ManiSkill's "does not support rendering"
        # does not apply
        level = mani_skill.logger.level
        if self.render_mode == "rgb_array":
            mani_skill.logger.setLevel(logging.ERROR)
        try:
            super()._setup_scene()
        finally:
            mani_skill.logger.setLevel(level)
        if self.scene.can_render() and not _KEPT_RENDER_SYSTEMS:
            _KEPT_RENDER_SYSTEMS.append(self.scene.sub_scenes[0].render_system)

    def _load_lighting(self, options: dict):
        if self.scene.can_render():
            super()._load_lighting(options)

    def _load_agent(self, options: dict):
        # the base joints place the robot; its root stays at the world origin
        super()._load_agent(options, sapien.Pose())

    def _load_scene(self, options: dict):
        self._build_ground()
        specs = []
        objects = []
        for env in range(self.num_envs):
            if self._models:
                rng = np.random.default_rng([int(self._episode_seed[env]), 0])
                model = self._models[int(rng.integers(len(self._models)))]
                spec = cached_object(model, self.CATEGORY, *self._asset_options)
                jitter = spec.params.get("scale_jitter")
                specs.append(spec if jitter is None else scaled_object(spec, float(rng.uniform(*jitter))))
            else:
                specs.append(procedural_object(self.CATEGORY, int(self._episode_seed[env])))
            specs[-1] = self._with_joint_physics(specs[-1])
            idxs = None if self.num_envs == 1 else [env]
            objects.append(build_object(self.scene, specs[-1], f"object-{env}", scene_idxs=idxs))
        self._specs = specs
        self._sensor = self._view = None  # a new scene: the cameras are rebuilt over its bodies on first use
        # per-sub-scene joint data, so evaluation and damping are batched (a GPU batch may mix joint types)
        tensor = functools.partial(torch.tensor, dtype=torch.float32, device=self.device)
        self._joint_lower = tensor([s.joint.limits[0] for s in specs])
        self._joint_upper = tensor([s.joint.limits[1] for s in specs])
        self._per_degree = tensor([per_degree(s.joint.type, s.joint.range) for s in specs])
        slack = 0.1 * (self._joint_upper - self._joint_lower)
        self._joint_bounds = (self._joint_lower - slack, self._joint_upper + slack)
        self._damping = tensor([[s.physics.damping] for s in specs])
        self._hold_band = tensor([[HOLD_BAND[s.joint.type]] for s in specs])
        if self.num_envs == 1:
            self.object = objects[0]
        else:
            self.object = Articulation.merge(objects, name="object")
        # one CPU env (ManiSkill's CPU backend has one): its hooks on NumPy scalars and PhysX's arrays
        self._shortcut = CpuShortcut(self) if self._cpu_shortcut and not self.scene.gpu_sim_enabled else None

    def _with_joint_physics(self, spec: ObjectSpec) -> ObjectSpec:
        """``spec`` under the env's ``joint_physics=``, recorded in its params.

        A loaded model keeps its own without one.
        """
        if self._joint_physics is None:
            name = "model" if self._models else DEFAULT_JOINT_PHYSICS
            physics = spec.physics
        else:
            name, physics = resolve_joint_physics(self._joint_physics, spec.joint.type)
        params = {**spec.params, "joint_physics": dict(name=name, **physics.as_json())}
        return dataclasses.replace(spec, physics=physics, params=params)

    def _build_ground(self):
        builder = self.scene.create_actor_builder()
        builder.initial_pose = sapien.Pose()
        plane_pose = GROUND_PLANE_POSE
        builder.add_plane_collision(plane_pose, material=physx.PhysxMaterial(**CONTACT_MATERIAL))
        if self.scene.can_render():
            builder.add_plane_visual(plane_pose, scale=[1.0, 20.0, 20.0],
                                     material=sapien.render.RenderMaterial(base_color=[0.9, 0.9, 0.88, 1.0]))
        self.ground = builder.build_static(name="ground")

    # ------------------------------------------------------------------ episode

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        n = len(env_idx)
        starts, targets, object_poses, robot_qpos = [], [], [], []
        if not hasattr(self, "_start_bases"):
            self._start_bases = np.tile(np.eye(4), (self.num_envs, 1, 1))  # (num_envs, 4, 4), one per sub-env
        for env in env_idx.tolist():
            spec = self._specs[env]
            rng = np.random.default_rng([int(self._episode_seed[env]), 1])
            z = rng.uniform(*spec.center_z_range)
            object_poses.append([0.0, rng.uniform(*OBJECT_Y), z])
            start, target = self.protocol.sample_task(rng, self.TASK, spec.joint.type, spec.joint.limits)
            starts.append(start)
            targets.append(target)
            distance = rng.uniform(*ROBOT_DISTANCE)
            bearing = math.radians(rng.uniform(-ROBOT_BEARING_DEG, ROBOT_BEARING_DEG))
            xy = [distance * math.cos(bearing), distance * math.sin(bearing)]
            self._start_bases[env] = np.eye(4)  # the mobile base's start frame: on the floor, facing the origin
            self._start_bases[env, :2, 3], yaw = xy, bearing + math.pi
            self._start_bases[env, :2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
            if self.robot_uids == "mobile_panda_finger":
                robot_qpos.append([*xy, bearing + math.pi, *ARM_REST])
            else:
                # the finger at the object's height, pointing at the origin (yaw, pitch, roll)
                robot_qpos.append([*xy, z, bearing + math.pi, 0.0, 0.0])
        device = self.device
        self.object.set_root_pose(Pose.create_from_pq(p=torch.tensor(object_poses, dtype=torch.float32)))
        self.object.set_qpos(torch.tensor(starts, dtype=torch.float32).reshape(n, 1))
        self.object.set_qvel(torch.zeros(n, 1))
        self._reset_anchors(env_idx, torch.tensor(starts, dtype=torch.float32).reshape(n, 1))
        self.agent.robot.set_qpos(torch.tensor(robot_qpos, dtype=torch.float32))
        self.agent.robot.set_qvel(torch.zeros(n, self.agent.robot.max_dof))
        if not hasattr(self, "start_qpos"):
            self.start_qpos = torch.zeros(self.num_envs, device=device)
            self.target_qpos = torch.zeros(self.num_envs, device=device)
        self.start_qpos[env_idx] = torch.tensor(starts, dtype=torch.float32, device=device)
        self.target_qpos[env_idx] = torch.tensor(targets, dtype=torch.float32, device=device)

    def _clear(self):
        # ManiSkill's _clear ends in a full gc.collect(), there to release GPU memory. With torch loaded that takes
        # about 170 ms, most of a CPU reset to a new object. The old scenes are freed by the cycle collector only,
        # so a CPU env still runs it, every FULL_COLLECTION_EVERY-th clear in the process.
        global _clears_without_collection
        _clears_without_collection += 1
        if self.backend.sim_backend == "physx_cuda" or _clears_without_collection >= FULL_COLLECTION_EVERY or \
                not maniskill_unchanged("BaseEnv._clear"):
            _clears_without_collection = 0
            super()._clear()
            return
        collect = gc.collect
        gc.collect = _no_full_collection
        try:
            super()._clear()
        finally:
            gc.collect = collect

    def _reset_anchors(self, env_idx: torch.Tensor, qpos: torch.Tensor) -> None:
        """Anchor the holding friction of the sub-scenes ``env_idx`` at their joint values ``qpos`` (n, 1)."""
        if self._shortcut is not None:
            self._shortcut.reset_anchor(qpos)
            return
        if not hasattr(self, "_anchor"):
            self._anchor = torch.zeros(self.num_envs, 1, device=self.device)
        self._anchor[env_idx] = qpos.to(self.device)

    def place_object(self, qpos: float) -> None:
        """Set every sub-scene's object joint to ``qpos`` (rad or m) at rest, its holding friction anchored there.

        ``object.set_qpos`` alone leaves the anchor where it was: the friction then pulls the part back by up to
        :data:`~agent_aware_envs.objects.physics.HOLD_BAND` before it lets go.
        """
        values = torch.full((self.num_envs, 1), float(qpos))
        self.object.set_qpos(values.to(self.device))
        self.object.set_qvel(torch.zeros(self.num_envs, 1, device=self.device))
        self._reset_anchors(torch.arange(self.num_envs), values)

    def _before_simulation_step(self):
        # the holding friction's anchor follows a slipping joint; viscous damping as a joint force
        if self._shortcut is not None:
            self._shortcut.before_simulation_step()
            return
        self._anchor = dragged_anchor(self._anchor, self.object.get_qpos(), self._hold_band)
        self.object.set_joint_drive_targets(self._anchor, joints=self.object.active_joints)
        if self.gpu_sim_enabled:
            self.scene.px.gpu_apply_articulation_target_position()
        self.object.set_qf(-self._damping * self.object.get_qvel())
        if self.gpu_sim_enabled:
            self.scene.px.gpu_apply_articulation_qf()

    # ------------------------------------------------------------------ model and evaluation

    def task_view(self) -> EnvTaskView:
        """What the controller and the agents get of this task (the first sub-env's) since the last reset.

        Its members are ``policies.task_view.TaskView``'s.
        """
        return EnvTaskView(self)

    @property
    def object_spec(self) -> ObjectSpec:
        """The procedural variant of the current episode (object frame; first sub-scene)."""
        return self._specs[0]

    @property
    def object_model(self) -> ObjectModel:
        """World-frame :class:`ObjectModel` of the current object (first sub-scene)."""
        pose = self.object.pose.raw_pose[0].cpu().numpy()
        matrix = sapien.Pose(pose[:3], pose[3:]).to_transformation_matrix()
        return ObjectModel.from_state(
            self._specs[0], matrix, float(self.object.get_qpos()[0, 0]), float(self.object.get_qvel()[0, 0])
        )

    @property
    def task_direction(self) -> float:
        """+1.0 for an ``open`` task, -1.0 for a ``close`` task."""
        return 1.0 if self.TASK == "open" else -1.0

    def evaluate(self) -> dict:
        """Success, fail (= not physics_ok), physics_ok, joint values, progress and moved_toward_target (num_envs,)."""
        if self._shortcut is not None:
            return self._shortcut.evaluate()
        robot_q, robot_qd = self.agent.robot.get_qpos(), self.agent.robot.get_qvel()
        qpos, qvel = self.object.get_qpos()[:, 0], self.object.get_qvel()[:, 0]
        values = self._evaluation(qpos, qvel, robot_q, robot_qd, self._joint_bounds, self._per_degree,
                                  self.start_qpos, self.target_qpos)
        return {key: value.clone() if key in ("start_qpos", "target_qpos") else value for key, value in values.items()}

    def _evaluation(self, qpos, qvel, robot_q, robot_qd, bounds, unit, start, target) -> dict:
        """:meth:`evaluate`'s formulas on torch tensors or NumPy arrays alike (operators and ``all`` only)."""
        lower, upper = bounds  # the limits widened by 10% of the range
        physics_ok = (
            (abs(robot_q) < math.inf).all(-1) & (abs(robot_qd) < MAX_ROBOT_SPEED).all(-1)
            & (abs(qvel) < MAX_OBJECT_SPEED) & (qpos > lower) & (qpos < upper)
        )  # NaN fails every comparison, so a non-finite state is never ok
        success = self.protocol.success(start, target, qpos, unit) & physics_ok
        return dict(
            success=success,
            fail=~physics_ok,
            physics_ok=physics_ok,
            object_qpos=qpos,
            start_qpos=start,
            target_qpos=target,
            progress=(qpos - start) / (target - start),
            moved_toward_target=moved_toward_target(start, target, qpos, unit),
        )

    # observations are copies: views of simulator or task buffers would change under the caller's feet
    # (one CPU env reads the PhysX arrays, which are copies already)
    def _get_obs_agent(self):
        if self._shortcut is not None:
            return self._shortcut.obs_agent()
        return dict(qpos=self.agent.robot.get_qpos().clone(), qvel=self.agent.robot.get_qvel().clone())

    def _get_obs_extra(self, info: dict):
        if self._shortcut is not None:
            return self._shortcut.obs_extra()
        n = self.num_envs
        return dict(
            object_qpos=self.object.get_qpos().reshape(n, 1).clone(),
            object_qvel=self.object.get_qvel().reshape(n, 1).clone(),
            target_qpos=self.target_qpos.reshape(n, 1).clone(),
            task_direction=torch.full((n, 1), self.task_direction, device=self.device),
        )

    # ------------------------------------------------------------------ point clouds

    @property
    def sensor(self) -> PointCloudSensor:
        """The robot's depth camera over the current scene, with the env's :attr:`camera_backend`.

        It is built on first use after each new scene.
        """
        if self._sensor is None:
            self._sensor = self.make_sensor(self.camera_backend)
        return self._sensor

    @property
    def camera_backend(self) -> str:
        """The robot camera's backend in use: ``sapien`` (rendered) or ``raycast`` (the collision geometry)."""
        if self._camera_backend == "auto":
            return "sapien" if self.scene.can_render() else "raycast"
        return self._camera_backend

    def make_sensor(self, backend: str) -> PointCloudSensor:
        """A new robot depth camera over the current scene with ``backend`` (``sapien`` or ``raycast``).

        It serves e.g. to compare the two on one scene; :attr:`sensor` is the env's own.
        """
        if backend not in ("sapien", "raycast"):
            raise ValueError(f"unknown camera backend {backend!r}; valid: ['sapien', 'raycast']")
        if backend == "sapien" and not self.scene.can_render():
            raise RuntimeError("the SAPIEN camera needs a scene that renders "
                               "(a render device, render_backend != 'none')")
        links = self.agent.robot.links_map
        component = links[self.camera_config.link]._objs[0] if self.camera_config.link in links else None

        def mount() -> np.ndarray:
            if component is None:
                # a robot without that link (the floating finger): the camera stands where a mobile base
                # would have started this episode (in sub-env 0, the scene it observes), so both robots' data see
                # the object alike
                return self._start_bases[0]
            return component.entity_pose.to_transformation_matrix()

        bodies = task_bodies(self)
        if backend == "raycast":
            camera = RaycastCamera(self.camera_config, component_bodies(bodies))
        else:
            camera = SapienDepthCamera(self.camera_config, self.scene.sub_scenes[0],
                                       {body.entity.per_scene_id: segment for body, segment in bodies})
        return PointCloudSensor(self.camera_config, camera, mount)

    def _observation_rng(self) -> np.random.Generator:
        """The camera's noise generator of this step, seeded by episode and step: the same seed, the same clouds."""
        return np.random.default_rng([int(self._episode_seed[0]), int(self.elapsed_steps[0]), 2])

    def _observe_cloud(self) -> dict:
        """The cloud's entries of the observation, each with a leading num_envs dim, in the env's layout."""
        sensor = self.sensor
        cloud = sensor.observe(self._observation_rng())
        if self._pointcloud_layout == "suite":
            return _batched({key: cloud[key] for key in CLOUD_KEYS}, self.device)
        return _batched(maniskill_layout(cloud, sensor.camera_pose(), sensor.config), self.device)

    def get_obs(self, info: dict | None = None, unflattened: bool = False):
        """The observation; the ``state``, ``state_dict`` and ``none`` modes are ManiSkill's.

        In ``pointcloud`` mode, layout ``suite``: ``state`` (the ``state`` mode's vector; with ``unflattened``, its
        ``agent`` / ``extra`` dicts) plus the cloud's ``xyz``, ``normal``, ``segmentation`` and ``movable_mask`` (see
        ``agent_aware_envs.sensors``), each with a leading num_envs dim. Layout ``maniskill``: ManiSkill's
        ``agent``, ``extra``, ``sensor_param`` and ``pointcloud`` dicts
        (:func:`~agent_aware_envs.sensors.maniskill_layout`). The image modes: ManiSkill's ``agent`` and ``extra`` (or
        ``state``), ``sensor_param`` and ``sensor_data`` dicts of the robot's camera
        (:mod:`agent_aware_envs.sensors.images`).
        """
        if self._image_textures is not None:
            obs = {**self._get_obs_state_dict(self.get_info() if info is None else info), **self._observe_images()}
        elif self._obs_mode == "pointcloud":
            obs = {**self._get_obs_state_dict(self.get_info() if info is None else info), **self._observe_cloud()}
        else:
            return super().get_obs(info, unflattened)
        return obs if unflattened else self._flatten_raw_obs(obs)

    def _observe_images(self) -> dict:
        """ManiSkill's ``sensor_param`` and ``sensor_data`` of the robot's camera, each with a leading num_envs dim.

        The images are :func:`~agent_aware_envs.sensors.camera_images` of one capture, its depth noise drawn as the
        clouds' is.
        """
        sensor = self.sensor
        images = camera_images(sensor.capture(self._observation_rng()), sensor.config, self._image_textures)
        parameters = camera_parameters(sensor.camera_pose(), sensor.config)
        return _batched(dict(sensor_param=parameters, sensor_data={MANISKILL_CAMERA: images}), self.device)

    def _flatten_raw_obs(self, obs: Any):
        if self._obs_mode == "state":
            return _flat_state(obs)
        if self._obs_mode != "pointcloud" or self._pointcloud_layout == "maniskill":
            return super()._flatten_raw_obs(obs)  # ManiSkill keeps a point-cloud observation's dicts
        state = dict(agent=obs.pop("agent"), extra=obs.pop("extra"))
        return {"state": _flat_state(state), **obs}

    @functools.cached_property
    def single_observation_space(self):
        """ManiSkill's observation space of one sub-scene.

        In ``pointcloud`` and image modes the camera's exact spaces replace the inferred ones, each for its key where
        the observation holds the key (a wrapper that changed the observation calls ManiSkill's ``update_obs_space``,
        and the keys it dropped stay out).
        """
        space = BaseEnv.single_observation_space.func(self)
        if self._obs_mode == "pointcloud" and self._pointcloud_layout == "suite":
            exact = cloud_spaces(self.camera_config.num_points)
        elif self._obs_mode == "pointcloud":
            exact = maniskill_cloud_spaces(self.camera_config.num_points)
        elif self._image_textures is not None:
            exact = dict(sensor_param=camera_parameter_spaces(), sensor_data=spaces.Dict(
                {MANISKILL_CAMERA: image_spaces(self.camera_config, self._image_textures)}))
        else:
            exact = {}
        for key, key_space in exact.items():
            if key in space.spaces:
                space[key] = key_space
        return space

    def compute_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        """Progress toward the target clamped to [0, 1], plus 1 on success (num_envs,)."""
        return self._dense_reward(info, 1.0)

    def compute_normalized_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        """The dense reward divided by its maximum, 2, so it lies in [0, 1] (num_envs,)."""
        return self._dense_reward(info, 2.0)

    def _dense_reward(self, info: dict, divisor: float) -> torch.Tensor:
        """(clamp(progress, 0, 1) + success) / divisor (num_envs,), float32 (the division by 1 is exact)."""
        if self._shortcut is not None:
            return self._shortcut.dense_reward(info, divisor)
        return (info["progress"].clamp(0.0, 1.0) + info["success"].float()) / divisor

    def robot_contacts_at(self, qpos, touching: float = 0.0,
                          exempt: tuple[str, ...] = ("finger",)) -> list[tuple[str, str, float]]:
        """Contacts of the robot set to ``qpos`` (n,) at rest, with the object as it is now; the state is kept.

        The robot is put at ``qpos`` with zero velocity, the simulator steps once to find contacts, and the
        state from before (:meth:`get_state_dict`) is restored. A contact counts where one of its points is
        nearer than ``touching`` (m; PhysX also reports pairs within its contact offset, which do not touch).
        Pairs with the ground, and those of a link in ``exempt`` (default: the finger and its mount, which must
        touch), are left out.

        Returns (robot link, other body, smallest separation (m)) for each robot-object and robot-robot pair,
        nearest first. One CPU env only. The restored state equals the one before to within PhysX's float
        rounding of the object's fixed root (1e-8 m).
        """
        if self.num_envs != 1 or self.gpu_sim_enabled:
            raise ValueError("robot_contacts_at needs one CPU env (num_envs=1, sim_backend='physx_cpu')")
        state = self.get_state_dict()
        robot = self.agent.robot
        # bodies by entity id: a loaded model's link names may repeat the robot's
        robot_links = {link._objs[0].entity.per_scene_id: link.name for link in robot.links}
        object_links = {link._objs[0].entity.per_scene_id: link.name for link in self.object.links}
        robot.set_qpos(torch.as_tensor(np.asarray(qpos, dtype=np.float32)).reshape(1, -1))
        robot.set_qvel(torch.zeros(1, robot.max_dof))
        try:
            self.scene.step()
            nearest: dict[tuple[str, str], float] = {}
            for contact in self.scene.get_contacts():
                a, b = (body.entity.per_scene_id for body in contact.bodies)
                if a not in robot_links:
                    a, b = b, a
                if a not in robot_links or not contact.points:
                    continue
                if b in object_links:
                    pair = (robot_links[a], object_links[b])
                elif b in robot_links:
                    pair = tuple(sorted((robot_links[a], robot_links[b])))
                else:  # the ground
                    continue
                if set(pair) & set(exempt):
                    continue
                separation = min(point.separation for point in contact.points)
                if separation < touching:
                    nearest[pair] = min(separation, nearest.get(pair, math.inf))
        finally:
            self.set_state_dict(state)
        return sorted(((a, b, d) for (a, b), d in nearest.items()), key=lambda contact: contact[2])

    # ------------------------------------------------------------------ state

    def get_state_dict(self) -> dict:
        """ManiSkill's simulator state (``articulations``; ``controller``, the low-level controller's) plus ``task``.

        ``task`` holds the episode's ``start_qpos`` and ``target_qpos``, which ``evaluate`` and the observation read,
        ``elapsed_steps``, which the time limit and the point cloud's sampling read, and ``hold_anchor``, where the
        joint's holding friction is anchored (each (num_envs, 1)).
        """
        state = super().get_state_dict()
        state["task"] = dict(start_qpos=self.start_qpos[:, None].clone(), target_qpos=self.target_qpos[:, None].clone(),
                             elapsed_steps=self._elapsed_steps[:, None].to(torch.float32), hold_anchor=self._anchors())
        return state

    def _anchors(self) -> torch.Tensor:
        """The holding friction's anchors (num_envs, 1), a copy."""
        if self._shortcut is not None:
            return self._shortcut.anchors()
        return self._anchor.clone()

    def set_state_dict(self, state: dict, env_idx: torch.Tensor | None = None):
        """Restore a :meth:`get_state_dict` (a state without ``task`` keeps the episode's start, target and step)."""
        task = state.get("task")
        if task is not None:
            rows = slice(None) if env_idx is None else env_idx
            for name, into in (("start_qpos", self.start_qpos), ("target_qpos", self.target_qpos),
                               ("elapsed_steps", self._elapsed_steps)):
                into[rows] = common.to_tensor(task[name], device=self.device).reshape(-1).to(into.dtype)
            rows = torch.arange(self.num_envs) if env_idx is None else env_idx
            self._reset_anchors(rows, common.to_tensor(task["hold_anchor"], device=self.device).reshape(-1, 1).cpu())
        super().set_state_dict({key: value for key, value in state.items() if key != "task"}, env_idx)

    def set_state(self, state, env_idx: torch.Tensor | None = None):
        """Restore a flat :meth:`get_state` vector (num_envs, D) or (D,).

        It is split in the order of :meth:`get_state_dict` (ManiSkill's own split assumes the scene has dynamic
        actors; this one has none).
        """
        vector = common.to_tensor(state, device=self.device)
        vector = vector[None] if vector.ndim == 1 else vector
        template = self.get_state_dict()
        size = common.flatten_state_dict(template, use_torch=True).shape[-1]
        if vector.shape[-1] != size:
            raise ValueError(f"a state vector of this task has {size} entries, got shape {tuple(vector.shape)}")
        self.set_state_dict(_split_like(vector, template), env_idx)

    # ------------------------------------------------------------------ gym API

    def reset(self, *, seed=None, options=None):
        """ManiSkill's reset; a given ``seed`` (its first entry, if a sequence) also seeds Gymnasium's ``np_random``."""
        if seed is not None:
            # ManiSkill never creates Gymnasium's np_random; Gymnasium's checker expects it seeded
            first = int(seed[0]) if np.iterable(seed) else int(seed)
            self._np_random, self._np_random_seed = seeding.np_random(first)
        return super().reset(seed=seed, options=options)

    def render(self):
        """``render_mode="rgb_array"``: a (num_envs, H, W, 3) uint8 image.

        It comes from SAPIEN's render camera where a render device exists, else it is ray-cast from the same
        viewpoint and shaded by segmentation (``agent_aware_envs.sensors.render``).
        """
        if self.scene.can_render() or self.render_mode != "rgb_array":
            return super().render()
        if self._view is None:
            self._view = RaycastCamera(VIEW_CAMERA, component_bodies(task_bodies(self)))
        image = shade(self._view.capture(look_at(VIEW_EYE, VIEW_TARGET)), VIEW_CAMERA)
        return torch.from_numpy(image)[None].to(self.device)

    def render_sensors(self):
        """``render_mode="sensors"``: the robot's depth camera's picture, a (1, H, W, 3) uint8 image.

        Its returns (either camera backend) shaded by segmentation as :meth:`render`'s ray-cast images are: this
        suite's camera is not one of ManiSkill's sensors, so ManiSkill's own tiling has nothing to show.
        """
        sensor = self.sensor
        image = shade(sensor.camera.capture(sensor.camera_pose()), sensor.config)
        return torch.from_numpy(image)[None].to(self.device)

    def step(self, action):
        """ManiSkill's step, after rejecting a malformed array ``action`` before anything is applied."""
        if action is not None and not isinstance(action, dict):
            action = self._validated_action(action)
        return super().step(action)

    def _step_action(self, action):
        """ManiSkill's; one CPU env's array action through its shortcut's tight sub-step loop."""
        if self._shortcut is None or not isinstance(action, np.ndarray) or self.agent is None or not (
                maniskill_unchanged("BaseEnv._step_action")
                and maniskill_unchanged("BaseAgent.before_simulation_step")):
            return super()._step_action(action)
        return self._shortcut.step_action(action)

    def _validated_action(self, action) -> np.ndarray:
        """Reject malformed actions before anything is applied, so the state stays unchanged."""
        if isinstance(action, torch.Tensor):
            action = action.detach().cpu().numpy()
        try:
            array = np.asarray(action, dtype=np.float32)
        except (TypeError, ValueError) as err:
            raise ValueError(f"action must be a numeric array, got {type(action).__name__}: {err}") from None
        shape = self.single_action_space.shape
        if array.shape != shape and array.shape != (self.num_envs, *shape):
            raise ValueError(f"action has shape {array.shape}; valid shapes: {[shape, (self.num_envs, *shape)]}")
        if not np.isfinite(array).all():
            bad = np.argwhere(~np.isfinite(array)).tolist()
            raise ValueError(f"action has non-finite entries at {bad}: {array.tolist()}")
        return array
