"""Training the VAT-Mart networks: the pose module's loop and recipe (``aae train --model vatmart``) on trajectory pairs.

The loop, schedule, early stopping, held-out objects, checkpoints and resumption are
:func:`baselines.affordance.train.train`'s; the samples are
:class:`~baselines.vatmart.dataset.TrajectoryDataset`'s hindsight-labelled pairs, the
losses :func:`baselines.vatmart.network.losses`, and the validation ROC-AUC is the
trajectory scorer's (``val_scorer_auc``).
"""

from __future__ import annotations

from baselines.affordance.train import ModelKind
from baselines.vatmart.dataset import TrajectoryDataset, to_trajectory_batch
from baselines.vatmart.network import VatMartNetwork, losses, network_from_config

VATMART = ModelKind("vatmart", VatMartNetwork, network_from_config, TrajectoryDataset, to_trajectory_batch, losses,
                    "scorer")
"""The VAT-Mart networks as a training kind."""
