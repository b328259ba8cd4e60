"""PointNet++ (single-scale grouping) in plain PyTorch: per-point features of a point cloud.

No custom CUDA ops: farthest-point sampling is a loop over the samples with every
cloud of the batch updated at once, the ball query a masked sort. On the CPU both
run in native kernels (``policies.native``) where a C compiler builds them: the
same indices, without a thousand tensor operations per cloud. Shapes: B clouds,
N points, S sampled centroids, K neighbours per centroid, C channels, P query points.

Which points are sampled and grouped, and which coarse points each finer one reads,
depends on the coordinates alone: :meth:`PointNet2.structure` computes it once, so a
training loop over fixed clouds can keep it instead of sampling anew every epoch. The
propagation can be limited to P query points (``at``): the last level computes there and
each level before only at the points the next one reads, and the features there are the
same as in the full pass, for a fraction of its cost.

The layer sizes are Where2Act's segmentation backbone (the encoder the paper
takes): four set-abstraction levels (1024, 256, 64, 16 centroids; radii 0.1,
0.2, 0.4, 0.8 in a unit-sphere-normalized cloud), four feature-propagation
levels back to every input point.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from torch import nn

from policies import native


def farthest_point_sample(xyz: torch.Tensor, count: int) -> torch.Tensor:
    """Indices (B, count) of ``count`` points of ``xyz`` (B, N, 3), each the farthest from those before.

    The first is point 0, so the result is deterministic.
    """
    lib = native.library() if xyz.device.type == "cpu" and not xyz.requires_grad else None
    if lib is not None:
        return native.farthest_point_sample(lib, xyz, count)
    batch, n, _ = xyz.shape
    chosen = torch.zeros(batch, count, dtype=torch.long, device=xyz.device)
    nearest = torch.full((batch, n), torch.inf, dtype=xyz.dtype, device=xyz.device)
    latest = torch.zeros(batch, dtype=torch.long, device=xyz.device)
    rows = torch.arange(batch, device=xyz.device)
    for i in range(count):
        chosen[:, i] = latest
        distance = ((xyz - xyz[rows, latest][:, None]) ** 2).sum(-1)
        nearest = torch.minimum(nearest, distance)
        latest = nearest.argmax(-1)
    return chosen


def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radius: float, count: int) -> torch.Tensor:
    """Indices (B, S, count) of points of ``xyz`` (B, N, 3) within ``radius`` of each centre (B, S, 3).

    They are the first ``count`` in index order, repeated (the first of them) where fewer lie within. Each centre
    is one of the points, so none is empty.
    """
    lib = native.library() if xyz.device.type == "cpu" and not xyz.requires_grad else None
    if lib is not None:
        return native.ball_query(lib, xyz, centres, radius, count)
    n = xyz.shape[1]
    # exact distances (no matrix-product shortcut): whether a point lies within must not depend on the batch size
    distance = torch.cdist(centres, xyz, compute_mode="donot_use_mm_for_euclid_dist")  # (B, S, N)
    index = torch.arange(n, device=xyz.device).expand_as(distance)
    index = torch.where(distance <= radius, index, n)
    index = index.topk(min(count, n), dim=-1, largest=False).values  # the smallest indices: the first within
    first = index[..., :1].expand_as(index)
    return torch.where(index == n, first, index)


def _gather(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Values (B, N, C) at index (B, ...) -> (B, ..., C)."""
    batch = values.shape[0]
    flat = index.reshape(batch, -1)
    out = torch.gather(values, 1, flat[..., None].expand(-1, -1, values.shape[-1]))
    return out.reshape(*index.shape, values.shape[-1])


def _mlp(channels: Sequence[int]) -> nn.Sequential:
    layers = []
    for c_in, c_out in zip(channels[:-1], channels[1:], strict=True):
        # the ReLU in place: LayerNorm's backward keeps its input, not its output
        layers += [nn.Linear(c_in, c_out), nn.LayerNorm(c_out), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


def _shared_mlp(mlp: nn.Sequential, x: torch.Tensor, pool: bool) -> torch.Tensor:
    """``mlp`` (an :func:`_mlp`) on ``x`` (..., C_in) -> (..., C'), max-pooled over dim -2 when ``pool`` (..., C').

    Without autograd on the CPU, each layer is one matrix product and one native pass (its bias, LayerNorm and ReLU,
    and on the last layer the pooling): the modules' values without their full-size intermediate tensors.
    """
    lib = native.library() if x.device.type == "cpu" and not torch.is_grad_enabled() else None
    if lib is None:
        out = mlp(x)
        return out.amax(dim=-2) if pool else out  # amax: the max without the argmax that .max(dim) also computes
    rows, layers = x.reshape(-1, x.shape[-1]), list(mlp)
    for start in range(0, len(layers), 3):
        linear, norm = layers[start], layers[start + 1]
        group = x.shape[-2] if pool and start + 3 == len(layers) else 1
        rows = native.layer_norm_relu(lib, torch.mm(rows, linear.weight.t()), linear.bias, norm.weight, norm.bias,
                                      norm.eps, group)
    return rows.reshape(*x.shape[:-2 if pool else -1], -1)


class SetAbstraction(nn.Module):
    """Sample S centroids, group K neighbours within a radius, a shared MLP on (offset, feature), max-pool."""

    def __init__(self, centroids: int, radius: float, neighbours: int, channels: Sequence[int]):
        super().__init__()
        self.centroids, self.radius, self.neighbours = centroids, radius, neighbours
        self.mlp = _mlp([channels[0] + 3, *channels[1:]])

    def structure(self, xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Centroid indices (B, S) and neighbour indices (B, S, K) into ``xyz`` (B, N, 3)."""
        centroids = farthest_point_sample(xyz, min(self.centroids, xyz.shape[1]))
        return centroids, ball_query(xyz, _gather(xyz, centroids), self.radius, self.neighbours)

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None, centroids: torch.Tensor,
                group: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Centroids (B, S, 3) and their features (B, S, C') of one set-abstraction level.

        ``xyz`` (B, N, 3), ``features`` (B, N, C) or None, :meth:`structure` -> centroids (B, S, 3), their features
        (B, S, C'). Training on the CPU runs the level's native kernels (:class:`_NativeAbstraction`), and so does a
        pass without autograd within :func:`fused_levels`.
        """
        centres = _gather(xyz, centroids)
        fused = torch.is_grad_enabled() or _FUSED_WITHOUT_AUTOGRAD[-1]
        lib = native.library() if fused and xyz.device.type == "cpu" and not xyz.requires_grad else None
        if lib is not None and torch.is_grad_enabled():
            return centres, _NativeAbstraction.apply(lib, self, xyz, features, centroids, group, *self.mlp.parameters())
        if lib is not None:
            widths, params, eps = _packed(self)
            return centres, native.abstraction_forward(
                lib, native.as_f32(xyz), None if features is None else native.as_f32(features),
                centroids.long().contiguous(), group.long().contiguous(), self.radius, widths, params, eps, None)
        local = (_gather(xyz, group) - centres[:, :, None]) / self.radius
        grouped = local if features is None else torch.cat([local, _gather(features, group)], dim=-1)
        return centres, _shared_mlp(self.mlp, grouped, pool=True)


_FUSED_WITHOUT_AUTOGRAD = [False]


@contextlib.contextmanager
def fused_levels():
    """Within it, set-abstraction levels run their native forward kernel without autograd too, as training's do.

    Training's validation passes run so: the same values as the torch products within rounding, at a fraction of
    their cost. Inference outside it keeps the torch products (with the native LayerNorm pass), which the shipped
    agents' results were measured with.
    """
    _FUSED_WITHOUT_AUTOGRAD.append(True)
    try:
        yield
    finally:
        _FUSED_WITHOUT_AUTOGRAD.pop()


def _packed(abstraction: SetAbstraction) -> tuple[torch.Tensor, torch.Tensor, float]:
    """The kernels' widths (layers + 1) and packed parameters (per layer W^T, W, bias, gamma, beta), and eps."""
    layers = list(abstraction.mlp)
    linears, norms = layers[0::3], layers[1::3]
    widths = torch.tensor([linears[0].in_features, *(linear.out_features for linear in linears)], dtype=torch.int32)
    params = torch.cat([torch.cat([linear.weight.t().reshape(-1), linear.weight.reshape(-1), linear.bias,
                                   norm.weight, norm.bias]) for linear, norm in zip(linears, norms, strict=True)])
    return widths, params.detach().float().contiguous(), norms[0].eps


class _Buffers:
    """Float buffers by size, reused from one training step to the next.

    A training step's saved activations (hundreds of MB) would otherwise be fresh memory every step, and the kernel's
    first touch of fresh pages costs as much as the work in them.

    A buffer is taken for one forward pass and given back by its backward pass; one whose backward never runs is
    freed with its graph.
    """

    def __init__(self):
        self.free: dict[int, list[torch.Tensor]] = {}

    def take(self, size: int) -> torch.Tensor:
        kept = self.free.get(size)
        return kept.pop() if kept else torch.empty(size, dtype=torch.float32)

    def give(self, buffer: torch.Tensor) -> None:
        self.free.setdefault(buffer.numel(), []).append(buffer)


_SAVED = _Buffers()


class _NativeAbstraction(torch.autograd.Function):
    """A set-abstraction level's shared MLP and pooling in ``kernels.c`` (``abstraction_forward`` / ``_backward``).

    The values and gradients of :func:`_shared_mlp` on the grouped rows, within rounding, without the (B, S, K, C)
    grouped tensor and in one pass per layer over each tile of rows (the forward pass keeps what the backward reads).
    Inputs: the library, the :class:`SetAbstraction`, xyz (B, N, 3), features (B, N, C) or None, centroids (B, S),
    groups (B, S, K), then the MLP's parameters (as ``mlp.parameters()`` gives them) -> pooled features (B, S, C').
    """

    @staticmethod
    def forward(ctx, lib, abstraction, xyz, features, centroids, groups, *parameters):
        widths, params, eps = _packed(abstraction)
        xyz = native.as_f32(xyz)
        features = None if features is None else native.as_f32(features.detach())
        centroids, groups = centroids.long().contiguous(), groups.long().contiguous()
        saved = _SAVED.take(native.abstraction_saved_floats(lib, groups.shape, widths))
        pooled = native.abstraction_forward(lib, xyz, features, centroids, groups, abstraction.radius, widths, params,
                                            eps, saved)
        ctx.lib, ctx.radius, ctx.eps = lib, abstraction.radius, eps
        ctx.kept = (xyz, features, centroids, groups, widths, params, saved)
        return pooled

    @staticmethod
    def backward(ctx, dpooled):
        if ctx.kept is None:
            raise RuntimeError("the native set abstraction's backward runs once per forward (no retain_graph)")
        xyz, features, centroids, groups, widths, params, saved = ctx.kept
        ctx.kept = None
        sizes = [int(i) * int(o) + 3 * int(o) for i, o in zip(widths[:-1], widths[1:], strict=True)]
        grads = torch.zeros(sum(sizes), dtype=torch.float32)
        dfeatures = torch.zeros_like(features) if features is not None and ctx.needs_input_grad[3] else None
        native.abstraction_backward(ctx.lib, xyz, features, centroids, groups, ctx.radius, widths, params, ctx.eps,
                                    saved, dpooled, grads, dfeatures)
        _SAVED.give(saved)
        out = []
        for chunk, (i, o) in zip(grads.split(sizes), zip(widths[:-1].tolist(), widths[1:].tolist(), strict=True),
                                 strict=True):
            dwt, dbias, dgamma, dbeta = chunk.split([i * o, o, o, o])
            out += [dwt.reshape(i, o).t(), dbias, dgamma, dbeta]
        return (None, None, None, dfeatures, None, None, *out)


class FeaturePropagation(nn.Module):
    """Carry coarse features (B, S, C) to finer points by inverse-distance weights of the 3 nearest, then an MLP."""

    def __init__(self, channels: Sequence[int]):
        super().__init__()
        self.mlp = _mlp(channels)

    @staticmethod
    def structure(fine_xyz: torch.Tensor, coarse_xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Indices (B, N, 3) of each fine point's 3 nearest coarse points, and their weights (B, N, 3)."""
        distance, nearest = torch.cdist(fine_xyz, coarse_xyz).topk(min(3, coarse_xyz.shape[1]), dim=-1, largest=False)
        weight = 1.0 / distance.clamp_min(1e-8)
        return nearest, weight / weight.sum(-1, keepdim=True)

    def forward(self, fine_features, coarse_features, nearest, weight) -> torch.Tensor:
        """Fine features (B, N, C_f) or None, coarse features (B, S, C), :meth:`structure` -> (B, N, C')."""
        carried = (_gather(coarse_features, nearest) * weight[..., None]).sum(2)
        stacked = carried if fine_features is None else torch.cat([fine_features, carried], dim=-1)
        return _shared_mlp(self.mlp, stacked, pool=False)


@dataclass
class PointNet2Config:
    """Encoder sizes (defaults: Where2Act's backbone).

    Attributes:
        centroids, radii, neighbours: per set-abstraction level.
        sa_channels: per level, the MLP's output channels.
        fp_channels: per feature-propagation level (coarsest first), the MLP's output channels;
            the last is the per-point feature size F.
    """

    centroids: tuple[int, ...] = (1024, 256, 64, 16)
    radii: tuple[float, ...] = (0.1, 0.2, 0.4, 0.8)
    neighbours: tuple[int, ...] = (32, 32, 32, 32)
    sa_channels: tuple[tuple[int, ...], ...] = ((32, 32, 64), (64, 64, 128), (128, 128, 256), (256, 256, 512))
    fp_channels: tuple[tuple[int, ...], ...] = field(
        default_factory=lambda: ((256, 256), (256, 256), (256, 128), (128, 128, 128)))


class PointNet2(nn.Module):
    """Per-point features (B, N, F) of clouds (B, N, 3) (see the module docstring)."""

    def __init__(self, config: PointNet2Config | None = None):
        super().__init__()
        self.config = config = PointNet2Config() if config is None else config
        levels = len(config.centroids)
        if not (len(config.radii) == len(config.neighbours) == len(config.sa_channels) == len(config.fp_channels)
                == levels):
            raise ValueError(f"every per-level setting needs {levels} entries: {config}")
        widths = [0]
        self.abstractions = nn.ModuleList()
        for s, r, k, channels in zip(config.centroids, config.radii, config.neighbours, config.sa_channels,
                                     strict=True):
            self.abstractions.append(SetAbstraction(s, r, k, [widths[-1], *channels]))
            widths.append(channels[-1])
        self.propagations = nn.ModuleList()
        carried = widths[-1]
        for level, channels in enumerate(config.fp_channels):
            skip = widths[levels - 1 - level]  # the finer level's own features (none for the input points)
            self.propagations.append(FeaturePropagation([skip + carried, *channels]))
            carried = channels[-1]
        self.feature_size = carried

    def structure(self, xyz: torch.Tensor, at: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Everything a forward pass on clouds ``xyz`` (B, N, 3) takes from the coordinates alone, batch first.

        Batch first, so per-cloud entries stack into a batch's. Per set-abstraction level l, ``centroids{l}`` (B, S) and
        ``groups{l}`` (B, S, K). Per propagation level l, the fine points it computes features at, ``rows{l}`` (B, R)
        (indices into that level's points), and for each, its 3 nearest coarse points as ``nearest{l}`` (B, R, 3),
        indices into the rows the level before computed (for level 0 the coarsest points), and their
        ``weights{l}``. Without ``at`` every level computes at all of its points; with query points ``at`` (B, P) the
        last level computes there, and each level before it only at the coarse points the next one reads (3 per row,
        repeats kept) where they are fewer than the level's points, else at all of them.
        """
        structure, points = {}, [xyz]
        for level, abstraction in enumerate(self.abstractions):
            centroids, groups = abstraction.structure(points[-1])
            structure[f"centroids{level}"], structure[f"groups{level}"] = centroids, groups
            points.append(_gather(points[-1], centroids))
        last = len(self.propagations) - 1
        wanted = at  # the rows the level being built must compute, None for all its points
        for level in range(last, -1, -1):
            fine, coarse = points[last - level], points[last - level + 1]
            count = fine.shape[1]
            every = wanted is None or (level < last and wanted.shape[1] >= count)  # the last level: at ``at``, as asked
            rows = torch.arange(count, device=xyz.device).expand(len(xyz), count) if every else wanted
            batch = torch.arange(len(xyz), device=xyz.device)[:, None]
            nearest, weights = FeaturePropagation.structure(fine[batch, rows], coarse)
            (structure[f"rows{level}"], structure[f"nearest{level}"],
             structure[f"weights{level}"]) = rows, nearest, weights
            wanted = nearest.flatten(1)
            if level > 0 and wanted.shape[1] < coarse.shape[1]:  # the level before computes at these rows, in order
                structure[f"nearest{level}"] = torch.arange(wanted.shape[1], device=xyz.device).reshape(
                    1, *nearest.shape[1:]).expand_as(nearest)
        return structure

    def forward(self, xyz: torch.Tensor, structure: dict[str, torch.Tensor] | None = None,
                at: torch.Tensor | None = None) -> torch.Tensor:
        """Per-point features (B, N, F) of ``xyz`` (B, N, 3), or (B, P, F) at the query points ``at`` (B, P) only.

        ``structure``: :meth:`structure` of the same clouds (and ``at``), computed here when None.
        """
        if structure is None:
            with torch.no_grad():
                structure = self.structure(xyz, at)
        points, features = [xyz], [None]
        for level, abstraction in enumerate(self.abstractions):
            centres, pooled = abstraction(points[-1], features[-1], structure[f"centroids{level}"].long(),
                                          structure[f"groups{level}"].long())
            points.append(centres)
            features.append(pooled)
        carried = features[-1]
        for level, propagation in enumerate(self.propagations):
            # the last level's fine points are the input points, which have no features of their own
            skip = features[len(points) - 2 - level]
            skip = None if skip is None else _gather(skip, structure[f"rows{level}"].long())
            carried = propagation(skip, carried, structure[f"nearest{level}"].long(), structure[f"weights{level}"])
        return carried
