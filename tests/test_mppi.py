"""MPPI on toy systems, no simulator: it reaches goals, respects bounds, and is seeded."""

from __future__ import annotations

import pytest
import torch

from policies.mppi import MPPI, MPPIConfig

GOAL = torch.tensor([1.0, -0.5])


def _integrator_cost(start: torch.Tensor, step_s: float):
    """Rollout cost of a 2-D single integrator x' = u: squared distance to GOAL summed over the horizon."""

    def cost(samples: torch.Tensor) -> torch.Tensor:  # (K, T, 2) -> (K,)
        states = start + torch.cumsum(samples * step_s, dim=1)
        return ((states - GOAL) ** 2).sum(-1).sum(-1) + 1e-3 * (samples**2).sum(-1).sum(-1)

    return cost


def _closed_loop(config: MPPIConfig, seconds: float = 3.0, control_dt: float = 0.02):
    mppi = MPPI(config, lower=[-1.0, -1.0], upper=[1.0, 1.0])
    state = torch.zeros(2)
    commands = []
    for _ in range(round(seconds / control_dt)):
        mppi.optimize(_integrator_cost(state, config.step_s))
        command = mppi.command.clone()
        commands.append(command)
        state = state + command * control_dt
        mppi.advance(control_dt)
    return state, torch.stack(commands)


@pytest.mark.parametrize("num_samples", [12, 256])
def test_mppi_drives_an_integrator_to_its_goal(num_samples):
    config = MPPIConfig(num_samples=num_samples, noise_variance=0.25, seed=1)
    state, commands = _closed_loop(config)
    assert torch.linalg.norm(state - GOAL) < 0.05
    assert bool((commands.abs() <= 1.0 + 1e-6).all())


def test_same_seed_same_commands_different_seed_different():
    config = MPPIConfig(noise_variance=0.25, seed=3)
    _, first = _closed_loop(config, seconds=0.4)
    _, second = _closed_loop(config, seconds=0.4)
    _, other = _closed_loop(MPPIConfig(noise_variance=0.25, seed=4), seconds=0.4)
    assert torch.equal(first, second) and not torch.equal(first, other)


def test_samples_hold_nominal_cached_and_noise_within_bounds():
    config = MPPIConfig(num_samples=10, caching_factor=0.3, noise_variance=4.0, seed=0)
    mppi = MPPI(config, lower=[-0.5, -0.5], upper=[0.5, 0.5])
    mppi.optimize(_integrator_cost(torch.zeros(2), config.step_s))
    samples = mppi.sample()
    assert samples.shape == (10, config.num_steps, 2) and mppi.num_cached == 3
    assert torch.equal(samples[0], mppi.nominal)
    assert torch.equal(samples[1:4], mppi.cached.clamp(-0.5, 0.5))
    assert bool((samples.abs() <= 0.5).all())


def test_weights_follow_the_normalized_exponential():
    config = MPPIConfig(num_samples=4, caching_factor=0.0, temperature=10.0, smoothing_window=1, noise_variance=1.0)
    mppi = MPPI(config, lower=[-10.0], upper=[10.0])
    captured = {}
    costs = torch.tensor([0.0, 1.0, 2.0, 4.0])

    def rollout(samples):
        captured["samples"] = samples
        return costs

    nominal = mppi.optimize(rollout)
    weights = torch.exp(-10.0 * (costs - 0.0) / 4.0)
    expected = (weights[:, None, None] * captured["samples"]).sum(0) / weights.sum()
    assert torch.allclose(nominal, expected, atol=1e-6)


def test_advance_shifts_the_nominal_in_time():
    config = MPPIConfig(num_samples=2, step_s=0.1, horizon_s=0.5, smoothing_window=1, noise_variance=0.0)
    mppi = MPPI(config, lower=[-10.0], upper=[10.0])
    mppi.nominal = torch.arange(5.0)[:, None]
    mppi.advance(0.15)
    assert torch.allclose(mppi.nominal[:, 0], torch.tensor([1.5, 2.5, 3.5, 4.0, 4.0]))


def test_bad_configuration_is_rejected():
    with pytest.raises(ValueError, match="lower <= upper"):
        MPPI(MPPIConfig(noise_variance=0.1), lower=[1.0], upper=[0.0])
    with pytest.raises(ValueError, match="noise_variance must be one value or 1"):
        MPPI(MPPIConfig(), lower=[0.0], upper=[1.0])  # the default has 10 variances
    with pytest.raises(ValueError, match="num_samples"):
        MPPI(MPPIConfig(num_samples=1, noise_variance=0.1), lower=[0.0], upper=[1.0])
    mppi = MPPI(MPPIConfig(noise_variance=0.1), lower=[0.0], upper=[1.0])
    with pytest.raises(ValueError, match="rollout cost must have shape"):
        mppi.optimize(lambda samples: torch.zeros(3))
