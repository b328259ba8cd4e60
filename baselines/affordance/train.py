"""Training the pose module (paper appendix, "Network training").

Adam (learning rate 1e-4), batches of 10, the learning rate cut by 0.2 when the
validation loss has not improved by 2% for 5 epochs (down to 1e-6), and training
stopped when it has not improved by 5% for 12 epochs (both measured against the last
epoch that improved by that much, as ReduceLROnPlateau does). Validation holds out whole
objects and keeps their natural share of successes; its affordance loss weighs successes and
failures half each, as on the paper's balanced dataset. Besides its losses, each epoch
reports the affordance head's validation ROC-AUC (recorded pose against reward). Every
epoch appends a row to ``log.csv``, writes the same scalars as TensorBoard events under
``tensorboard/`` and saves ``last.pt``; the best validation epoch is ``best.pt``, without the optimizer's and the
schedule's state (:data:`RESUME_ONLY`: a third of ``last.pt``'s size, where a run's state is committed). Checkpoints
hold tensors and plain values only, so ``torch.load(path, weights_only=True)`` reads them,
with the network's config and the data's provenance (each collection's shard checksums).
Training resumes from ``last.pt`` when one is there, with the settings it was started with
(only ``max_epochs`` may change) and on the episodes it was started with, though a collection
still under way has added more since.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch.nn import functional

from agent_aware_envs.numerics import numerics
from baselines.affordance.config import MODEL_KINDS, TrainConfig
from baselines.affordance.dataset import PoseDataset, WithStructure, split_objects, to_batch
from baselines.affordance.metrics import roc_auc
from baselines.affordance.network import AffordanceNetwork, losses, network_from_config
from baselines.affordance.pointnet2 import fused_levels

# what runs from before a setting did, where that is not its default
BEFORE_SETTING = {"validation_loss": "natural"}


@dataclass
class EarlyStopping:
    """Stops after ``patience`` epochs without a relative improvement of ``threshold``.

    The bar is the loss of the last epoch that cleared it, as ReduceLROnPlateau keeps its own: a run of small gains
    that each miss the threshold still adds up to an improvement, instead of each small gain raising the bar.

    Attributes:
        patience, threshold: the paper's 12 epochs and 5%.
        reference: the loss of the last improving epoch (inf before the first).
        stale: epochs since it.
    """

    patience: int
    threshold: float
    reference: float = math.inf
    stale: int = 0

    def step(self, loss: float) -> None:
        """Count one epoch's validation ``loss``."""
        if loss < self.reference * (1 - self.threshold):
            self.reference, self.stale = loss, 0
        else:
            self.stale += 1

    @property
    def done(self) -> bool:
        """Whether ``patience`` epochs in a row have passed without an improvement."""
        return self.stale >= self.patience


@dataclass(frozen=True)
class ModelKind:
    """What a training run trains: its network, its samples and its losses.

    Attributes:
        name: as checkpoints record it.
        network: builds the network from its config (None: the defaults).
        from_config: builds it from a checkpoint's ``network`` entry.
        dataset: the sample set, built as ``dataset(data, points, balance=..., seed=..., episodes=..., label=...)``.
        to_batch: a collated batch of samples as the losses' batch.
        losses: ``losses(network, batch, generator)`` -> (terms, logits of the labelled samples).
        scored: the loss term (a binary cross-entropy) whose logits the validation ROC-AUC scores; ``balanced``
            validation weighs its successes and failures half each.
        title: what its model card calls the shipped networks.
        card_notes: paragraphs its model card adds after the title (how the networks are used, departures).
    """

    name: str
    network: Callable
    from_config: Callable
    dataset: Callable
    to_batch: Callable
    losses: Callable
    scored: str
    title: str = "Pose-module checkpoint"
    card_notes: tuple[str, ...] = ()


POSE_MODULE = ModelKind("pose_module", AffordanceNetwork, network_from_config, PoseDataset, to_batch, losses,
                        "affordance")
"""The paper's pose module: labels are the recorded rewards."""

def model_kind(name: str) -> ModelKind:
    """The training kind ``name`` (a key of :data:`~baselines.affordance.config.MODEL_KINDS`)."""
    import importlib

    if name not in MODEL_KINDS:
        raise ValueError(f"no model kind {name!r}; the kinds are {sorted(MODEL_KINDS)}")
    module, attribute = MODEL_KINDS[name].split(":")
    return getattr(importlib.import_module(module), attribute)


def _epoch(kind: ModelKind, network, loader, optimizer, generator, balanced: bool = False) -> dict[str, float]:
    """One pass over ``loader``: the mean losses, stepping ``optimizer`` unless None.

    A pass without one (validation) also gives ``{scored}_auc``, the ROC-AUC of the scored head's logits of the
    samples against their labels (for the pose module, each recorded pose against its reward), and with
    ``balanced`` that term (and the total) weighs successes and failures half each.
    """
    totals, count, scores, labels = {}, 0, [], []
    for samples in loader:
        batch = kind.to_batch(samples)
        terms, logit = kind.losses(network, batch, generator)
        label = samples["reward"] > 0.5
        if optimizer is not None:
            optimizer.zero_grad()
            terms["total"].backward()
            optimizer.step()
        else:
            scores.append(logit)
            labels.append(label)
        for key, value in terms.items():
            totals[key] = totals.get(key, 0.0) + float(value.detach()) * len(label)
        count += len(label)
    means = {key: value / max(count, 1) for key, value in totals.items()}
    if optimizer is None:
        scores, labels = torch.cat(scores), torch.cat(labels)
        means[f"{kind.scored}_auc"] = roc_auc(scores, labels)
        if balanced and 0 < int(labels.sum()) < len(labels):  # with one class there is nothing to weigh
            each = functional.binary_cross_entropy_with_logits(scores, labels.float(), reduction="none")
            weighed = 0.5 * float(each[labels].mean() + each[~labels].mean())
            means["total"] += weighed - means[kind.scored]
            means[kind.scored] = weighed
    return means


def completed_settings(settings: dict) -> dict:
    """A run's TrainConfig fields (as a dict), with the ones it lacks filled in.

    A lacking field (a run from before the field) is set at what such runs did: the default, or
    :data:`BEFORE_SETTING`'s value.
    """
    return {**dataclasses.asdict(TrainConfig()), **BEFORE_SETTING, **settings}


def changed_settings(settings: dict, reference: dict) -> dict:
    """{field: (value in ``settings``, value in ``reference``)} for the TrainConfig fields that differ.

    Both are given as dicts (see :func:`completed_settings`); the epoch cap is left aside (it bounds a run, it is not
    its recipe).
    """
    settings = completed_settings(settings)
    return {key: (settings[key], value) for key, value in reference.items()
            if key != "max_epochs" and settings[key] != value}


RESUME_ONLY = ("optimizer", "schedule")
"""What only ``last.pt`` keeps: the state a resumed run needs and a released or gated checkpoint does not."""


def without_resume_state(checkpoint: dict) -> dict:
    """``checkpoint`` without :data:`RESUME_ONLY`: what ``best.pt`` holds."""
    return {key: value for key, value in checkpoint.items() if key not in RESUME_ONLY}


def resumable_state(out: str | Path, config: TrainConfig) -> dict | None:
    """The checkpoint ``out/last.pt`` that training into ``out`` with ``config`` resumes from (None before one).

    Raises ValueError where the run was started with other settings: a resumed run keeps its recipe, and only
    ``max_epochs`` may change.
    """
    last = Path(out) / "last.pt"
    if not last.exists():
        return None
    state = torch.load(last, weights_only=True)
    changed = changed_settings(state["training"], dataclasses.asdict(config))
    if changed:
        differences = "; ".join(f"{key} {here} here, {there} there" for key, (there, here) in changed.items())
        raise ValueError(f"{last} was trained with other settings ({differences}): resume it with its own, "
                         "or train into a new folder")
    return state


def resumed_episodes(data, state: dict) -> dict[str, int]:
    """Per dataset of ``data``, the episodes that the run of checkpoint ``state`` was started on.

    A collection may have grown since; a resumed run keeps its training and validation sets. Raises ValueError
    where ``data`` names other datasets than the run's.
    """
    read = {directory: taken["episodes"] for directory, taken in _by_path(state["provenance"]).items()}
    if set(read) != {Path(directory).resolve() for directory in data}:
        raise ValueError(f"the run was trained on {sorted(state['provenance'])}, not {sorted(map(str, data))}: "
                         "resume it with its own --data, or train into a new folder")
    return {str(Path(directory)): read[Path(directory).resolve()] for directory in data}


def _by_path(provenance: dict) -> dict:
    """``provenance`` keyed by each dataset's resolved path (a run may name its data relative or absolute)."""
    return {Path(directory).resolve(): taken for directory, taken in provenance.items()}


def _run_numerics(state: dict | None) -> list[dict]:
    """The numerics of the run's processes (as JSON): a resumed run's before it, and this process's where new."""
    here = numerics().as_json()
    before = list(state.get("numerics", [])) if state else []
    return before if here in before else [*before, here]


def train(data, out: str | Path, config: TrainConfig | None = None, network_config=None, quiet: bool = False,
          kind: ModelKind = POSE_MODULE) -> dict:
    """Train a ``kind`` network on the datasets ``data`` (folders) into ``out``.

    Returns the last epoch's row and the best. ``network_config``: the network's sizes (its kind's config; None:
    the defaults).
    """
    config = TrainConfig() if config is None else config
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    last = out / "last.pt"
    state = resumable_state(out, config)
    torch.manual_seed(config.seed)
    episodes = resumed_episodes(data, state) if state else config.data_episodes or None
    everything = kind.dataset(data, config.points, balance=None, seed=config.seed, episodes=episodes,
                              label=config.label)
    if state and _by_path(everything.provenance) != _by_path(state["provenance"]):
        raise ValueError(f"{last} was trained on other records than {data} now holds in its first episodes "
                         "(a shard's checksum differs): train into a new folder")
    training_objects, validation_objects = split_objects(everything.objects, config.validation, config.seed)
    training = everything.subset(training_objects, config.balance_by if config.balance else None, config.seed,
                                 config.max_training_samples)
    # validation keeps its natural share of successes: its loss and ROC-AUC speak of real episodes
    validation = everything.subset(validation_objects, None, config.seed + 1)
    if len(training) == 0 or len(validation) == 0:
        raise ValueError(f"{data}: {len(training)} training and {len(validation)} validation samples after balancing "
                         "(training needs both classes; validation at least one object)")
    network = kind.from_config(state["network"]) if state else kind.network(network_config)
    optimizer = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    schedule = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimizer, factor=config.plateau_factor, patience=config.plateau_patience, threshold=config.plateau_threshold,
        min_lr=config.min_learning_rate)
    stopping = EarlyStopping(config.stop_patience, config.stop_threshold)
    epoch, best = 0, math.inf
    if state:
        network.load_state_dict(state["weights"])
        optimizer.load_state_dict(state["optimizer"])
        schedule.load_state_dict(state["schedule"])
        epoch, best = state["epoch"], state["best"]
        stopping.reference, stopping.stale = state["reference"], state["stale"]
    generator = torch.Generator().manual_seed(config.seed + epoch)
    samples = dict(training=len(training), validation=len(validation),
                   validation_successes=sum(r["reward"] > 0.5 for r in validation.records))
    # the samples' clouds are fixed, so their sampling and grouping are computed once, not every epoch
    training, validation = WithStructure(training, network.encoder), WithStructure(validation, network.encoder)
    loader = torch.utils.data.DataLoader(training, batch_size=config.batch_size, shuffle=True,
                                         generator=torch.Generator().manual_seed(config.seed + epoch))
    checking = torch.utils.data.DataLoader(validation, batch_size=config.batch_size)
    # a resumed run drops events past the checkpoint's epoch (written after it by a killed run)
    from torch.utils.tensorboard import SummaryWriter

    board = SummaryWriter(str(out / "tensorboard"), purge_step=epoch + 1 if state else None)
    # what decided the numbers: the first run's, and each resumed run's that differs
    run_numerics = _run_numerics(state)
    row = {}
    while epoch < config.max_epochs and not stopping.done:
        start = time.perf_counter()
        network.train()
        trained = _epoch(kind, network, loader, optimizer, generator)
        network.eval()
        with torch.no_grad(), fused_levels():
            checked = _epoch(kind, network, checking, None, torch.Generator().manual_seed(config.seed),
                             balanced=config.validation_loss == "balanced")
        epoch += 1
        schedule.step(checked["total"])
        stopping.step(checked["total"])
        row = dict(epoch=epoch, **{f"train_{k}": v for k, v in trained.items()},
                   **{f"val_{k}": v for k, v in checked.items()}, learning_rate=optimizer.param_groups[0]["lr"],
                   seconds=time.perf_counter() - start)
        checkpoint = dict(weights=network.state_dict(), optimizer=optimizer.state_dict(),
                          schedule=schedule.state_dict(), epoch=epoch, best=min(best, checked["total"]),
                          reference=stopping.reference, stale=stopping.stale,
                          network=dataclasses.asdict(network.config), training=dataclasses.asdict(config),
                          kind=kind.name, provenance=everything.provenance, samples=samples,
                          metrics=row, numerics=run_numerics)
        if checked["total"] < best:
            best = checked["total"]
            torch.save(without_resume_state(checkpoint), out / "best.pt")
        torch.save(checkpoint, last)
        with open(out / "log.csv", "a", newline="") as log:
            writer = csv.DictWriter(log, fieldnames=list(row))
            if log.tell() == 0:
                writer.writeheader()
            writer.writerow(row)
        for key, value in row.items():
            if key != "epoch":
                board.add_scalar(key.replace("train_", "train/").replace("val_", "validation/"), value, epoch)
        board.flush()
        if not quiet:
            print(f"epoch {epoch}: train {trained['total']:.4f}, validation {checked['total']:.4f}, "
                  f"lr {row['learning_rate']:.1e}, {row['seconds']:.0f} s", flush=True)
    board.close()
    return dict(last=row, best=best, epochs=epoch)
