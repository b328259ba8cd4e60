"""The two model-based pose proposers of the controller issue: ``random`` and ``oracle``.

Both read the object model (the paper's random agent samples the observed point
cloud of the movable part; until point clouds exist the same surface comes from
the object model's geometry).
"""

from __future__ import annotations

import numpy as np
import torch

from agent_aware_envs.objects.geometry import Box, sample_surface
from agent_aware_envs.robots.urdf import FINGER_LENGTH, FINGER_MOUNT_THICKNESS
from baselines.registry import register_agent
from policies.dynamics import ObjectGeometry
from policies.geometry import PrimitiveSet, min_signed_distance
from policies.poses import InteractionPose, ProposalContext, frame_along
from policies.robot_model import finger_spheres

CONE_HALF_ANGLE = np.radians(45.0)
"""Paper: random orientations lie within a 45 degree cone around the surface normal."""
STANDOFF = 0.01
"""Reference finger tip this far (m) off the surface, so reaching ends just before contact."""
WRIST_BEHIND_TIP, WRIST_RADIUS = 0.14, 0.05
"""The oracle's stand-in for the wrist when it scores hook entries (m)."""


def _cone_direction(axis: np.ndarray, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """A unit vector uniformly distributed (by solid angle) within ``half_angle`` of ``axis``."""
    cos_theta = rng.uniform(np.cos(half_angle), 1.0)
    phi = rng.uniform(0, 2 * np.pi)
    frame = frame_along(axis)
    sin_theta = np.sqrt(1 - cos_theta**2)
    return frame @ np.array([sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta])


@register_agent("random")
class RandomProposer:
    """A point on the movable part, the finger within 45 deg of pointing straight into the surface."""

    def __init__(self, env=None, candidates: int = 1):
        self.candidates = candidates

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        model = context.object_model
        parts = model.movable_geometry + model.handle_geometry
        points, normals = sample_surface(parts, context.rng, 8 * self.candidates)
        # keep points on the outside of the part: faces where door and handle meet are not surface
        sets = [PrimitiveSet.from_primitives(parts, kind, torch.float64) for kind in ("box", "cylinder")]
        outside = min_signed_distance(sets, torch.tensor(points + 1e-3 * normals)).numpy() > 0
        points, normals = points[outside][: self.candidates], normals[outside][: self.candidates]
        poses = []
        for point, normal in zip(points, normals, strict=True):
            direction = _cone_direction(-normal, CONE_HALF_ANGLE, context.rng)
            poses.append(InteractionPose(point + normal * STANDOFF, frame_along(direction), score=0.0))
        return poses


@register_agent("oracle")
class OracleProposer:
    """Privileged: to open, hook the finger behind the handle; to close, push the part's outer face.

    Not in the paper: an upper bound that separates control from perception.
    """

    def __init__(self, env=None, push_fraction: float = 0.7):
        self.push_fraction = push_fraction

    def _hook_poses(self, model) -> list[InteractionPose]:
        """Finger tip at the hook point, entering tilted so the finger and wrist keep the most clearance.

        Candidates tilt the entry direction toward the face (the wrist then stays out
        in front) and sideways along the handle; they are ranked by the smallest
        distance between the object and the finger's spheres plus a wrist sphere.
        """
        geometry = ObjectGeometry(model, torch.float64)
        entry, normal = model.hook_direction, model.handle_normal
        side = np.cross(entry, normal)
        # the finger's own spheres (mount and rod, from the robot model) plus a wrist sphere 6 cm behind the tip,
        # as distances back from the tip along the finger
        finger_centres, finger_radii = finger_spheres()
        tip = FINGER_MOUNT_THICKNESS + FINGER_LENGTH
        along = np.append(tip - finger_centres[:, 2], WRIST_BEHIND_TIP)
        radii = np.append(finger_radii, WRIST_RADIUS)
        candidates = []
        for tilt in np.radians([0.0, 20.0, 35.0, 50.0, 65.0]):
            for lean in np.radians([-25.0, 0.0, 25.0]):
                direction = np.cos(tilt) * entry - np.sin(tilt) * normal
                direction = np.cos(lean) * direction + np.sin(lean) * side
                direction /= np.linalg.norm(direction)
                centres = model.hook_point[None] - along[:, None] * direction
                points = geometry.to_object_frame(torch.tensor(centres))
                value = torch.tensor(model.qpos, dtype=torch.float64)
                distance = torch.minimum(geometry.movable_distance(points, value), geometry.base_distance(points))
                clearance = float((distance - torch.tensor(radii)).min())
                candidates.append(InteractionPose(model.hook_point, frame_along(direction), score=clearance))
        return sorted(candidates, key=lambda pose: -pose.score)

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        model = context.object_model
        if context.task_direction > 0:
            return self._hook_poses(model)
        panel = model.movable_geometry[-1] if model.joint_type == "prismatic" else model.movable_geometry[0]
        # the outer face is the panel's local +x face (the front when closed)
        normal = panel.pose[:3, 0]
        extent = panel.half_size[0] if isinstance(panel, Box) else panel.half_length
        face = panel.pose[:3, 3] + normal * extent
        if model.joint_type == "revolute":
            # the face centre is half way out from the hinge; slide along the face, away from the
            # hinge, to push_fraction of the way out, where a push has more leverage
            on_axis = model.origin + ((face - model.origin) @ model.axis) * model.axis
            outward = face - on_axis
            outward -= (outward @ normal) * normal
            face = face + outward * (2 * self.push_fraction - 1)
        return [InteractionPose(face + normal * STANDOFF, frame_along(-normal), score=1.0)]
