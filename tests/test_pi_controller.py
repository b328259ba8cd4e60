"""The PI controller's native sub-step against its NumPy definition (Pinocchio's inverse dynamics)."""

from __future__ import annotations

import numpy as np
import pytest

from agent_aware_envs.robots import pi_controller
from tests.conftest import make, zero_action

pytestmark = pytest.mark.skipif(pi_controller.library() is None, reason="no C compiler builds the PI kernel")
ROBOTS = ["mobile_panda_finger", "floating_finger"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_native_inverse_dynamics_equals_pinocchio(robot):
    env, base = make(robot_uids=robot)
    env.reset(seed=0)
    controller = base.agent.controller
    ints, doubles = controller._model
    pinocchio = controller._models[0]
    n = controller._n
    rng = np.random.default_rng(0)
    for _ in range(100):
        q, qd, qdd = rng.uniform(-2.0, 2.0, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-5.0, 5.0, n)
        expected = pinocchio.compute_inverse_dynamics(q, qd, qdd)
        tau = np.zeros(n)
        pi_controller.library().joint_forces(*(array.ctypes.data for array in (ints, doubles, q, qd, qdd, tau)))
        # the model's float32 poses and inertias bound the agreement
        np.testing.assert_allclose(tau, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())
    env.close()


@pytest.mark.parametrize("robot", ROBOTS)
def test_native_substep_equals_the_numpy_one(robot):
    env, base = make(robot_uids=robot)
    env.reset(seed=0)
    controller = base.agent.controller
    assert controller._kernel is not None
    rng = np.random.default_rng(1)
    low, high = base.single_action_space.low, base.single_action_space.high
    saturated = 0
    for trial in range(60):
        # moderate and very wide velocity errors, so that both the free and the scaled (effort-limited) branch run
        spread = 1.0 if trial % 2 else 100.0
        controller._u_next[:] = rng.uniform(low, high)
        controller._measured[:] = rng.uniform(-1.5, 1.5, controller._measured.shape)
        controller._measured[:, 1] *= spread
        start = controller._state.copy()
        controller._kernel()
        native_state, native_tau = controller._state.copy(), controller._tau.copy()
        controller._state[:] = start
        controller._numpy_torques()
        np.testing.assert_allclose(native_state, controller._state, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(native_tau, controller._tau, rtol=1e-4, atol=1e-4)
        saturated += bool((np.abs(controller._tau) >= controller._effort * (1 - 1e-6)).any())
    assert 0 < saturated < 60
    env.close()


def test_without_a_compiler_the_numpy_substep_runs(monkeypatch):
    monkeypatch.setattr(pi_controller, "library", lambda: None)
    env, base = make()
    env.reset(seed=0)
    assert base.agent.controller._kernel is None
    for _ in range(5):
        env.step(zero_action(base))
    assert np.isfinite(base.agent.robot.get_qpos().numpy()).all()
    env.close()
