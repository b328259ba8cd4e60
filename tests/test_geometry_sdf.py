"""Signed distances to the object's primitives."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agent_aware_envs.objects.geometry import Box, Cylinder, transform
from policies.geometry import PrimitiveSet, box_sdf, cylinder_sdf, min_signed_distance


def test_box_sdf_inside_on_and_outside():
    half = torch.tensor([[0.5, 0.2, 0.1]])
    points = torch.tensor([[[0.0, 0.0, 0.0]], [[0.5, 0.0, 0.0]], [[0.8, 0.0, 0.0]], [[0.8, 0.6, 0.0]]])
    assert box_sdf(points, half)[:, 0].tolist() == pytest.approx([-0.1, 0.0, 0.3, 0.5])


def test_cylinder_sdf_along_the_x_axis():
    points = torch.tensor([[[0.0, 0.0, 0.0]], [[0.0, 0.3, 0.0]], [[0.7, 0.0, 0.0]], [[0.0, 0.0, 0.05]]])
    d = cylinder_sdf(points, torch.tensor([0.1]), torch.tensor([0.5]))[:, 0]
    assert d.tolist() == pytest.approx([-0.1, 0.2, 0.2, -0.05])


def test_primitive_sets_apply_their_poses():
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    box = Box((0.5, 0.1, 0.1), transform((1.0, 0.0, 0.0), rotation))
    rod = Cylinder(0.05, 0.2, transform((0.0, 2.0, 0.0)))
    boxes = PrimitiveSet.from_primitives([box, rod], "box", dtype=torch.float64)
    rods = PrimitiveSet.from_primitives([box, rod], "cylinder", dtype=torch.float64)
    assert len(boxes) == 1 and len(rods) == 1
    point = torch.tensor([1.0, 0.45, 0.0], dtype=torch.float64)  # inside the rotated box, 5 cm from its end
    assert float(boxes.signed_distance(point)[0]) == pytest.approx(-0.05)
    far = torch.tensor([0.0, 2.0, 0.3], dtype=torch.float64)
    assert float(min_signed_distance([boxes, rods], far)) == pytest.approx(0.25)
