"""The controller's robot model: kinematic chain, input integration, and links as spheres.

Built from the robot's URDF (the file the simulator loads) and its agent class,
never from simulator state. Collision geometry is approximated by spheres fitted
to each link's collision shapes (k-means on surface samples, each radius covering
its cluster), for the collision cost's sphere-vs-object distance.
"""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import torch
import trimesh
from scipy.cluster.vq import kmeans2

from agent_aware_envs.objects.geometry import rpy_matrix
from agent_aware_envs.robots import RobotDescription
from agent_aware_envs.robots.urdf import FINGER_LENGTH, FINGER_MOUNT_RADIUS, FINGER_MOUNT_THICKNESS, FINGER_RADIUS
from policies import native
from policies.kinematics import KinematicChain, link_pose, link_rotation_and_position

SPHERE_SPACING = 0.045
"""Roughly one sphere per this many metres of a link's largest extent."""
MAX_SPHERES_PER_LINK = 12


def _collision_points(collision: ET.Element, rng: np.random.Generator, count: int = 400) -> np.ndarray:
    """Surface samples (count, 3) of one URDF <collision>, in its link frame."""
    geometry = collision.find("geometry")[0]
    if geometry.tag == "mesh":
        mesh = trimesh.load(geometry.get("filename"), force="mesh")
    elif geometry.tag == "box":
        mesh = trimesh.creation.box(extents=[float(v) for v in geometry.get("size").split()])
    elif geometry.tag == "cylinder":
        mesh = trimesh.creation.cylinder(radius=float(geometry.get("radius")), height=float(geometry.get("length")))
    else:
        raise ValueError(f"unsupported collision geometry <{geometry.tag}>")
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=int(rng.integers(2**31)))
    points = np.concatenate([np.asarray(points), np.asarray(mesh.convex_hull.vertices)])
    origin = collision.find("origin")
    if origin is not None:
        matrix = rpy_matrix(*[float(v) for v in origin.get("rpy", "0 0 0").split()])
        points = points @ matrix.T + np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    return points


def fit_spheres(points: np.ndarray, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``count`` spheres (centres (S, 3), radii (S,)) that together cover ``points``."""
    if count == 1:
        centre = (points.min(0) + points.max(0)) / 2
        return centre[None], np.array([np.linalg.norm(points - centre, axis=1).max()])
    centres, labels = kmeans2(points, count, seed=seed, minit="++")
    keep = [k for k in range(count) if np.any(labels == k)]
    radii = np.array([np.linalg.norm(points[labels == k] - centres[k], axis=1).max() for k in keep])
    return centres[keep], radii


def finger_spheres() -> tuple[np.ndarray, np.ndarray]:
    """The finger exactly: its mount disk as one sphere, the 8 mm cylinder as a row of 8 mm spheres.

    Clustering would merge them into one loose sphere several times the finger's
    width, and the finger has to come within millimetres of handles.
    """
    mount = (np.array([[0.0, 0.0, FINGER_MOUNT_THICKNESS / 2]]), np.array([FINGER_MOUNT_RADIUS]))
    along = np.linspace(FINGER_MOUNT_THICKNESS + FINGER_RADIUS, FINGER_MOUNT_THICKNESS + FINGER_LENGTH - FINGER_RADIUS,
                        int(np.ceil(FINGER_LENGTH / FINGER_RADIUS / 2)) + 1)
    rod = (np.stack([np.zeros_like(along), np.zeros_like(along), along], -1), np.full(along.shape, FINGER_RADIUS))
    return np.concatenate([mount[0], rod[0]]), np.concatenate([mount[1], rod[1]])


def link_points(frames, link: int, local: torch.Tensor, rotation: torch.Tensor | None = None,
                offset: torch.Tensor | None = None) -> torch.Tensor:
    """Positions (..., P, 3) of points ``local`` (P, 3) fixed in link ``link``, from chain frames.

    They are in the world frame, or in the frame x' = rotation x + offset if given (rotation (3, 3) or (..., 3, 3),
    offset (3,) or (..., 3), per batch entry).
    """
    matrix, position = link_rotation_and_position(frames, link)
    if rotation is not None:
        # move the link frame first: the per-point work stays one product
        matrix, position = rotation @ matrix, torch.einsum("...ij,...j->...i", rotation, position) + offset
    return position[..., None, :] + torch.einsum("...ij,pj->...pi", matrix, local)


@functools.lru_cache(maxsize=8)
def _fitted_spheres(urdf_path: str, modified_ns: int, link_names: tuple[str, ...]):
    """The collision spheres of the URDF's links (chain order): link indices [S], centres (S, 3) and radii (S,).

    Kept per file and modification time: a collection builds one model per episode, and the fit costs tens of ms.
    """
    rng = np.random.default_rng(0)
    links = {element.get("name"): element for element in ET.parse(urdf_path).getroot().iter("link")}
    index, centres, radii = [], [], []
    for i, name in enumerate(link_names):
        collisions = links[name].findall("collision") if name in links else []
        if not collisions:
            continue
        if name == "finger":
            c, r = finger_spheres()
        else:
            points = np.concatenate([_collision_points(c, rng) for c in collisions])
            extent = float(np.ptp(points, axis=0).max())
            count = int(np.clip(round(extent / SPHERE_SPACING), 1, MAX_SPHERES_PER_LINK))
            c, r = fit_spheres(points, count, seed=i)
        index += [i] * len(r)
        centres.append(c)
        radii.append(r)
    return index, np.concatenate(centres), np.concatenate(radii)


@dataclass
class Spheres:
    """Robot collision spheres.

    Attributes:
        link_index: (S,) index of each sphere's link in ``KinematicChain.link_names``.
        centres: (S, 3) centres in their link frames.
        radii: (S,) radii (m).
    """

    link_index: torch.Tensor
    centres: torch.Tensor
    radii: torch.Tensor


class RobotModel:
    """Kinematics, input integration and sphere geometry of one robot.

    Args:
        urdf_path: the robot's URDF.
        joint_names: the controlled joints, in action order (must match the chain's).
        velocity_lower, velocity_upper: (n,) input bounds.
        base_frame_joints: names of (x, y, yaw) joints whose inputs are base-frame velocities, or None.
        shoulder_link: link whose origin is the arm's reach centre, or None (no arm).
        ee_link: the end-effector link.
        acceleration_limit: (n,) limits (input units per second) with which the low-level
            controller lets the velocity follow the inputs, or None for instantaneous velocity.
        rest: (n,) rest posture, or None.
        posture_joints: names of the joints that a posture term pulls toward ``rest`` (the arm's).
        dtype: tensor dtype.
        use_native: integrate and evaluate the chain in the native kernels (``policies.native``) where they build;
            False: always the torch code.
    """

    def __init__(self, urdf_path: str, joint_names, velocity_lower, velocity_upper, base_frame_joints=None,
                 shoulder_link: str | None = None, ee_link: str = "finger_tip", acceleration_limit=None,
                 rest=None, posture_joints=(), dtype=torch.float32, use_native: bool = True):
        self.urdf_path = urdf_path
        self.chain = KinematicChain(urdf_path, ee_link, dtype=dtype, use_native=use_native)
        self._native = native.library() if use_native else None
        if list(joint_names) != self.chain.active_joint_names:
            raise ValueError(f"joint order {list(joint_names)} differs from the URDF chain "
                             f"{self.chain.active_joint_names}")
        self.dtype = dtype
        self.n = self.chain.n
        self.velocity_lower = torch.as_tensor(np.asarray(velocity_lower), dtype=dtype)
        self.velocity_upper = torch.as_tensor(np.asarray(velocity_upper), dtype=dtype)
        self.acceleration_limit = None if acceleration_limit is None else torch.as_tensor(
            np.broadcast_to(np.asarray(acceleration_limit, dtype=float), self.n).copy(), dtype=dtype)
        self.joint_lower = torch.as_tensor(self.chain.lower, dtype=dtype)
        self.joint_upper = torch.as_tensor(self.chain.upper, dtype=dtype)
        self.base_index = None if base_frame_joints is None else [joint_names.index(n) for n in base_frame_joints]
        if self.base_index is not None and self.base_index != list(range(self.base_index[0], self.base_index[0] + 3)):
            raise ValueError(f"base joints {list(base_frame_joints)} must be consecutive inputs x, y, yaw")
        self.ee_index = self.chain.link_index(ee_link)
        self.shoulder_index = None if shoulder_link is None else self.chain.link_index(shoulder_link)
        self.spheres = self._fit_spheres(urdf_path)
        self.rest = None if rest is None else torch.as_tensor(np.asarray(rest), dtype=dtype)
        self.posture_mask = torch.tensor([name in posture_joints for name in joint_names], dtype=dtype)

    @classmethod
    def from_description(cls, robot: RobotDescription, dtype=torch.float32, use_native: bool = True) -> RobotModel:
        """The model of a robot as its agent describes it (``agent.description``, a task view's ``robot``)."""
        return cls(
            robot.urdf_path, list(robot.joint_names), robot.velocity_lower, robot.velocity_upper,
            base_frame_joints=None if robot.base_frame_joints is None else list(robot.base_frame_joints),
            shoulder_link=robot.shoulder_link, acceleration_limit=robot.acceleration_limit, rest=robot.rest,
            posture_joints=robot.posture_joints, dtype=dtype, use_native=use_native,
        )

    @classmethod
    def from_agent(cls, agent, dtype=torch.float32, use_native: bool = True) -> RobotModel:
        """The model of a ``mobile_panda_finger`` / ``floating_finger`` agent of a task env."""
        return cls.from_description(agent.description, dtype, use_native)

    def _fit_spheres(self, urdf_path: str) -> Spheres:
        index, centres, radii = _fitted_spheres(urdf_path, os.stat(urdf_path).st_mtime_ns, tuple(self.chain.link_names))
        spheres = Spheres(torch.tensor(index), torch.tensor(centres, dtype=self.dtype),
                          torch.tensor(radii, dtype=self.dtype))
        # per link with spheres, in chain order: (link index, centres (P, 3), radii (P,)); the spheres are stored
        # grouped so, so per-link results concatenate in sphere order
        self.sphere_groups = [(link, spheres.centres[spheres.link_index == link],
                               spheres.radii[spheres.link_index == link])
                              for link in sorted(set(index))]
        return spheres

    def integrate(self, q0: torch.Tensor, inputs: torch.Tensor, step_s: float,
                  velocity0: torch.Tensor | None = None) -> torch.Tensor:
        """Joint trajectories (K, T, n) from q0 (n,) under velocity inputs (K, T, n), step ``step_s``.

        As the PI controller's reference does, the realized velocity follows the
        inputs at the joints' acceleration limits, starting from ``velocity0`` (n,)
        (the current velocity in input coordinates; default zero). Base-frame inputs
        (vx, vy, yaw rate) are then rotated by the yaw at each step. In float32 without
        gradients this runs in the native kernel (``policies.native``, ``integrate``).
        """
        base = None if self.base_index is None else self.base_index[0]
        if (self._native is not None and inputs.dtype == torch.float32 and not inputs.requires_grad
                and self.n <= native.MAX_INTEGRATED_JOINTS):
            return native.integrate(self._native, q0, inputs, step_s, velocity0, self.acceleration_limit, base)
        if self.acceleration_limit is not None:
            realized = []
            velocity = (torch.zeros(self.n, dtype=inputs.dtype) if velocity0 is None else velocity0.to(inputs.dtype))
            velocity = velocity.expand(inputs.shape[0], -1)
            change = self.acceleration_limit * step_s
            for t in range(inputs.shape[1]):
                velocity = velocity + (inputs[:, t] - velocity).clamp(-change, change)
                realized.append(velocity)
            inputs = torch.stack(realized, dim=1)
        velocity = inputs
        if self.base_index is not None:
            ix, iy, iyaw = self.base_index
            yaw = q0[iyaw] + torch.cumsum(inputs[..., iyaw], dim=-1) * step_s - inputs[..., iyaw] * step_s
            c, s = torch.cos(yaw), torch.sin(yaw)
            velocity = inputs.clone()
            velocity[..., ix] = c * inputs[..., ix] - s * inputs[..., iy]
            velocity[..., iy] = s * inputs[..., ix] + c * inputs[..., iy]
        return q0 + torch.cumsum(velocity, dim=-2) * step_s

    def input_to_joint_velocity(self, q: torch.Tensor) -> torch.Tensor:
        """Matrices (..., n, n) that map inputs to joint velocities at ``q`` (..., n): the base-frame rotation."""
        matrix = torch.eye(self.n, dtype=self.dtype).expand(*q.shape[:-1], self.n, self.n).clone()
        if self.base_index is not None:
            ix, iy, iyaw = self.base_index
            c, s = torch.cos(q[..., iyaw]), torch.sin(q[..., iyaw])
            matrix[..., ix, ix], matrix[..., ix, iy], matrix[..., iy, ix], matrix[..., iy, iy] = c, -s, s, c
        return matrix

    def tip_jacobian(self, q: torch.Tensor, step: float = 1e-3):
        """Tip positions (..., 3), finger axes (..., 3) and their Jacobians (..., 6, n) at ``q`` (..., n).

        The Jacobians are with respect to the inputs: central differences over one batched forward-kinematics call.
        """
        offsets = step * self.input_to_joint_velocity(q).transpose(-1, -2)  # row i: the joint change of input i
        batch = torch.cat([q[..., None, :], q[..., None, :] + offsets, q[..., None, :] - offsets], dim=-2)
        pose = self.ee_pose(self.chain.frames(batch))
        features = torch.cat([pose[..., :3, 3], pose[..., :3, 2]], dim=-1)  # (..., 2n + 1, 6)
        jacobian = (features[..., 1:self.n + 1, :] - features[..., self.n + 1:, :]).transpose(-1, -2) / (2 * step)
        return features[..., 0, :3], features[..., 0, 3:], jacobian

    def sphere_centres(self, frames) -> torch.Tensor:
        """World centres (..., S, 3) of the spheres, from ``KinematicChain.frames`` output."""
        return torch.cat([link_points(frames, link, centres) for link, centres, _ in self.sphere_groups], dim=-2)

    def reach(self, frames) -> torch.Tensor:
        """Arm reach r(q) (...): shoulder-to-end-effector distance; zero for a robot without an arm."""
        tip = frames[self.ee_index][1]
        if self.shoulder_index is None:
            return torch.zeros(tip.shape[:-1], dtype=tip.dtype)
        return (tip - frames[self.shoulder_index][1]).norm(dim=-1)

    def ee_pose(self, frames) -> torch.Tensor:
        """End-effector poses (..., 4, 4) from ``KinematicChain.frames`` output.

        Shared with them: do not change in place.
        """
        return link_pose(frames, self.ee_index)
