"""The native kernels compute what the torch code of the kinematic rollout model defines."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import configurations_in_front, make
from test_physics import TABLE_DRAWER_SEED, _place_floating_finger

from policies import native
from policies.dynamics import CLEARANCE_EXACT_WITHIN, KinematicDynamics, State
from policies.robot_model import RobotModel

pytestmark = pytest.mark.skipif(native.library() is None, reason="no C compiler builds the native kernels")


def _pair(base):
    robot = RobotModel.from_agent(base.agent)
    return (KinematicDynamics(robot, base.object_model), KinematicDynamics(robot, base.object_model, use_native=False))


@pytest.mark.parametrize("env_id", ["AgentAware/OpenOven-v0", "AgentAware/CloseTable-v0", "AgentAware/OpenSafe-v0"])
@pytest.mark.parametrize("exact_within", [CLEARANCE_EXACT_WITHIN, 0.0])
def test_native_clearance_equals_the_torch_one_where_exact(env_id, exact_within):
    env, base = make(env_id, protocol="full")
    env.reset(seed=3)
    fast, reference = _pair(base)
    assert fast._native is not None and reference._native is None
    robot = fast.robot
    generator = torch.Generator().manual_seed(1)
    q = configurations_in_front(base, robot, 600, generator, x=(0.4, 1.2))
    values = fast.object.lower + (fast.object.upper - fast.object.lower) * torch.rand(600, generator=generator)
    frames = robot.chain.frames(q)
    ours = fast.frame_clearance(frames, values, exact_within=exact_within)
    theirs = reference.frame_clearance(frames, values, exact_within=exact_within)
    exact = theirs < exact_within
    assert int(exact.sum()) > 30 and int((~exact).sum()) > 30
    assert torch.allclose(ours[exact], theirs[exact], atol=1e-5)
    assert bool((ours[~exact] >= exact_within - 1e-6).all())  # a lower bound of at least the threshold
    # one value broadcast over a batch, as the oracle's reach check asks
    ours, theirs = fast.clearance(q[:40], 0.2), reference.clearance(q[:40], 0.2)
    exact = theirs < CLEARANCE_EXACT_WITHIN
    assert bool(exact.any()) and torch.allclose(ours[exact], theirs[exact], atol=1e-5)


def _finger_inputs(samples: int, steps: int, along: np.ndarray, seed: int) -> torch.Tensor:
    """Floating-finger velocity sequences (K, T, 6): a push ``along`` plus smooth random wobble."""
    generator = torch.Generator().manual_seed(seed)
    knots = torch.randn(samples, 4, 6, generator=generator) * 0.1
    wobble = torch.nn.functional.interpolate(knots.transpose(1, 2), size=steps, mode="linear", align_corners=True)
    return torch.tensor(along, dtype=torch.float32) + wobble.transpose(1, 2)


def test_native_push_equals_the_torch_one_on_a_door_and_a_drawer():
    env, base = make("AgentAware/CloseOven-v0", robot_uids="floating_finger", protocol="full")
    env.reset(seed=0)
    door = base.object_model.movable_geometry[0]
    underside = door.pose[:3, 3] + door.pose[:3, :3] @ np.array([door.half_size[0], 0.0, 0.6 * door.half_size[2]])
    _place_floating_finger(base, underside - np.array([0.0, 0.0, 0.03]), 0.0, -math.pi / 2)
    cases = [(base, float(base.object.get_qpos()[0, 0]), np.array([0, 0, 0.25, 0, 0, 0]))]
    env, drawer = make("AgentAware/CloseTable-v0", robot_uids="floating_finger", protocol="full")
    env.reset(seed=TABLE_DRAWER_SEED)
    _place_floating_finger(drawer, drawer.object_model.handle_point + np.array([0.05, 0.0, 0.0]), math.pi, 0.0)
    cases.append((drawer, float(drawer.object.get_qpos()[0, 0]), np.array([-0.2, 0, 0, 0, 0, 0])))
    for task, value, along in cases:
        fast, reference = _pair(task)
        state = State(task.agent.robot.get_qpos()[0], value)
        inputs = _finger_inputs(16, 67, along, seed=2)
        ours = fast.rollout(state, inputs, 0.015, interacting=True).object_q
        theirs = reference.rollout(state, inputs, 0.015, interacting=True).object_q
        assert float((theirs[:, -1] - value).abs().max()) > 0.05  # the part really moved
        assert torch.allclose(ours, theirs, atol=1e-4)


def test_without_a_compiler_the_torch_code_runs(monkeypatch, oven):
    _, base = oven
    monkeypatch.setenv("CC", "no-such-compiler-aae")
    native.library.cache_clear()
    try:
        with pytest.warns(UserWarning, match="no C compiler"):
            assert native.library() is None
        assert KinematicDynamics(RobotModel.from_agent(base.agent), base.object_model)._native is None
    finally:
        native.library.cache_clear()


@pytest.mark.parametrize("robot_uid", ["mobile_panda_finger", "floating_finger"])
def test_native_chain_frames_and_integration_equal_the_torch_ones(robot_uid):
    env, base = make("AgentAware/OpenOven-v0", robot_uids=robot_uid, protocol="full")
    env.reset(seed=0)
    fast, reference = RobotModel.from_agent(base.agent), RobotModel.from_agent(base.agent, use_native=False)
    assert fast.chain._native is not None and reference.chain._native is None
    generator = torch.Generator().manual_seed(2)
    q = (torch.rand(12, 17, fast.n, generator=generator) * 2 - 1) * 2.0
    ours, theirs = fast.chain.frames(q), reference.chain.frames(q)
    assert len(ours) == len(theirs) == len(fast.chain.link_names)
    for (our_columns, our_position), (their_columns, their_position) in zip(ours, theirs, strict=True):
        assert torch.allclose(torch.stack(our_columns, -1), torch.stack(their_columns, -1), atol=2e-6)
        assert torch.allclose(our_position, their_position, atol=2e-6)
    assert torch.allclose(fast.ee_pose(ours), reference.ee_pose(theirs), atol=2e-6)
    inputs = torch.randn(12, 67, fast.n, generator=generator)
    for velocity0 in (None, 0.1 * torch.randn(fast.n, generator=generator)):
        assert torch.allclose(fast.integrate(q[0, 0], inputs, 0.015, velocity0),
                              reference.integrate(q[0, 0], inputs, 0.015, velocity0), atol=2e-6)


def test_native_farthest_point_sample_and_ball_query_equal_the_torch_ones(monkeypatch):
    from baselines.affordance import pointnet2

    generator = torch.Generator().manual_seed(4)
    xyz = torch.rand(2, 3000, 3, generator=generator) * 2 - 1
    fast = pointnet2.farthest_point_sample(xyz, 700)
    centres = pointnet2._gather(xyz, fast)
    fast_groups = [pointnet2.ball_query(xyz, centres, radius, 32) for radius in (0.1, 0.2, 0.4)]
    monkeypatch.setattr(native, "library", lambda: None)  # the torch code
    assert torch.equal(fast, pointnet2.farthest_point_sample(xyz, 700))
    for radius, group in zip((0.1, 0.2, 0.4), fast_groups, strict=True):
        assert torch.equal(group, pointnet2.ball_query(xyz, centres, radius, 32))


@pytest.mark.parametrize("pool", [True, False])
def test_native_shared_mlp_equals_the_torch_modules(monkeypatch, pool):
    from baselines.affordance import pointnet2

    torch.manual_seed(5)
    mlp = pointnet2._mlp([67, 64, 64, 128])
    with torch.no_grad():  # trained-looking LayerNorm parameters, not the initial ones and zeros
        for layer in mlp[1::3]:
            layer.weight.uniform_(0.5, 1.5), layer.bias.uniform_(-0.3, 0.3)
    x = torch.randn(2, 50, 32, 67) * 3
    with torch.inference_mode():
        ours = pointnet2._shared_mlp(mlp, x, pool)
        monkeypatch.setattr(native, "library", lambda: None)  # the torch modules
        theirs = pointnet2._shared_mlp(mlp, x, pool)
    assert ours.shape == theirs.shape == ((2, 50, 128) if pool else (2, 50, 32, 128))
    assert torch.allclose(ours, theirs, atol=2e-5, rtol=1e-5)
    assert torch.equal(theirs, mlp(x).amax(-2) if pool else mlp(x))


def test_native_layer_norm_relu_refuses_what_it_cannot_overwrite():
    lib = native.library()
    with pytest.raises(ValueError, match="contiguous float32"):
        native.layer_norm_relu(lib, torch.zeros(4, 3).t(), torch.zeros(4), torch.ones(4), torch.zeros(4), 1e-5)
    with pytest.raises(ValueError, match="multiple of 3"):
        native.layer_norm_relu(lib, torch.zeros(4, 3), torch.zeros(3), torch.ones(3), torch.zeros(3), 1e-5, group=3)


@pytest.mark.parametrize("env_id", ["AgentAware/OpenOven-v0", "AgentAware/CloseTable-v0"])
def test_fused_rollout_cost_equals_the_torch_rollout_and_cost(env_id):
    from baselines.registry import make_agent
    from policies.costs import INTERACTING, REACHING, Reference
    from policies.ik_prior import ResolvedRatePrior
    from policies.policy import MPPIPolicy, mode_rollout_cost

    env, base = make(env_id, protocol="full")
    obs, info = env.reset(seed=3)
    policy = MPPIPolicy(make_agent("oracle"), env, seed=1)
    policy.reset(obs, info)
    obs, *_ = env.step(policy.act(obs))
    start = policy.observed_state(obs)
    pose = torch.tensor(policy.pose.matrix, dtype=torch.float32)
    at_handle = ResolvedRatePrior(policy.robot).solve(start.q, pose[None], duration_s=8.0)[0, -1]
    torch_model = KinematicDynamics(policy.robot, base.object_model, use_native=False)
    generator = torch.Generator().manual_seed(0)
    reference = Reference(float(policy.scheduler.target), pose)
    for state in (start, State(at_handle, start.object_q, start.qd)):
        for mode in (REACHING, INTERACTING):
            inputs = policy.mppi.nominal[None] + 0.3 * torch.randn(32, 67, policy.robot.n, generator=generator)
            interacting = mode == INTERACTING
            fused = policy.dynamics.fused_cost(state, inputs, 0.015, interacting, policy.costs[mode], reference)
            assert fused is not None
            theirs = mode_rollout_cost(torch_model, policy.costs[mode], state, 0.015, interacting, reference,
                                       policy.part)(inputs)
            assert torch.allclose(fused, theirs, rtol=1e-4, atol=1e-3)
            # the other mode's cost, a per-step reference or a cost of other terms keep the torch code
            other = policy.costs[REACHING if interacting else INTERACTING]
            assert policy.dynamics.fused_cost(state, inputs, 0.015, interacting, other, reference) is None
            per_step = Reference(reference.object_target, pose.expand(32, 17, 4, 4))
            assert policy.dynamics.fused_cost(state, inputs, 0.015, interacting, policy.costs[mode], per_step) is None


@pytest.mark.parametrize("robot_uid", ["mobile_panda_finger", "floating_finger"])
def test_native_resolved_rate_equals_the_numpy_one(robot_uid):
    from policies.ik_prior import ResolvedRatePrior

    env, base = make("AgentAware/OpenOven-v0", robot_uids=robot_uid, protocol="full")
    env.reset(seed=1)
    robot = RobotModel.from_agent(base.agent)
    prior = ResolvedRatePrior(robot)
    assert prior._native is not None
    generator = torch.Generator().manual_seed(0)
    q = base.agent.robot.get_qpos()[0].float() + 0.3 * torch.randn(50, robot.n, generator=generator)
    poses = robot.ee_pose(robot.chain.frames(q)).clone()
    poses[:, :3, 3] += 0.3 * torch.randn(50, 3, generator=generator)
    fast = prior.velocity(q, poses)
    one = prior.velocity(q[0], poses[0])  # one configuration, and one pose for many configurations
    many = prior.velocity(q, poses[0])
    prior._native = None  # the NumPy code
    assert torch.allclose(fast, prior.velocity(q, poses), atol=1e-5)
    assert torch.allclose(one, prior.velocity(q[0], poses[0]), atol=1e-5)
    assert torch.allclose(many, prior.velocity(q, poses[0]), atol=1e-5)


def _abstraction_case(features: int, seed: int):
    """A set-abstraction level with trained-looking LayerNorms, its inputs and structure (repeated neighbours in)."""
    from baselines.affordance import pointnet2

    torch.manual_seed(seed)
    level = pointnet2.SetAbstraction(96, 0.15, 16, [features, 32, 48])
    with torch.no_grad():
        for layer in level.mlp[1::3]:
            layer.weight.uniform_(0.5, 1.5), layer.bias.uniform_(-0.3, 0.3)
    xyz = torch.rand(2, 500, 3) * 2 - 1
    centroids, groups = level.structure(xyz)
    return level, xyz, (torch.randn(2, 500, features) if features else None), centroids, groups


def _abstraction_gradients(level, xyz, features, centroids, groups, dtype):
    """The pooled features of ``level`` and the gradients of a fixed weighting of them, in ``dtype``."""
    import copy

    level = copy.deepcopy(level).to(dtype)
    leaf = None if features is None else features.detach().to(dtype).clone().requires_grad_(True)
    _, pooled = level(xyz.to(dtype), leaf, centroids, groups)
    weights = torch.randn(pooled.shape, generator=torch.Generator().manual_seed(0)).to(dtype)
    (pooled * weights).sum().backward()
    grads = [parameter.grad for parameter in level.parameters()] + ([] if leaf is None else [leaf.grad])
    return pooled.detach().double(), [grad.double() for grad in grads]


@pytest.mark.parametrize("features", [0, 24])
def test_native_set_abstraction_trains_as_the_torch_modules(monkeypatch, features):
    """Values and every gradient against the torch modules in double precision, as the torch float code does.

    A ReLU input within rounding of zero may pass its gradient in one and not the other, so the gradients are held
    by their norm, the values entry by entry.
    """
    case = _abstraction_case(features, seed=6)
    ours = _abstraction_gradients(*case, torch.float32)
    monkeypatch.setattr(native, "library", lambda: None)  # the torch modules
    exact = _abstraction_gradients(*case, torch.float64)
    theirs = _abstraction_gradients(*case, torch.float32)
    assert bool((case[4] == case[4][..., :1]).sum(-1).gt(1).any())  # some centroids repeat a neighbour
    for pooled, grads in (ours, theirs):
        assert torch.allclose(pooled, exact[0], atol=2e-5, rtol=1e-5)
        for grad, reference in zip(grads, exact[1], strict=True):
            assert float((grad - reference).norm() / reference.norm()) < 1e-4
    assert len(ours[1]) == len(list(case[0].parameters())) + (1 if features else 0)  # the features' gradient too


def test_native_set_abstraction_reuses_its_saved_buffer_and_runs_backward_once():
    from baselines.affordance import pointnet2

    level, xyz, features, centroids, groups = _abstraction_case(24, seed=7)
    features.requires_grad_(True)
    size = native.abstraction_saved_floats(native.library(), groups.shape, pointnet2._packed(level)[0])
    _, pooled = level(xyz, features, centroids, groups)
    pooled.sum().backward(retain_graph=True)
    kept = pointnet2._SAVED.free[size][-1]  # given back by the backward pass
    _, again = level(xyz, features, centroids, groups)
    assert all(buffer is not kept for buffer in pointnet2._SAVED.free[size])  # taken again, not made anew
    again.sum().backward()
    assert any(buffer is kept for buffer in pointnet2._SAVED.free[size])
    with pytest.raises(RuntimeError, match="runs once"):
        pooled.sum().backward()


def test_native_set_abstraction_without_autograd_runs_only_within_fused_levels(monkeypatch):
    from baselines.affordance import pointnet2

    level, xyz, features, centroids, groups = _abstraction_case(24, seed=8)
    with torch.no_grad():
        default = level(xyz, features, centroids, groups)[1]
        with pointnet2.fused_levels():
            fused = level(xyz, features, centroids, groups)[1]
        monkeypatch.setattr(native, "abstraction_forward", None)  # outside it, the kernel is not called
        assert torch.equal(level(xyz, features, centroids, groups)[1], default)
    assert torch.allclose(fused, default, atol=2e-5, rtol=1e-5) and not torch.equal(fused, default)
