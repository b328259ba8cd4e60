"""Training the VAT-Mart networks: the pose module's loop and recipe on trajectory pairs.

Run by ``aae train --model vatmart``. The loop, schedule, early stopping, held-out objects,
checkpoints and resumption are :func:`baselines.affordance.train.train`'s; the samples are
:class:`~baselines.vatmart.dataset.TrajectoryDataset`'s hindsight-labelled pairs, the
losses :func:`baselines.vatmart.network.losses`, and the validation ROC-AUC is the
trajectory scorer's (``val_scorer_auc``).
"""

from __future__ import annotations

from baselines.affordance.train import ModelKind
from baselines.vatmart.dataset import TrajectoryDataset, to_trajectory_batch
from baselines.vatmart.network import VatMartNetwork, losses, network_from_config

VATMART = ModelKind(
    "vatmart", VatMartNetwork, network_from_config, TrajectoryDataset, to_trajectory_batch, losses, "scorer",
    title="VAT-Mart-style networks",
    card_notes=(
        "A trajectory proposal (a conditional VAE over the start orientation and 4 waypoint offsets), a trajectory "
        "scorer and per-point actionability, on this suite's PointNet++ encoder, conditioned on the signed task (one "
        "checkpoint opens and closes). The `vat_mart` agent executes the most actionable point's best-scored of 100 "
        "proposals open loop; its success is judged by VAT-Mart's 15%-of-task rule (the `vatmart` protocol).",
        "Where it departs from VAT-Mart (Wu et al., ICLR 2022): a finger hooks or pushes where VAT-Mart's gripper "
        "grasps and pulls; training trajectories are sampled around the known articulation (70%) or uniformly (30%) "
        "where VAT-Mart explores with reinforcement learning and a curiosity bonus; the data's gripper is this "
        "suite's floating finger, and the full robot executes the trajectory at test time. The validation ROC-AUC "
        "below is the trajectory scorer's (`scorer_auc`), on hindsight-labelled pairs of held-out objects.",
    ))
"""The VAT-Mart networks as a training kind."""
