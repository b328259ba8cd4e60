"""VAT-Mart's perception networks on this suite's PointNet++ encoder (Wu et al., ICLR 2022, Section 4.2).

Shapes: B clouds of N points; per-point features F; C = F + 4 (feature, point, task); a trajectory vector has
D = 6 + 6K entries (the start orientation's first two columns, then K waypoint offsets of translation (3, in the
normalized cloud's units) and rotation vector (3)); latent size Z.

* trajectory proposal: a conditional VAE. Its encoder maps (context, trajectory) to a Gaussian over z; its decoder
  maps (context, z ~ N(0, I)) to a trajectory;
* trajectory scorer: the success logit of (context, trajectory): whether the trajectory from this point achieves the
  task within VAT-Mart's 15%;
* actionability a(p, f_p, task) in [0, 1]: trained toward the mean of the top 5 scorer values over 100 decoded
  proposals at the point, with no gradient into the decoder or the scorer.

The task enters as the signed task distance over the joint's range, as the pose module's does.

Losses: for the proposal, the L1 error of the decoded trajectory against the recorded one plus ``kl_weight`` times
the KL divergence, on positive samples; binary cross-entropy for the scorer; L1 for the actionability.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn
from torch.nn import functional

from baselines.affordance.network import encoder_from_config, mlp_head
from baselines.affordance.pointnet2 import PointNet2, PointNet2Config
from baselines.vatmart.trajectory import WAYPOINTS

TRAJECTORY_SIZE = 6 + 6 * WAYPOINTS
"""D: a trajectory vector's entries."""


@dataclass
class VatMartConfig:
    """Network sizes and loss weights.

    Attributes:
        encoder: the PointNet++ sizes.
        hidden: width of the heads' hidden layers (two per head).
        latent: Z, the proposal's latent size.
        kl_weight: weight of the proposal's KL divergence.
        proposals: decoded trajectories per point for the actionability target (VAT-Mart: 100).
        top: how many of their best scores the target averages (VAT-Mart: 5).
    """

    encoder: PointNet2Config = field(default_factory=PointNet2Config)
    hidden: int = 128
    latent: int = 32
    kl_weight: float = 0.01
    proposals: int = 100
    top: int = 5


def orientation_from_columns(columns: torch.Tensor) -> torch.Tensor:
    """Rotations (..., 3, 3) from their first two columns (..., 6), made orthonormal (Gram-Schmidt)."""
    x = functional.normalize(columns[..., :3], dim=-1)
    y = functional.normalize(columns[..., 3:] - (x * columns[..., 3:]).sum(-1, keepdim=True) * x, dim=-1)
    return torch.stack([x, y, torch.cross(x, y, dim=-1)], dim=-1)


class VatMartNetwork(nn.Module):
    """Encoder + trajectory proposal (cVAE), trajectory scorer and actionability heads (see the module docstring)."""

    def __init__(self, config: VatMartConfig | None = None):
        super().__init__()
        self.config = config = VatMartConfig() if config is None else config
        self.encoder = PointNet2(config.encoder)
        c, h, d, z = self.encoder.feature_size + 4, config.hidden, TRAJECTORY_SIZE, config.latent
        self.proposal_encoder = mlp_head([c + d, h, h, 2 * z])
        self.proposal_decoder = mlp_head([c + z, h, h, d])
        self.scorer = mlp_head([c + d, h, h, 1])
        self.actionability = mlp_head([c, h, h, 1])

    def context(self, xyz: torch.Tensor, index: torch.Tensor, task: torch.Tensor,
                structure: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """Contexts (B, P, C) at points ``index`` (B, P) of normalized clouds ``xyz`` (B, N, 3) for tasks (B,)."""
        rows = torch.arange(len(index), device=index.device)[:, None]
        features = self.encoder(xyz, structure, index)
        return torch.cat([features, xyz[rows, index], task[:, None, None].expand(*index.shape, 1)], dim=-1)

    def encode(self, context: torch.Tensor, trajectory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The proposal's posterior mean and log-variance (..., Z) of trajectories (..., D) at contexts (..., C)."""
        mean, log_variance = self.proposal_encoder(torch.cat([context, trajectory], dim=-1)).chunk(2, dim=-1)
        return mean, log_variance.clamp(-10.0, 10.0)

    def decode(self, context: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """Trajectories (..., D) from contexts (..., C) and latents (..., Z)."""
        return self.proposal_decoder(torch.cat([context, latent], dim=-1))

    def score_logit(self, context: torch.Tensor, trajectory: torch.Tensor) -> torch.Tensor:
        """Success logits (...) of trajectories (..., D) at contexts (..., C)."""
        return self.scorer(torch.cat([context, trajectory], dim=-1))[..., 0]

    def actionability_score(self, context: torch.Tensor) -> torch.Tensor:
        """Actionability in [0, 1] (...) of contexts (..., C)."""
        return torch.sigmoid(self.actionability(context)[..., 0])

    def propose(self, context: torch.Tensor, count: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``count`` decoded trajectories (..., count, D) per context (..., C), z drawn from N(0, I)."""
        latent = torch.randn(*context.shape[:-1], count, self.config.latent, generator=generator,
                             device=context.device)
        return self.decode(context[..., None, :].expand(*context.shape[:-1], count, -1), latent)

    def actionability_target(self, context: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The mean of the top ``top`` scores (...) of ``proposals`` decoded trajectories at each context (..., C)."""
        with torch.no_grad():
            proposals = self.propose(context, self.config.proposals, generator)
            repeated = context[..., None, :].expand(*proposals.shape[:-1], context.shape[-1])
            scores = torch.sigmoid(self.score_logit(repeated, proposals))
            return scores.topk(self.config.top, dim=-1).values.mean(-1)


@dataclass
class TrajectoryBatch:
    """Training samples: one (trajectory, task) pair each.

    Attributes:
        xyz: (B, N, 3) unit-sphere-normalized object clouds, the contact point first.
        trajectory: (B, D) trajectory vectors (translations in the normalized cloud's units).
        task: (B,) the task the pair asks for (signed, over the joint's range).
        label: (B,) 1 where the trajectory achieves that task within 15%.
        structure: the encoder's precomputed structure of ``xyz`` at point 0, if any.
    """

    xyz: torch.Tensor
    trajectory: torch.Tensor
    task: torch.Tensor
    label: torch.Tensor
    structure: dict[str, torch.Tensor] | None = None


def losses(network: VatMartNetwork, batch: TrajectoryBatch,
           generator: torch.Generator | None = None) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """The losses (scalars) of a batch and their sum ``total``, and the scorer's logits (B,) of its pairs."""
    point = torch.zeros(len(batch.xyz), 1, dtype=torch.long, device=batch.xyz.device)
    context = network.context(batch.xyz, point, batch.task, batch.structure)[:, 0]
    logit = network.score_logit(context, batch.trajectory)
    scorer = functional.binary_cross_entropy_with_logits(logit, batch.label.float())
    positive = batch.label > 0.5
    if bool(positive.any()):
        mean, log_variance = network.encode(context[positive], batch.trajectory[positive])
        noise = torch.randn(mean.shape, generator=generator, device=mean.device)
        decoded = network.decode(context[positive], mean + noise * (0.5 * log_variance).exp())
        reconstruction = (decoded - batch.trajectory[positive]).abs().mean()
        kl = (-0.5 * (1 + log_variance - mean**2 - log_variance.exp()).sum(-1)).mean()
    else:
        reconstruction = kl = logit.sum() * 0.0
    target = network.actionability_target(context, generator)
    actionability = (network.actionability_score(context) - target).abs().mean()
    total = scorer + reconstruction + network.config.kl_weight * kl + actionability
    return dict(scorer=scorer, reconstruction=reconstruction, kl=kl, actionability=actionability, total=total), logit


def network_from_config(values: dict) -> VatMartNetwork:
    """The network a checkpoint's ``network`` entry describes."""
    return VatMartNetwork(VatMartConfig(**{**values, "encoder": encoder_from_config(values["encoder"])}))
