"""Two pose proposers without a learned model: ``random`` (the paper's) and ``oracle`` (privileged).

``random`` draws a point of the observed movable part and a finger direction near
its surface normal; the pose module's data collection draws its poses with it.
``oracle`` reads the object model and hooks the handle or pushes the part.
"""

from __future__ import annotations

import itertools

import numpy as np
import torch

from agent_aware_envs.objects.geometry import Box
from agent_aware_envs.robots.urdf import FINGER_LENGTH, FINGER_MOUNT_THICKNESS
from baselines.registry import register_agent
from policies.dynamics import KinematicDynamics, ObjectGeometry
from policies.ik_prior import ResolvedRatePrior
from policies.poses import InteractionPose, NoPoseError, ProposalContext, frame_along
from policies.robot_model import RobotModel, finger_spheres

CONE_HALF_ANGLE = np.radians(45.0)
"""Paper: random orientations lie within a 45 degree cone around the surface normal."""
STANDOFF = 0.01
"""Reference finger tip this far (m) off the surface, so reaching ends just before contact."""
WRIST_BEHIND_TIP, WRIST_RADIUS = 0.14, 0.05
"""The oracle's stand-in for the wrist when it scores hook entries (m)."""
AJAR = np.radians(15.0)
"""A door open this far (rad) leaves room for the finger behind it."""
APPROACH_DISTANCE = 0.08
"""The oracle checks a pose as the controller reaches it: via a point this far (m) back along the finger."""


def cone_direction(axis: np.ndarray, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """A unit vector uniformly distributed (by solid angle) within ``half_angle`` of ``axis``."""
    cos_theta = rng.uniform(np.cos(half_angle), 1.0)
    phi = rng.uniform(0, 2 * np.pi)
    frame = frame_along(axis)
    sin_theta = np.sqrt(1 - cos_theta**2)
    return frame @ np.array([sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta])


@register_agent("random", version="2")
class RandomProposer:
    """The paper's random agent: a point of the observed movable part, drawn uniformly from the cloud.

    The finger is within 45 deg of pointing straight into the surface there.

    Version 1 drew the point on the object model's surface instead of the observed cloud.

    Args:
        candidates: poses per proposal, each drawn the same way.
    """

    def __init__(self, candidates: int = 1):
        self.candidates = candidates

    @staticmethod
    def draw(cloud: dict[str, np.ndarray], movable_mask: np.ndarray,
             rng: np.random.Generator) -> tuple[int, InteractionPose]:
        """One random pose on ``cloud`` (``xyz`` (N, 3), ``normal`` (N, 3)) among the points of ``movable_mask`` (N,).

        Returns the drawn point's index and the pose, the tip one finger radius off the surface.
        """
        index = int(rng.choice(np.flatnonzero(movable_mask)))
        normal = cloud["normal"][index]
        direction = cone_direction(-normal.astype(float), CONE_HALF_ANGLE, rng)
        return index, InteractionPose(cloud["xyz"][index] + normal * STANDOFF, frame_along(direction), score=0.0)

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """``candidates`` random poses on the cloud the camera observes now."""
        cloud = context.observe_cloud()
        if not np.any(cloud["movable_mask"]):
            raise NoPoseError("the cloud shows none of the movable part")
        return [self.draw(cloud, cloud["movable_mask"], context.rng)[1] for _ in range(self.candidates)]


@register_agent("oracle")
class OracleProposer:
    """Privileged: to open, hook the finger behind the handle; to close, push the part's outer face.

    Not in the paper: an upper bound that separates control from perception.
    """

    def __init__(self, push_fraction: float = 0.7):
        self.push_fraction = push_fraction

    @staticmethod
    def rank_by_reach(candidates: list[InteractionPose], model, robot: RobotModel,
                      q: np.ndarray) -> list[InteractionPose]:
        """Candidates re-scored by a resolved-rate reach on the ``robot`` model, best first.

        Each is reached from ``q`` (n,) via its approach point and then slid in along
        the finger; the score is the smallest robot-object clearance over the slide,
        or minus one minus the remaining error where the pose is not reached (or only
        beyond the joint limits).
        """
        prior = ResolvedRatePrior(robot)
        dynamics = KinematicDynamics(robot, model)
        poses = torch.tensor(np.array([c.matrix for c in candidates]), dtype=robot.dtype)
        approach = poses.clone()
        approach[:, :3, 3] -= poses[:, :3, 2] * APPROACH_DISTANCE
        start = torch.as_tensor(q, dtype=robot.dtype)
        to_approach = prior.solve(start, approach, duration_s=4.0)
        slide = prior.solve(to_approach[:, -1], poses, duration_s=2.0)
        clearance = dynamics.clearance(slide, torch.full(slide.shape[:2], float(model.qpos))).min(-1).values
        end = robot.ee_pose(robot.chain.frames(slide[:, -1]))
        error = (end[:, :3, 3] - poses[:, :3, 3]).norm(dim=-1)
        aligned = (end[:, :3, 2] * poses[:, :3, 2]).sum(-1) > np.cos(np.radians(20.0))
        within = ((slide >= robot.joint_lower) & (slide <= robot.joint_upper)).all(-1).all(-1)
        valid = (error < 0.01) & aligned & within
        score = torch.where(valid, clearance, -1.0 - error).tolist()
        ranked = [InteractionPose(c.point, c.rotation, score=v) for c, v in zip(candidates, score, strict=True)]
        return sorted(ranked, key=lambda pose: -pose.score)

    def _hook_poses(self, model) -> list[InteractionPose]:
        """Finger tip at the hook point, entering tilted so the finger and wrist keep the most clearance.

        Candidates enter along the hook direction or against it (a bar's gap is open on
        both sides; where it is not, the finger collides and the candidate ranks low),
        tilt toward the face (the wrist then stays out in front) and sideways along the
        handle; they are ranked by the smallest distance between the object and the
        finger's spheres plus a wrist sphere.
        """
        geometry = ObjectGeometry(model, torch.float64)
        normal = model.handle_normal
        # the finger's own spheres (mount and rod, from the robot model) plus a wrist sphere 6 cm behind the tip,
        # as distances back from the tip along the finger
        finger_centres, finger_radii = finger_spheres()
        tip = FINGER_MOUNT_THICKNESS + FINGER_LENGTH
        along = np.append(tip - finger_centres[:, 2], WRIST_BEHIND_TIP)
        radii = np.append(finger_radii, WRIST_RADIUS)
        candidates = []
        for entry, tilt, lean in itertools.product((model.hook_direction, -model.hook_direction),
                                                   np.radians([0.0, 20.0, 35.0, 50.0, 65.0]),
                                                   np.radians([-25.0, 0.0, 25.0])):
            side = np.cross(entry, normal)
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

    def _push_poses(self, model, face: int) -> list[InteractionPose]:
        """Finger tip just off one face of the part, pushing into it, at a few points and tilts.

        ``face`` +1 is the part's outer face (the front when closed; pushing it closes),
        -1 its inner face (pushing it from inside opens an ajar door). For a door the
        points lie around ``push_fraction`` of the way out from the hinge, where a push
        has leverage; the finger tilts up to 50 degrees from the face normal (the hand
        can then stay clear of the part's edge).
        """
        panel = model.movable_geometry[-1] if model.joint_type == "prismatic" else model.movable_geometry[0]
        # the outer face is the panel's local +x face
        normal = face * panel.pose[:3, 0]
        extent = panel.half_size[0] if isinstance(panel, Box) else panel.half_length
        centre = panel.pose[:3, 3] + normal * extent
        outward = np.zeros(3)
        if model.joint_type == "revolute":
            on_axis = model.origin + ((centre - model.origin) @ model.axis) * model.axis
            outward = centre - on_axis
            outward -= (outward @ normal) * normal
        tangents = [panel.pose[:3, 1], -panel.pose[:3, 1], panel.pose[:3, 2], -panel.pose[:3, 2]]
        candidates = []
        for fraction in (self.push_fraction - 0.1, self.push_fraction, self.push_fraction + 0.2):
            # the face centre is half way out from the hinge
            point = centre + outward * (2 * fraction - 1) + normal * STANDOFF
            candidates.append(InteractionPose(point, frame_along(-normal), score=0.0))
            for tilt in np.radians([25.0, 50.0]):
                for tangent in tangents:
                    direction = -np.cos(tilt) * normal + np.sin(tilt) * tangent
                    candidates.append(InteractionPose(point, frame_along(direction), score=0.0))
        return candidates

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """Hook and push candidates from the object model; with the context's robot, ranked by reach."""
        model = context.object_model
        # a finger hooked behind the handle can pull the part either way, so closing tries it too
        candidates = self._hook_poses(model)
        if context.task_direction < 0:
            candidates = self._push_poses(model, +1) + candidates
        elif model.joint_type == "revolute" and model.qpos - model.limits[0] >= AJAR:
            # a hook slips off a handle swinging toward the robot: an ajar door is pushed open from inside
            candidates = self._push_poses(model, -1) + candidates
        if context.robot is not None and context.robot_q is not None:
            # the oracle checks its candidates the way the controller will reach them
            candidates = self.rank_by_reach(candidates, model, context.robot, context.robot_q)
        # a re-query follows a failure: poses like the ones tried go to the back, the least tried first
        return sorted(candidates, key=lambda pose: times_tried(pose, context.tried))


def times_tried(pose: InteractionPose, tried) -> int:
    """How many of ``tried`` lie within 2 cm and 10 degrees of ``pose``."""
    return sum(np.linalg.norm(pose.point - other.point) < 0.02
               and pose.direction @ other.direction > np.cos(np.radians(10.0))
               for other in tried)
