"""Batched forward kinematics of a serial robot chain, in PyTorch.

The chain is read from the robot's URDF (the same file the simulator loads), from
the root link to a tip link. ``forward(q)`` maps joint values of shape (..., n)
to the world poses of every link on the chain, shape (..., L, 4, 4), so a whole
MPPI batch (K samples x T steps) is one call.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import torch


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


@dataclass(frozen=True)
class ChainJoint:
    """One URDF joint on the chain.

    Attributes:
        name: joint name.
        type: "fixed", "prismatic" or "revolute" ("continuous" is read as revolute).
        origin: (4, 4) pose of the joint frame in the parent link frame.
        axis: (3,) unit axis in the joint frame.
        child: name of the child link.
    """

    name: str
    type: str
    origin: np.ndarray
    axis: np.ndarray
    child: str


class KinematicChain:
    """Serial chain from the URDF root to ``tip_link``.

    Attributes:
        joints: the chain's joints, root to tip.
        active_joint_names: names of the moving joints, in the order of ``q``.
        link_names: the links whose poses ``forward`` returns: root first, then each joint's child.
        lower, upper: (n,) joint limits (continuous joints get +-inf).
    """

    def __init__(self, urdf_path: str, tip_link: str, dtype: torch.dtype = torch.float32):
        root = ET.parse(urdf_path).getroot()
        by_child = {}
        limits = {}
        for element in root.iter("joint"):
            origin = element.find("origin")
            xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
            rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            matrix = np.eye(4)
            matrix[:3, :3] = rpy_matrix(*rpy)
            matrix[:3, 3] = xyz
            axis_element = element.find("axis")
            axis = np.array([float(v) for v in axis_element.get("xyz").split()]) if axis_element is not None else np.array([1.0, 0, 0])
            kind = element.get("type")
            kind = "revolute" if kind == "continuous" else kind
            child = element.find("child").get("link")
            by_child[child] = (ChainJoint(element.get("name"), kind, matrix, axis / np.linalg.norm(axis), child),
                               element.find("parent").get("link"))
            limit = element.find("limit")
            if kind in ("prismatic", "revolute"):
                continuous = element.get("type") == "continuous" or limit is None or limit.get("lower") is None
                limits[element.get("name")] = (-math.inf, math.inf) if continuous else (
                    float(limit.get("lower")), float(limit.get("upper")))
        chain = []
        link = tip_link
        while link in by_child:
            joint, link = by_child[link]
            chain.append(joint)
        if not chain:
            raise ValueError(f"link {tip_link!r} not found in {urdf_path}")
        self.joints: list[ChainJoint] = chain[::-1]
        self.root_link = link
        self.link_names = [link] + [j.child for j in self.joints]
        self.active_joint_names = [j.name for j in self.joints if j.type != "fixed"]
        self.lower = np.array([limits[n][0] for n in self.active_joint_names])
        self.upper = np.array([limits[n][1] for n in self.active_joint_names])
        self.dtype = dtype
        self._origins = torch.tensor(np.stack([j.origin for j in self.joints]), dtype=dtype)
        self._axes = torch.tensor(np.stack([j.axis for j in self.joints]), dtype=dtype)

    @property
    def n(self) -> int:
        return len(self.active_joint_names)

    def link_index(self, name: str) -> int:
        return self.link_names.index(name)

    def forward(self, q: torch.Tensor) -> torch.Tensor:
        """Link poses (..., L, 4, 4) in the root frame for joint values ``q`` (..., n)."""
        batch = q.shape[:-1]
        eye = torch.eye(4, dtype=q.dtype).expand(*batch, 4, 4)
        poses = [eye]
        current = eye
        index = 0
        for i, joint in enumerate(self.joints):
            current = current @ self._origins[i].to(q.dtype)
            if joint.type != "fixed":
                current = current @ _joint_transform(joint.type, self._axes[i].to(q.dtype), q[..., index])
                index += 1
            poses.append(current)
        return torch.stack(poses, dim=-3)


def _joint_transform(kind: str, axis: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) motion of a prismatic or revolute joint about/along ``axis`` (3,) by ``value`` (...)."""
    out = torch.zeros(*value.shape, 4, 4, dtype=value.dtype)
    out[..., 3, 3] = 1.0
    if kind == "prismatic":
        out[..., 0, 0] = out[..., 1, 1] = out[..., 2, 2] = 1.0
        out[..., :3, 3] = value[..., None] * axis
        return out
    # Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2
    x, y, z = axis
    k = torch.tensor([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]], dtype=value.dtype)
    s, c = torch.sin(value)[..., None, None], torch.cos(value)[..., None, None]
    out[..., :3, :3] = torch.eye(3, dtype=value.dtype) + s * k + (1 - c) * (k @ k)
    return out
