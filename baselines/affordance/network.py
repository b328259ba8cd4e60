"""The pose module (paper Section IV-A, Fig. 3): a PointNet++ encoder and three MLP heads.

Shapes: B clouds of N points; per-point features F; M orientation samples.

* actionability alpha(p, f_p, o*) in [0, 1]: how likely an interaction at point p succeeds,
  over the orientations the proposal head gives;
* orientation proposal Q(p, f_p, o*, z), z ~ N(0, I_10): a unit quaternion (w, x, y, z) of the
  finger frame (its z axis the finger);
* affordance A(p, R, f_p, o*): the success logit of the pose (p, R).

The task o* enters as the signed task distance (o* - o) / range of the joint, in [-1, 1]
(positive opens), so one input serves revolute and prismatic joints. Clouds are centred
and scaled to the unit sphere before the encoder (the encoder's radii assume it); a
pose's point is moved the same way.

Losses (paper): binary cross-entropy on A against the recorded reward; for Q, one minus
the cosine similarity of the predicted and recorded quaternions (up to sign: q and -q
are one rotation), on successful samples; L1 of alpha against the mean sigmoid(A) of M
proposals of Q at the same point, with no gradient into A or Q.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn
from torch.nn import functional

from baselines.affordance.pointnet2 import PointNet2, PointNet2Config

NOISE_SIZE = 10


def normalize_cloud(xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Clouds (B, N, 3) centred and scaled into the unit sphere, with the centre (B, 3) and scale (B,) used."""
    centre = xyz.mean(1)
    scale = (xyz - centre[:, None]).norm(dim=-1).amax(-1).clamp_min(1e-6)
    return (xyz - centre[:, None]) / scale[:, None, None], centre, scale


def mlp_head(sizes) -> nn.Sequential:
    """An MLP through the layer ``sizes`` (input, hidden..., output), LeakyReLU between its layers."""
    layers = []
    for c_in, c_out in zip(sizes[:-2], sizes[1:-1], strict=True):
        layers += [nn.Linear(c_in, c_out), nn.LeakyReLU(0.01)]
    return nn.Sequential(*layers, nn.Linear(sizes[-2], sizes[-1]))


@dataclass
class AffordanceConfig:
    """Network sizes.

    Attributes:
        encoder: the PointNet++ sizes.
        hidden: width of the heads' hidden layers (two per head).
        proposals: M, orientation samples per point for the actionability target.
    """

    encoder: PointNet2Config = field(default_factory=PointNet2Config)
    hidden: int = 128
    proposals: int = 16


class AffordanceNetwork(nn.Module):
    """Encoder + actionability, orientation-proposal and affordance heads (see the module docstring)."""

    def __init__(self, config: AffordanceConfig | None = None):
        super().__init__()
        self.config = config = AffordanceConfig() if config is None else config
        self.encoder = PointNet2(config.encoder)
        f, h = self.encoder.feature_size, config.hidden
        # inputs: feature, point (3), task (1) [, noise (10)] [, quaternion (4)]
        self.actionability = mlp_head([f + 4, h, h, 1])
        self.orientation = mlp_head([f + 4 + NOISE_SIZE, h, h, 4])
        self.affordance = mlp_head([f + 4 + 4, h, h, 1])

    def features(self, xyz: torch.Tensor, structure: dict[str, torch.Tensor] | None = None,
                 at: torch.Tensor | None = None) -> torch.Tensor:
        """Per-point features (B, N, F) of unit-sphere-normalized clouds (B, N, 3), or (B, P, F) at ``at`` (B, P) only.

        ``structure``: the encoder's precomputed :meth:`~PointNet2.structure`, if any.
        """
        return self.encoder(xyz, structure, at)

    def propose_orientations(self, context: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Unit quaternions (..., 4) from contexts (..., F + 4) (feature, point, task) and noise (..., 10)."""
        return functional.normalize(self.orientation(torch.cat([context, noise], dim=-1)), dim=-1)

    def affordance_logit(self, context: torch.Tensor, quaternion: torch.Tensor) -> torch.Tensor:
        """Success logits (...) of poses: contexts (..., F + 4), quaternions (..., 4)."""
        return self.affordance(torch.cat([context, quaternion], dim=-1))[..., 0]

    def actionability_score(self, context: torch.Tensor) -> torch.Tensor:
        """Actionability in [0, 1] (...) of contexts (..., F + 4)."""
        return torch.sigmoid(self.actionability(context)[..., 0])


def point_context(network: AffordanceNetwork, xyz: torch.Tensor, index: torch.Tensor, task: torch.Tensor,
                  structure: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
    """Contexts (B, P, F + 4) (feature, point, task) at points ``index`` (B, P) of normalized clouds ``xyz`` (B, N, 3).

    The tasks are (B,); the encoder's features are computed at those points only.
    """
    rows = torch.arange(len(index), device=index.device)[:, None]
    features = network.features(xyz, structure, at=index)
    return torch.cat([features, xyz[rows, index], task[:, None, None].expand(*index.shape, 1)], dim=-1)


@dataclass
class Batch:
    """Training samples: one interaction each.

    Attributes:
        xyz: (B, N, 3) unit-sphere-normalized object clouds.
        point: (B,) index of the interaction point in its cloud.
        quaternion: (B, 4) the finger frame's orientation (w, x, y, z).
        task: (B,) signed task distance (o* - o) / joint range.
        reward: (B,) 1 where the interaction moved the object > 5 deg toward the target.
        structure: the encoder's :meth:`~baselines.affordance.pointnet2.PointNet2.structure` of ``xyz`` with
            ``at = point[:, None]``, when precomputed.
    """

    xyz: torch.Tensor
    point: torch.Tensor
    quaternion: torch.Tensor
    task: torch.Tensor
    reward: torch.Tensor
    structure: dict[str, torch.Tensor] | None = None


def losses(network: AffordanceNetwork, batch: Batch,
           generator: torch.Generator | None = None) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """The three losses (scalars) of a batch and their sum ``total``, and the affordance logits (B,).

    The losses are those of the module docstring; the logits are of the recorded poses (what a validation ROC-AUC
    scores, so it needs no second pass).
    """
    context = point_context(network, batch.xyz, batch.point[:, None], batch.task, batch.structure)[:, 0]  # (B, F + 4)
    logit = network.affordance_logit(context, batch.quaternion)
    affordance = functional.binary_cross_entropy_with_logits(logit, batch.reward.float())
    noise = torch.randn(len(context), NOISE_SIZE, generator=generator, device=context.device)
    proposed = network.propose_orientations(context, noise)
    similarity = (proposed * batch.quaternion).sum(-1).abs()  # q and -q: one rotation
    success = batch.reward > 0.5
    orientation = (1.0 - similarity[success]).mean() if bool(success.any()) else similarity.sum() * 0.0
    m = network.config.proposals
    with torch.no_grad():
        samples = torch.randn(len(context), m, NOISE_SIZE, generator=generator, device=context.device)
        repeated = context[:, None].expand(-1, m, -1)
        target = torch.sigmoid(network.affordance_logit(repeated,
                                                        network.propose_orientations(repeated, samples))).mean(1)
    actionability = (network.actionability_score(context) - target).abs().mean()
    return dict(affordance=affordance, orientation=orientation, actionability=actionability,
                total=affordance + orientation + actionability), logit


def encoder_from_config(values: dict) -> PointNet2Config:
    """The encoder sizes a checkpoint's ``network["encoder"]`` entry describes (its lists back to tuples)."""
    return PointNet2Config(**{k: tuple(tuple(x) if isinstance(x, list) else x for x in v) for k, v in values.items()})


def network_from_config(values: dict) -> AffordanceNetwork:
    """The network a checkpoint's ``network`` entry describes."""
    return AffordanceNetwork(AffordanceConfig(encoder=encoder_from_config(values["encoder"]), hidden=values["hidden"],
                                              proposals=values["proposals"]))
