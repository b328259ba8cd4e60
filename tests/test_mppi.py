"""MPPI on toy systems, no simulator: it reaches goals, respects bounds, and is seeded."""

from __future__ import annotations

import math

import pytest
import torch

from policies import native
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


def test_knot_noise_is_piecewise_linear_between_knots():
    config = MPPIConfig(num_samples=4, caching_factor=0.0, step_s=0.01, horizon_s=1.0, noise_interval_s=0.25,
                        noise_variance=1.0)
    mppi = MPPI(config, lower=[-10.0], upper=[10.0])
    noise = mppi.sample()[1:, :, 0]  # the nominal is zero, so these are the perturbations (3, 100)
    curvature = noise.diff(n=2, dim=1).abs() > 1e-5
    # 100 steps over 0.99 s at 0.25 s knots: 5 knots, 3 interior kinks per sample, each showing in at most
    # two second differences (a knot falls between grid points)
    assert int(curvature.sum(1).max()) <= 6
    white = MPPI(MPPIConfig(num_samples=4, caching_factor=0.0, step_s=0.01, noise_variance=1.0), [-10.0], [10.0])
    assert int((white.sample()[1:, :, 0].diff(n=2, dim=1).abs() > 1e-5).sum(1).min()) > 90


def test_candidates_are_scored_with_the_samples():
    config = MPPIConfig(num_samples=6, caching_factor=0.0, smoothing_window=1, noise_variance=1e-4)
    mppi = MPPI(config, lower=[-1.0, -1.0], upper=[1.0, 1.0])
    good = torch.tensor([1.0, -0.5]).expand(1, config.num_steps, 2)
    samples = mppi.sample(good)
    assert torch.equal(samples[1], good[0])
    nominal = mppi.optimize(_integrator_cost(torch.zeros(2), config.step_s), good)
    # the candidate heads straight for the goal; the noise around zero does not: it takes the weight
    assert torch.allclose(nominal[0], torch.tensor([1.0, -0.5]), atol=0.05)
    with pytest.raises(ValueError, match="candidates must have shape"):
        mppi.sample(torch.zeros(1, 3, 2))
    with pytest.raises(ValueError, match="leave no room"):
        mppi.sample(torch.zeros(6, config.num_steps, 2))


def test_median_spread_keeps_an_outlier_from_flattening_the_weights():
    costs = torch.tensor([0.0, 1.0, 2.0, 1000.0])
    weights = {}
    for spread in ("range", "median"):
        config = MPPIConfig(num_samples=4, caching_factor=0.0, smoothing_window=1, noise_variance=1.0,
                            weight_spread=spread)
        mppi = MPPI(config, lower=[-10.0], upper=[10.0])
        captured = {}

        def rollout(samples, captured=captured):
            captured["samples"] = samples
            return costs

        nominal = mppi.optimize(rollout)
        top = costs.max() if spread == "range" else costs.median()
        w = torch.exp(-10.0 * costs / top)
        assert torch.allclose(nominal, (w[:, None, None] * captured["samples"]).sum(0) / w.sum(), atol=1e-5)
        weights[spread] = w / w.sum()
    # with the range, samples 0..2 weigh nearly alike; with the median the best one dominates
    assert float(weights["range"][2] / weights["range"][0]) > 0.9
    assert float(weights["median"][2] / weights["median"][0]) < 1e-3
    with pytest.raises(ValueError, match="unknown weight_spread"):
        MPPI(MPPIConfig(weight_spread="mean", noise_variance=0.1), lower=[0.0], upper=[1.0])


@pytest.mark.skipif(native.library() is None, reason="no C compiler builds the native kernels")
@pytest.mark.parametrize("config", [
    MPPIConfig(noise_variance=0.25),
    MPPIConfig(noise_variance=0.25, noise_interval_s=0.1),
    MPPIConfig(noise_variance=0.25, caching_factor=0.0),
], ids=["paper", "knots", "uncached"])
def test_native_sampling_draws_what_the_torch_code_does(config):
    """The sampling kernel against the torch code from the same generator: white noise to the bit, knots to rounding."""
    bounds = ([-1.0] * 3, [1.0] * 3)
    fast, reference = MPPI(config, *bounds), MPPI(config, *bounds, use_native=False)
    assert fast._native is not None and reference._native is None
    goal = torch.tensor([0.9, -0.4, 0.2])
    candidates = goal.expand(2, config.num_steps, 3)

    def cost(samples):
        return ((samples - goal) ** 2).sum((1, 2))

    for step in range(8):
        given = candidates if step % 2 else None
        reference.generator.set_state(fast.generator.get_state())
        ours, theirs = fast.sample(given), reference.sample(given)
        if config.noise_interval_s == config.step_s:
            assert torch.equal(ours, theirs)
        else:
            assert torch.allclose(ours, theirs, atol=1e-6)
        assert torch.equal(fast.generator.get_state(), reference.generator.get_state())  # one draw each
        fast.optimize(cost, given)
        fast.advance(0.02)
        reference.nominal, reference.cached = fast.nominal.clone(), fast.cached.clone()


@pytest.mark.skipif(native.library() is None, reason="no C compiler builds the native kernels")
@pytest.mark.parametrize("config", [
    MPPIConfig(noise_variance=0.25),
    MPPIConfig(num_samples=64, noise_variance=0.25, weight_spread="median", smoothing_window=1),
    MPPIConfig(num_samples=7, noise_variance=0.25, weight_spread="median", caching_factor=0.0),
], ids=["paper", "median-unsmoothed", "odd-uncached"])
def test_native_weighting_and_shift_compute_what_the_torch_code_does(config):
    """From the same samples and costs: the weighted mean, the cache, the cleaned costs and the time shift."""
    bounds = ([-1.0] * 3, [1.0] * 3)
    fast, reference = MPPI(config, *bounds), MPPI(config, *bounds, use_native=False)
    generator = torch.Generator().manual_seed(2)
    for step in range(6):
        reference.nominal, reference.cached = fast.nominal.clone(), fast.cached.clone()
        reference.generator.set_state(fast.generator.get_state())
        costs = torch.rand(config.num_samples, generator=generator) * 10.0
        if step == 2:  # a NaN and infinities: NaN and +inf cost the most, -inf the least
            costs[2], costs[4], costs[5] = math.nan, math.inf, -math.inf
        seen = {}

        def rollout(samples, seen=seen, costs=costs):
            seen[len(seen)] = samples
            return costs

        fast.optimize(rollout)
        reference.optimize(rollout)
        assert torch.equal(seen[0], seen[1])  # the sampling is the same to the bit
        assert torch.equal(fast.last_costs, reference.last_costs)
        assert torch.allclose(fast.nominal, reference.nominal, atol=1e-6)
        assert fast.cached.shape == reference.cached.shape == (fast.num_cached, config.num_steps, 3)
        if step != 2:  # torch's order among equal costs (two NaN-or-infinite ones) is its own
            assert torch.equal(fast.cached, reference.cached)
        else:  # the kernel's: the lower index first
            cheapest = [int(k) for k in torch.argsort(fast.last_costs, stable=True)[: fast.num_cached]]
            assert torch.equal(fast.cached, seen[0][cheapest])
        reference.nominal, reference.cached = fast.nominal.clone(), fast.cached.clone()
        elapsed = (0.02, 0.0175, 0.9)[step % 3]  # whole, fractional and past the horizon's end (held)
        fast.advance(elapsed)
        reference.advance(elapsed)
        assert torch.allclose(fast.nominal, reference.nominal, atol=1e-6)
        assert torch.allclose(fast.cached, reference.cached, atol=1e-6)
