"""Batched forward kinematics of a serial robot chain, in PyTorch.

The chain is read from the robot's URDF (the same file the simulator loads), from
the root link to a tip link. ``forward(q)`` maps joint values of shape (..., n)
to the world poses of every link on the chain, shape (..., L, 4, 4), so a whole
MPPI batch (K samples x T steps) is one call.

In float32 without gradients the frames come from one native call
(``policies.native``, ``chain_frames``) where a C compiler builds it: the torch code
here defines them and is the fallback, but it is about a hundred small tensor
operations per call, whatever the batch.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from agent_aware_envs.objects.geometry import rpy_matrix
from policies import native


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

    Args:
        urdf_path: the URDF file.
        tip_link: the chain's last link.
        dtype: tensor dtype of the returned frames.
        use_native: compute float32 frames without gradients in the native kernel where it builds.
    """

    def __init__(self, urdf_path: str, tip_link: str, dtype: torch.dtype = torch.float32, use_native: bool = True):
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
            axis = (np.array([float(v) for v in axis_element.get("xyz").split()]) if axis_element is not None
                    else np.array([1.0, 0, 0]))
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
        self._has_offset = [bool(np.any(j.origin[:3, 3] != 0)) for j in self.joints]
        self._has_turn = [not np.allclose(j.origin[:3, :3], np.eye(3)) for j in self.joints]
        self._last_single: tuple[torch.Tensor, list] | None = None
        self._native = native.library() if use_native else None
        types = {"fixed": 0, "revolute": 1, "prismatic": 2}
        self._native_chain = (
            torch.tensor([types[j.type] for j in self.joints], dtype=torch.int32),
            torch.tensor(np.stack([j.axis for j in self.joints]), dtype=torch.float32),
            torch.tensor(np.stack([np.concatenate([j.origin[:3, :3].reshape(9), j.origin[:3, 3]])
                                   for j in self.joints]),
                         dtype=torch.float32),
            torch.tensor(self._has_turn, dtype=torch.int32),
        )

    @property
    def n(self) -> int:
        """Number of active (non-fixed) joints."""
        return len(self.active_joint_names)

    def link_index(self, name: str) -> int:
        """Index of link ``name`` in ``link_names`` (and in :meth:`frames`)."""
        return self.link_names.index(name)

    def frames(self, q: torch.Tensor) -> Sequence[tuple[list[torch.Tensor], torch.Tensor]]:
        """Per link of ``link_names``: its rotation as three column tensors (..., 3) and its position (..., 3).

        Carrying rotations as columns makes the constant joint origins (mostly signed
        permutations for the Panda) and the joint rotations a few scaled additions
        instead of batched 3x3 products.

        The frames of a single configuration (q of shape (n,), no gradient) are kept until
        the next one: a controller step asks for those of the current state several times.
        The returned tensors are shared and must not be changed in place.
        """
        if q.dim() == 1 and not q.requires_grad:  # a graph is never shared between calls
            last = self._last_single
            if (last is not None and last[0].dtype == q.dtype and last[0].device == q.device
                    and torch.equal(last[0], q)):
                return last[1]
            frames = self._frames(q)
            self._last_single = (q.clone(), frames)
            return frames
        return self._frames(q)

    def _frames(self, q: torch.Tensor) -> Sequence[tuple[list[torch.Tensor], torch.Tensor]]:
        if self._native is not None and q.dtype == torch.float32 and not q.requires_grad:
            return NativeFrames(native.chain_frames(self._native, *self._native_chain, q))
        batch = q.shape[:-1]
        ones, zeros = torch.ones(batch, dtype=q.dtype), torch.zeros(batch, dtype=q.dtype)
        columns = [torch.stack([ones, zeros, zeros], -1), torch.stack([zeros, ones, zeros], -1),
                   torch.stack([zeros, zeros, ones], -1)]
        position = torch.zeros(*batch, 3, dtype=q.dtype)
        frames = [(columns, position)]
        index = 0
        for i, joint in enumerate(self.joints):
            origin = joint.origin
            if self._has_offset[i]:
                position = position + _combine(columns, origin[:3, 3])
            if self._has_turn[i]:
                columns = [_combine(columns, origin[:3, m]) for m in range(3)]
            if joint.type == "revolute":
                columns = _rotate_columns(columns, joint.axis, q[..., index])
                index += 1
            elif joint.type == "prismatic":
                position = position + _combine(columns, joint.axis) * q[..., index, None]
                index += 1
            frames.append((columns, position))
        return frames

    def forward(self, q: torch.Tensor) -> torch.Tensor:
        """Link poses (..., L, 4, 4) in the root frame for joint values ``q`` (..., n)."""
        frames = self.frames(q)
        if isinstance(frames, NativeFrames):
            return frames.poses
        out = torch.zeros(*q.shape[:-1], len(frames), 4, 4, dtype=q.dtype)
        out[..., :3, :3] = torch.stack([torch.stack(columns, dim=-1) for columns, _ in frames], dim=-3)
        out[..., :3, 3] = torch.stack([position for _, position in frames], dim=-2)
        out[..., 3, 3] = 1.0
        return out


class NativeFrames(Sequence):
    """The frames of :meth:`KinematicChain.frames` as views into the native kernel's link poses (..., L, 4, 4).

    A link's (columns, position) is made when asked for: callers read a few links of many.
    """

    def __init__(self, poses: torch.Tensor):
        self.poses = poses

    def __len__(self) -> int:
        return self.poses.shape[-3]

    def __getitem__(self, link):
        if isinstance(link, slice):
            return [self[i] for i in range(*link.indices(len(self)))]
        pose = self.poses[..., link, :3, :]
        return [pose[..., m] for m in range(3)], pose[..., 3]


def link_rotation_and_position(frames, link: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The rotation (..., 3, 3) and position (..., 3) of link ``link`` from chain frames."""
    if isinstance(frames, NativeFrames):
        pose = frames.poses[..., link, :3, :]
        return pose[..., :3], pose[..., 3]
    columns, position = frames[link]
    return torch.stack(columns, dim=-1), position


def link_pose(frames, link: int) -> torch.Tensor:
    """The world poses (..., 4, 4) of link ``link`` from chain frames (a view of the native kernel's output)."""
    if isinstance(frames, NativeFrames):
        poses = frames.poses
        return poses[link] if poses.dim() == 3 else poses[..., link, :, :]  # one configuration: a plain index
    columns, position = frames[link]
    pose = torch.zeros(*position.shape[:-1], 4, 4, dtype=position.dtype)
    pose[..., :3, :3] = torch.stack(columns, dim=-1)
    pose[..., :3, 3] = position
    pose[..., 3, 3] = 1.0
    return pose


def _combine(columns: list[torch.Tensor], weights: np.ndarray) -> torch.Tensor:
    """sum_k columns[k] * weights[k], skipping zero weights: a rotation (as columns) times a vector."""
    total = None
    for column, weight in zip(columns, weights, strict=True):
        # unit weights (the Panda's origins are mostly signed permutations) cost no product
        if weight == 0.0:
            continue
        if total is None:
            total = column if weight == 1.0 else column * float(weight)
        elif weight == 1.0:
            total = total + column
        elif weight == -1.0:
            total = total - column
        else:
            total = total + column * float(weight)
    return torch.zeros_like(columns[0]) if total is None else total


def _rotate_columns(columns: list[torch.Tensor], axis: np.ndarray, angle: torch.Tensor) -> list[torch.Tensor]:
    """Columns of ``R @ Rot(axis, angle)`` for R given as columns (3 x (..., 3)) and angles (...)."""
    c, s = torch.cos(angle)[..., None], torch.sin(angle)[..., None]
    for k in range(3):
        if abs(axis[k]) == 1.0:
            # a coordinate axis: only the two other columns turn
            i, j = (k + 1) % 3, (k + 2) % 3
            s_signed = s * float(axis[k])
            turned = list(columns)
            turned[i] = columns[i] * c + columns[j] * s_signed
            turned[j] = columns[j] * c - columns[i] * s_signed
            return turned
    # general axis: Rodrigues, R_j = I + sin K + (1 - cos) K^2, applied column by column
    x, y, z = (float(v) for v in axis)
    k = torch.tensor([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]], dtype=angle.dtype)
    rotation = torch.eye(3, dtype=angle.dtype) + s[..., None] * k + (1 - c[..., None]) * (k @ k)
    return [sum(columns[m] * rotation[..., m, n, None] for m in range(3)) for n in range(3)]
