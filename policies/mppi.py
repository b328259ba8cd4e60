"""Model predictive path integral (MPPI) control over input sequences, in batched PyTorch.

Shapes: K samples, T steps, n_u inputs. One ``optimize`` call

1. draws K input sequences (K, T, n_u): the nominal sequence itself, the best
   sequences of the previous call shifted in time (``caching_factor`` of K), any
   candidates the caller supplies (e.g. a feedback law's), and Gaussian
   perturbations of the nominal sequence for the rest (white, or drawn at coarser
   knots and interpolated);
2. clips them to the input bounds and hands them to a rollout-cost function
   (K, T, n_u) -> (K,) that simulates and scores them (the model is not MPPI's
   business: see ``policies.dynamics``);
3. weights the samples by w_k = exp(-h (J_k - J_min) / (J_max - J_min)),
   normalized to sum 1 (h is the temperature; the normalization makes h
   independent of the cost's scale; optionally J_median replaces J_max);
4. sets the nominal sequence to the weighted mean, smoothed along time by a
   centred moving average, and returns it.

``advance(elapsed_s)`` shifts the nominal and cached sequences by the time that
passed, so the next call starts warm.

On the CPU in float32, steps 1-2 (after the draw), 3-4 and the shift run as native
kernels (``policies.native``): at the paper's K = 12 the dozens of small tensor
operations around the rollouts cost more than the arithmetic. The torch code here
defines what they compute; white-noise samples are the same to the bit, the
weighted mean and the shift to rounding (``tests/test_mppi.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from policies import native

WEIGHT_SPREADS = ("range", "median")


@dataclass
class MPPIConfig:
    """MPPI settings; defaults are the paper's (its original controller's) values.

    Attributes:
        num_samples: K, rollouts per iteration (paper: 12).
        horizon_s: look-ahead time (s) (paper: 1 s).
        step_s: time step of the input sequence (s) (paper: 0.015 s).
        temperature: h in the exponential weighting (paper: 10).
        caching_factor: fraction of K filled by the previous iteration's best
            sequences, shifted in time (paper: 0.3).
        noise_variance: per-input variance of the Gaussian perturbation, one value
            or one per input; None is the paper's: 0.05 on the first three (base or
            translation) inputs, 0.25 on the rest.
        noise_interval_s: perturbations are drawn every this many seconds and
            interpolated linearly in between; ``step_s`` gives white noise (the
            paper). White noise over 67 steps averages out to almost nothing, so
            samples barely differ in where they take the robot; coarser knots make
            each sample a distinct sustained motion.
        weight_spread: the denominator of the weighting: "range" (J_max - J_min,
            the paper) or "median" (J_median - J_min), which keeps a few colliding
            outliers from flattening the weights of all the others.
        smoothing_window: length (steps) of the moving average applied to the
            weighted sequence; 1 disables smoothing.
        seed: seed of the sampling generator.
    """

    num_samples: int = 12
    horizon_s: float = 1.0
    step_s: float = 0.015
    temperature: float = 10.0
    caching_factor: float = 0.3
    noise_variance: float | Sequence[float] | None = None
    noise_interval_s: float = 0.015
    weight_spread: str = "range"
    smoothing_window: int = 5
    seed: int = 0

    @property
    def num_steps(self) -> int:
        """T, the number of input steps in the horizon."""
        return max(1, round(self.horizon_s / self.step_s))


class MPPI:
    """Sampling-based optimizer of an input sequence (see the module docstring).

    Args:
        config: the settings.
        lower, upper: (n_u,) input bounds.
        dtype: tensor dtype.
        use_native: the native kernels where they apply (float32; a C compiler); False runs the torch code.
    """

    def __init__(self, config: MPPIConfig, lower: Sequence[float], upper: Sequence[float],
                 dtype: torch.dtype = torch.float32, use_native: bool = True):
        self.config = config
        self.lower = torch.as_tensor(lower, dtype=dtype)
        self.upper = torch.as_tensor(upper, dtype=dtype)
        self.n_u = self.lower.numel()
        if self.upper.shape != self.lower.shape or bool((self.upper < self.lower).any()):
            raise ValueError(f"input bounds must have one shape and lower <= upper, got {lower} and {upper}")
        # None: the paper's split, 0.05 on the three base (or translation) inputs and 0.25 on the rest
        paper = [0.05] * 3 + [0.25] * (self.n_u - 3)
        variance = torch.as_tensor(paper if config.noise_variance is None else config.noise_variance, dtype=dtype)
        if variance.numel() not in (1, self.n_u) or bool((variance < 0).any()):
            raise ValueError(f"noise_variance must be one value or {self.n_u} non-negative values, "
                             f"got {config.noise_variance}")
        self.noise_std = variance.expand(self.n_u).sqrt().contiguous()
        if config.weight_spread not in WEIGHT_SPREADS:
            raise ValueError(f"unknown weight_spread {config.weight_spread!r}; valid: {list(WEIGHT_SPREADS)}")
        if config.noise_interval_s <= 0:
            raise ValueError(f"noise_interval_s must be positive, got {config.noise_interval_s}")
        if config.num_samples < 2:
            raise ValueError(f"num_samples must be at least 2, got {config.num_samples}")
        self.dtype = dtype
        T = config.num_steps
        knots = max(2, round((T - 1) * config.step_s / config.noise_interval_s) + 1)
        # (T, knots): row t holds the weights of the knots at step t (linear, the ends on the first and last step);
        # None where every step has a knot of its own (white noise)
        self._interpolation = None if knots >= T else torch.nn.functional.interpolate(
            torch.eye(knots, dtype=dtype)[None], size=T, mode="linear", align_corners=True)[0].T.contiguous()
        self._shift: tuple | None = None  # advance's interpolation for its last elapsed time
        window = config.smoothing_window
        # (T, T): the moving average over the window, the sequence's ends repeated beyond them
        self._smoothing = None
        if window > 1:
            offsets = torch.arange(window) - window // 2
            rows = torch.arange(T)[:, None]
            smoothing = torch.zeros(T, T, dtype=torch.float64)
            smoothing.index_put_((rows.expand(-1, window), (rows + offsets).clamp(0, T - 1)),
                                 torch.full((T, window), 1.0 / window, dtype=torch.float64), accumulate=True)
            self._smoothing = smoothing.to(dtype)
        self.generator = torch.Generator()
        self._native = native.library() if use_native and dtype == torch.float32 else None
        # the sampling kernel's per-element rows (T, n_u): its loops run over whole sequences
        self._native_rows = None if self._native is None else [
            row.expand(self.config.num_steps, self.n_u).contiguous()
            for row in (self.noise_std, self.lower, self.upper)]
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget the nominal and cached sequences; reseed the sampler (``seed`` or the config's)."""
        self.generator.manual_seed(self.config.seed if seed is None else seed)
        T = self.config.num_steps
        self.nominal = torch.zeros(T, self.n_u, dtype=self.dtype).clamp(self.lower, self.upper)
        self.cached = torch.empty(0, T, self.n_u, dtype=self.dtype)
        self.last_costs = torch.empty(0, dtype=self.dtype)

    @property
    def num_cached(self) -> int:
        """Number of best sequences kept for the next step: ``caching_factor`` of K, at most K - 1."""
        return min(int(round(self.config.caching_factor * self.config.num_samples)), self.config.num_samples - 1)

    def sample(self, candidates: torch.Tensor | None = None) -> torch.Tensor:
        """Candidate sequences (K, T, n_u), clipped to the bounds.

        They are the nominal, the cached best, ``candidates`` (E, T, n_u) from elsewhere (e.g. a feedback law), and
        perturbations of the nominal for the rest.
        """
        K, T = self.config.num_samples, self.config.num_steps
        cached = self.cached[: self.num_cached]
        extra = 0 if candidates is None else candidates.shape[0]
        if candidates is not None and candidates.shape[1:] != (T, self.n_u):
            raise ValueError(f"candidates must have shape (E, {T}, {self.n_u}), got {tuple(candidates.shape)}")
        fixed = 1 + cached.shape[0] + extra
        n_noisy = K - fixed
        if n_noisy < 1:
            raise ValueError(f"{extra} candidates leave no room for perturbed samples among K = {K}")
        if self._native is not None:
            return self._native_sample(cached, candidates, n_noisy)
        # filled in place: at K = 256 each pass over (K, T, n_u) costs as much as a tenth of the rollouts
        samples = torch.empty(K, T, self.n_u, dtype=self.dtype)
        samples[0] = self.nominal
        samples[1 : 1 + cached.shape[0]] = cached
        if candidates is not None:
            samples[1 + cached.shape[0] : fixed] = candidates
        noisy = samples[fixed:]
        if self._interpolation is None:  # white noise
            torch.randn(n_noisy, T, self.n_u, generator=self.generator, dtype=self.dtype, out=noisy)
            noisy.mul_(self.noise_std)
        else:  # drawn at the knots, interpolated linearly over T
            knots = self._interpolation.shape[1]
            noise = torch.randn(n_noisy, knots, self.n_u, generator=self.generator, dtype=self.dtype) * self.noise_std
            torch.matmul(self._interpolation, noise, out=noisy)
        noisy += self.nominal
        return samples.clamp_(self.lower, self.upper)

    def _native_sample(self, cached: torch.Tensor, candidates: torch.Tensor | None, n_noisy: int) -> torch.Tensor:
        """:meth:`sample` by ``kernels.c: mppi_sample``, from the same draw of the generator."""
        K, T = self.config.num_samples, self.config.num_steps
        knots = 0 if self._interpolation is None else self._interpolation.shape[1]
        noise = torch.randn(n_noisy, knots or T, self.n_u, generator=self.generator, dtype=self.dtype)
        nominal, cached = native.as_f32(self.nominal), native.as_f32(cached)
        candidates = None if candidates is None else native.as_f32(candidates)
        samples = torch.empty(K, T, self.n_u, dtype=self.dtype)
        self._native.mppi_sample(
            K, T, self.n_u, nominal.data_ptr(), cached.shape[0], cached.data_ptr(),
            0 if candidates is None else candidates.shape[0], None if candidates is None else candidates.data_ptr(),
            noise.data_ptr(), knots, None if self._interpolation is None else self._interpolation.data_ptr(),
            *(row.data_ptr() for row in self._native_rows), samples.data_ptr())
        return samples

    def optimize(self, rollout_cost: Callable[[torch.Tensor], torch.Tensor],
                 candidates: torch.Tensor | None = None) -> torch.Tensor:
        """One MPPI iteration; returns the new nominal sequence (T, n_u).

        ``rollout_cost``: (K, T, n_u) -> (K,); ``candidates``: optional (E, T, n_u) sequences scored
        alongside the samples (see :meth:`sample`).
        """
        samples = self.sample(candidates)
        costs = rollout_cost(samples)
        if costs.shape != (samples.shape[0],):
            raise ValueError(f"rollout cost must have shape ({samples.shape[0]},), got {tuple(costs.shape)}")
        if self._native is not None:
            return self._native_update(samples, costs)
        costs = torch.nan_to_num(costs.to(self.dtype), nan=torch.finfo(self.dtype).max)
        top = costs.max() if self.config.weight_spread == "range" else costs.median()
        spread = max(float(top - costs.min()), 1e-9)
        # exp(-h (J - J_min) / spread) normalized: a softmax, which is blind to the shift by J_min
        weights = torch.softmax(costs * (-self.config.temperature / spread), dim=0)
        mean = (weights @ samples.reshape(samples.shape[0], -1)).reshape(samples.shape[1:])
        self.nominal = self._smooth(mean).clamp(self.lower, self.upper)
        order = torch.argsort(costs)
        self.cached = samples[order[: self.num_cached]]
        self.last_costs = costs
        return self.nominal

    def _native_update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        """Steps 3-4 of :meth:`optimize` by ``kernels.c: mppi_update``."""
        K, T = samples.shape[:2]
        costs = native.as_f32(costs)
        clean = torch.empty(K, dtype=self.dtype)
        nominal = torch.empty(T, self.n_u, dtype=self.dtype)
        cached = torch.empty(self.num_cached, T, self.n_u, dtype=self.dtype)
        self._native.mppi_update(
            K, T, self.n_u, samples.data_ptr(), costs.data_ptr(), self.config.temperature,
            int(self.config.weight_spread == "median"), None if self._smoothing is None else self._smoothing.data_ptr(),
            self.lower.data_ptr(), self.upper.data_ptr(), self.num_cached, clean.data_ptr(), nominal.data_ptr(),
            cached.data_ptr())
        self.nominal, self.cached, self.last_costs = nominal, cached, clean
        return nominal

    def _smooth(self, sequence: torch.Tensor) -> torch.Tensor:
        """The centred moving average of ``sequence`` (T, n_u) along time, the ends padded with the end values."""
        return sequence if self._smoothing is None else self._smoothing @ sequence

    def advance(self, elapsed_s: float) -> None:
        """Shift the nominal and cached sequences forward by ``elapsed_s`` (linear interpolation, end held)."""
        T = self.config.num_steps
        if self._shift is None or self._shift[0] != elapsed_s:  # kept: a policy advances by one control step each time
            step = self.config.step_s
            position = ((torch.arange(T, dtype=torch.float64) * step + elapsed_s) / step).clamp(0, T - 1)
            below = position.floor().long()
            frac = position - below
            # (T, T): row t interpolates the old sequence at t + elapsed_s / step_s
            above = (below + 1).clamp(max=T - 1)
            shift = torch.zeros(T, T, dtype=torch.float64)
            shift[torch.arange(T), below] += 1 - frac
            shift[torch.arange(T), above] += frac
            shift = shift.to(self.dtype)
            if self._native is None:
                self._shift = (elapsed_s, shift)
            else:  # the kernel's two taps per row; where the end is held (above == below) the first has all the weight
                taps = torch.stack([below, above], 1)
                weights = shift.gather(1, taps) * torch.stack([torch.ones(T), (above != below).to(self.dtype)], 1)
                self._shift = (elapsed_s, (taps.to(torch.int32).contiguous(), weights.contiguous()))
        if self._native is None:
            shift = self._shift[1]
            self.nominal = shift @ self.nominal
            self.cached = shift @ self.cached
            return
        taps, weights = self._shift[1]
        for name in ("nominal", "cached"):
            sequences = native.as_f32(getattr(self, name))
            shifted = torch.empty_like(sequences)
            rows = 1 if sequences.dim() == 2 else sequences.shape[0]
            self._native.mppi_shift(rows, T, self.n_u, taps.data_ptr(), weights.data_ptr(), sequences.data_ptr(),
                                    shifted.data_ptr())
            setattr(self, name, shifted)

    @property
    def command(self) -> torch.Tensor:
        """The input to apply now: the first step of the nominal sequence (n_u,)."""
        return self.nominal[0]
