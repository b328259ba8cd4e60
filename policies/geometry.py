"""Signed distances to the object's boxes and cylinders, batched in PyTorch.

A :class:`PrimitiveSet` holds M boxes or cylinders as world->primitive transforms
plus their sizes; ``signed_distance(points)`` maps points (..., 3) in the set's
reference frame to distances (..., M): negative inside. Cylinders follow SAPIEN's
convention (axis = local x), as the object generators do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from agent_aware_envs.objects.geometry import Box, Cylinder


def box_sdf(points: torch.Tensor, half_size: torch.Tensor) -> torch.Tensor:
    """Signed distance of points (..., M, 3), each in its box's frame, to boxes of half extents (M, 3)."""
    q = points.abs() - half_size
    outside = q.clamp_min(0.0).norm(dim=-1)
    inside = q.max(dim=-1).values.clamp_max(0.0)
    return outside + inside


def cylinder_sdf(points: torch.Tensor, radius: torch.Tensor, half_length: torch.Tensor) -> torch.Tensor:
    """Signed distance of points (..., M, 3), each in its cylinder's frame (axis x), to cylinders (M,)."""
    d_axial = points[..., 0].abs() - half_length
    d_radial = points[..., 1:].norm(dim=-1) - radius
    outside = torch.stack([d_axial.clamp_min(0.0), d_radial.clamp_min(0.0)], -1).norm(dim=-1)
    inside = torch.maximum(d_axial, d_radial).clamp_max(0.0)
    return outside + inside


@dataclass
class PrimitiveSet:
    """M boxes or cylinders posed in one reference frame.

    Attributes:
        kind: "box" or "cylinder".
        inverse_poses: (M, 4, 4) reference-frame -> primitive-frame transforms.
        sizes: (M, 3) box half extents, or (M, 2) cylinder (radius, half_length).
    """

    kind: str
    inverse_poses: torch.Tensor
    sizes: torch.Tensor

    @classmethod
    def from_primitives(cls, primitives, kind: str, dtype=torch.float32) -> PrimitiveSet:
        """The boxes (``kind`` "box") or the cylinders (``kind`` "cylinder") among ``primitives``, as one set."""
        chosen = [p for p in primitives if isinstance(p, Box if kind == "box" else Cylinder)]
        if kind == "box":
            sizes = [p.half_size for p in chosen]
        else:
            sizes = [(p.radius, p.half_length) for p in chosen]
        inverse = [np.linalg.inv(p.pose) for p in chosen]
        width = 3 if kind == "box" else 2
        return cls(
            kind,
            torch.tensor(np.array(inverse).reshape(-1, 4, 4), dtype=dtype),
            torch.tensor(np.array(sizes, dtype=float).reshape(-1, width), dtype=dtype),
        )

    def __len__(self) -> int:
        return self.sizes.shape[0]

    def signed_distance(self, points: torch.Tensor) -> torch.Tensor:
        """Distances (..., M) from points (..., 3) to each primitive."""
        rotation = self.inverse_poses[:, :3, :3]
        local = torch.einsum("mij,...j->...mi", rotation, points) + self.inverse_poses[:, :3, 3]
        if self.kind == "box":
            return box_sdf(local, self.sizes)
        return cylinder_sdf(local, self.sizes[:, 0], self.sizes[:, 1])


def min_signed_distance(sets: list[PrimitiveSet], points: torch.Tensor) -> torch.Tensor:
    """Smallest distance (...) from each point (..., 3) to any primitive of ``sets``; +inf if there are none."""
    best = torch.full(points.shape[:-1], torch.inf, dtype=points.dtype)
    for primitive_set in sets:
        if len(primitive_set):
            best = torch.minimum(best, primitive_set.signed_distance(points).min(dim=-1).values)
    return best
