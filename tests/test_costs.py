"""Cost terms, no simulator: zero at their target, growing away from it; SE(3)/SO(3) logs are right."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from policies.costs import (
    INTERACTING,
    REACHING,
    ArmReachCost,
    CollisionCost,
    CostFunction,
    JointLimitCost,
    ObjectCost,
    PoseReachCost,
    Reference,
    Rollout,
    mode_cost,
    se3_log,
    so3_log,
)

K, T, N = 3, 4, 10


def _transform(rotvec, translation) -> torch.Tensor:
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    matrix[:3, 3] = translation
    return torch.tensor(matrix, dtype=torch.float64)


def _rollout(**changes) -> Rollout:
    values = dict(
        q=torch.zeros(K, T, N, dtype=torch.float64),
        ee_pose=torch.eye(4, dtype=torch.float64).expand(K, T, 4, 4).clone(),
        object_q=torch.zeros(K, T, dtype=torch.float64),
        clearance=torch.ones(K, T, dtype=torch.float64),
        reach=torch.full((K, T), 0.5, dtype=torch.float64),
    )
    values.update(changes)
    return Rollout(**values)


REFERENCE = Reference(object_target=0.0, pose=torch.eye(4, dtype=torch.float64))


@pytest.mark.parametrize(
    "rotvec", [[0.3, -0.2, 0.5], [0.0, 0.0, 1e-6], [math.pi - 1e-4, 0.0, 0.0], [0.0, 2.0, 1.0], [1.8, -2.0, 1.2],
               [0.0, 3.1400, 0.0], [0.6 * (math.pi - 5e-3), -0.64 * (math.pi - 5e-3), 0.48 * (math.pi - 5e-3)]]
)
def test_so3_log_matches_scipy(rotvec):
    matrix = torch.tensor(Rotation.from_rotvec(rotvec).as_matrix())
    expected = Rotation.from_matrix(matrix.numpy()).as_rotvec()
    assert np.allclose(so3_log(matrix).numpy(), expected, atol=1e-5)


def test_se3_log_inverts_the_exponential():
    rng = np.random.default_rng(0)
    for _ in range(5):
        phi, rho = rng.normal(size=3), rng.normal(size=3)
        theta = np.linalg.norm(phi)
        hat = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
        v = np.eye(3) + (1 - np.cos(theta)) / theta**2 * hat + (theta - np.sin(theta)) / theta**3 * hat @ hat
        twist = se3_log(_transform(phi, v @ rho)).numpy()
        assert np.allclose(twist, np.concatenate([rho, phi]), atol=1e-6)


def _grows(term, make_rollout, offsets):
    costs = [float(term(make_rollout(d), REFERENCE).max()) for d in offsets]
    assert costs[0] == 0.0
    assert all(b > a for a, b in zip(costs, costs[1:], strict=False)), costs


def test_object_cost():
    _grows(ObjectCost(), lambda d: _rollout(object_q=torch.full((K, T), d, dtype=torch.float64)), [0.0, 0.1, 0.5])


def test_pose_reach_cost_in_translation_and_rotation():
    def translated(d):
        return _rollout(ee_pose=_transform([0, 0, 0], [d, -d, 0.5 * d]).expand(K, T, 4, 4))

    def rotated(d):
        return _rollout(ee_pose=_transform([d, 0.5 * d, 0], [0, 0, 0]).expand(K, T, 4, 4))

    _grows(PoseReachCost(), translated, [0.0, 0.05, 0.3])
    _grows(PoseReachCost(), rotated, [0.0, 0.2, 1.0])
    # spinning the cylindrical finger about its own axis costs nothing
    spun = _rollout(ee_pose=_transform([0, 0, 1.0], [0, 0, 0]).expand(K, T, 4, 4))
    assert float(PoseReachCost()(spun, REFERENCE).max()) == pytest.approx(0.0, abs=1e-12)


def test_collision_cost():
    _grows(CollisionCost(depth_weight=10.0),
           lambda d: _rollout(clearance=torch.full((K, T), 0.01 - d, dtype=torch.float64)),
           [0.0, 0.02, 0.05])
    touching = CollisionCost()(_rollout(clearance=torch.full((K, T), -1e-3, dtype=torch.float64)), REFERENCE)
    assert torch.all(touching == 1000.0)
    # within the tolerance an overlap of the (bulging) collision model is no collision; beyond it, it is
    tolerant = CollisionCost(tolerance=0.02)
    assert torch.all(tolerant(_rollout(clearance=torch.full((K, T), -0.019, dtype=torch.float64)), REFERENCE) == 0.0)
    assert torch.all(tolerant(_rollout(clearance=torch.full((K, T), -0.021, dtype=torch.float64)), REFERENCE) == 1000.0)


def test_collision_cost_needs_a_rollout_with_clearance():
    with pytest.raises(ValueError, match="clearance"):
        CollisionCost()(_rollout(clearance=None), REFERENCE)


def test_stage_costs_are_weighted_by_the_steps_they_stand_for():
    cost = CostFunction([ObjectCost(weight=1.0)])
    ones = torch.ones(K, T, dtype=torch.float64)
    assert torch.allclose(cost(_rollout(object_q=ones), REFERENCE), torch.full((K,), 4.0, dtype=torch.float64))
    weighted = _rollout(object_q=ones, step_weight=torch.tensor([4, 4, 4, 2]))
    assert torch.allclose(cost(weighted, REFERENCE), torch.full((K,), 14.0, dtype=torch.float64))


def test_joint_limit_cost_on_both_sides():
    lower, upper = torch.full((N,), -1.0, dtype=torch.float64), torch.full((N,), 1.0, dtype=torch.float64)
    term = JointLimitCost(lower, upper)

    def at(d, side):
        q = torch.zeros(K, T, N, dtype=torch.float64)
        q[..., 4] = side * (0.9 + d) if d else 0.0
        return _rollout(q=q)

    _grows(term, lambda d: at(d, 1.0), [0.0, 0.2, 0.4])
    _grows(term, lambda d: at(d, -1.0), [0.0, 0.2, 0.4])


def test_arm_reach_cost():
    _grows(ArmReachCost(max_reach=0.8), lambda d: _rollout(reach=torch.full((K, T), 0.7 + d, dtype=torch.float64)),
           [0.0, 0.15, 0.3])


def test_modes_pick_their_terms():
    limits = JointLimitCost(torch.full((N,), -1.0), torch.full((N,), 1.0))
    pieces = dict(object_cost=ObjectCost(), pose=PoseReachCost(), collision=CollisionCost(), limits=limits,
                  reach=ArmReachCost())
    reaching, interacting = mode_cost(REACHING, **pieces), mode_cost(INTERACTING, **pieces)
    assert pieces["collision"] in reaching.terms and pieces["object_cost"] not in reaching.terms
    assert pieces["object_cost"] in interacting.terms and pieces["collision"] not in interacting.terms
    rollout = _rollout(object_q=torch.full((K, T), 0.5, dtype=torch.float64))
    assert interacting(rollout, REFERENCE).shape == (K,) and float(reaching(rollout, REFERENCE).max()) == 0.0
    with pytest.raises(ValueError, match="valid modes"):
        mode_cost(3, **pieces)

