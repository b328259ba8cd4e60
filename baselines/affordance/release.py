"""Shipped pose-module checkpoints and their model cards.

A training run (``aae train``) leaves ``best.pt`` with optimizer state; :func:`release`
keeps what inference needs (weights, network config) plus the run's record (training
config, data provenance and counts, metrics) in ``NAME.pt``, and writes ``NAME.md``: the model
card, built from the run's files and the collections it read, so every number in it
is a measured one. The agents find their checkpoints here by name:
``{agent}-{task}.pt`` in :data:`CHECKPOINT_DIR`.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import shlex
import sys
from pathlib import Path

import numpy as np
import torch

from baselines.affordance.collect import Collection
from baselines.affordance.config import TrainConfig
from baselines.affordance.dataset import object_key, split_objects
from baselines.affordance.inference import CHECKPOINT_DIR
from baselines.affordance.train import EarlyStopping, changed_settings, completed_settings


def record_command(run: str | Path, argv: list[str] | None = None) -> None:
    """Append the command line that trains into ``run`` to ``run/commands.txt`` (the card quotes it)."""
    run = Path(run)
    run.mkdir(parents=True, exist_ok=True)
    words = ["aae", *(sys.argv[1:] if argv is None else argv)]
    with open(run / "commands.txt", "a") as handle:
        handle.write(shlex.join(words) + "\n")


def _collection_summary(directory: Path, provenance: dict) -> dict:
    """Counts over the episodes of a dataset a checkpoint was trained on (checksums as recorded at training time)."""
    collection = Collection.open(directory)
    manifest = collection._manifest()
    lines = []
    for name, digest in provenance["shards"].items():
        if manifest.get(name, {}).get("sha256") != digest:
            raise ValueError(f"{directory / 'records' / name} changed since training (checksum differs)")
        lines += collection.records(int(name[len("shard-"):-len(".jsonl")]))
    lines = lines[:provenance["episodes"]]
    timed = [line["wall_s"] for line in lines if "wall_s" in line]
    rewards = np.array([line["reward"] for line in lines])
    refused = sum(1 for line in lines if line.get("precheck"))
    return dict(settings=dataclasses.asdict(collection.config), episodes=len(lines), successes=int(rewards.sum()),
                reached=sum(bool(line["reached"]) for line in lines), refused=refused, seconds=float(sum(timed)),
                timed=len(timed), objects=[object_key(json.dumps(line["params"])) for line in lines], rewards=rewards)


def stop_reason(last: dict) -> str:
    """Why the run whose newest checkpoint is ``last`` (its ``last.pt``) ended.

    The reason is early stopping, the epoch cap, or neither, when it was released before it finished.
    """
    training, stale = last["training"], last["stale"]
    if EarlyStopping(training["stop_patience"], training["stop_threshold"], stale=stale).done:
        return "stopped by early stopping"
    if last["epoch"] >= training["max_epochs"]:
        return f"stopped by the {training['max_epochs']}-epoch cap"
    return (f"not finished: released after {stale} epochs without a {training['stop_threshold']:.0%} improvement, "
            f"of the {training['stop_patience']} that stop it")


def _validation_successes(collections: dict[str, dict], training: dict) -> tuple[int, int]:
    """(episodes, successes) of the objects the run held out.

    The run's split is redone from the episodes' objects: the checkpoint keeps the counts of samples, not of the
    successes among them, which an AUC is read against.
    """
    objects = [key for c in collections.values() for key in c["objects"]]
    rewards = np.concatenate([c["rewards"] for c in collections.values()])
    _, held = split_objects(sorted(set(objects)), training["validation"], training["seed"])
    mask = np.array([key in held for key in objects])
    return int(mask.sum()), int(rewards[mask].sum())


def _collect_command(directory: Path, settings: dict) -> str:
    words = ["aae", "collect", "--task", settings["task"], "--robot", settings["robot"], "--episodes",
             str(settings["episodes"]), "--seed", str(settings["seed"]), "--shard-size", str(settings["shard_size"]),
             "--precheck", settings["precheck"], "--out", str(directory)]
    return shlex.join(words)


def release(run: str | Path, name: str, directory: str | Path | None = None) -> tuple[Path, Path]:
    """Ship the best epoch of training run ``run`` as ``NAME.pt`` with its model card ``NAME.md``; returns both paths.

    Both go into ``directory`` (default :data:`CHECKPOINT_DIR`).
    """
    run = Path(run)
    directory = Path(CHECKPOINT_DIR if directory is None else directory)
    directory.mkdir(parents=True, exist_ok=True)
    best = torch.load(run / "best.pt", weights_only=True)
    shipped = {key: best[key] for key in ("weights", "network", "training", "provenance", "samples", "metrics", "epoch")}
    with open(run / "log.csv") as handle:
        log = list(csv.DictReader(handle))
    last = torch.load(run / "last.pt", weights_only=True)
    shipped["run"] = dict(epochs=len(log), train_seconds=sum(float(row["seconds"]) for row in log),
                          stopped=stop_reason(last))
    collections = {path: _collection_summary(Path(path), entry) for path, entry in best["provenance"].items()}
    shipped["data"] = {path: dict(episodes=c["episodes"], successes=c["successes"]) for path, c in collections.items()}
    checkpoint = directory / f"{name}.pt"
    torch.save(shipped, checkpoint)
    card = directory / f"{name}.md"
    held_out = _validation_successes(collections, shipped["training"])
    if held_out[0] != shipped["samples"]["validation"]:
        raise ValueError(f"{run}: the data's held-out objects hold {held_out[0]} episodes, the run validated on "
                         f"{shipped['samples']['validation']}")
    card.write_text(model_card(name, shipped, collections, log, run, held_out[1]))
    return checkpoint, card


def recipe_deviations(training: dict) -> str:
    """Where a run's training settings differ from the paper's recipe (the TrainConfig defaults), in words."""
    changed = [f"{key} {value:g} (paper {paper:g})" if isinstance(paper, float) else f"{key} {value} (paper {paper})"
               for key, (value, paper) in changed_settings(training, dataclasses.asdict(TrainConfig())).items()]
    return "differs from the paper's recipe in: " + ", ".join(changed) if changed else "the paper's recipe"


def model_card(name: str, shipped: dict, collections: dict[str, dict], log: list[dict], run: Path,
               validation_successes: int) -> str:
    """The card's Markdown text (see :func:`release`)."""
    metrics, training, samples = shipped["metrics"], shipped["training"], shipped["samples"]
    episodes = sum(c["episodes"] for c in collections.values())
    successes = sum(c["successes"] for c in collections.values())
    reached = sum(c["reached"] for c in collections.values())
    refused = sum(c["refused"] for c in collections.values())
    robots = sorted({c["settings"]["robot"] for c in collections.values()})
    tasks = sorted({c["settings"]["task"] for c in collections.values()})
    balancing = f"balanced by {completed_settings(training)['balance_by']}" if training["balance"] else "unbalanced"
    commands = [_collect_command(Path(path), c["settings"]) for path, c in collections.items()]
    recorded = (run / "commands.txt").read_text().splitlines() if (run / "commands.txt").exists() else []
    # a resumed run records its command again: one line, with how often it ran
    trained = []
    for command, runs in itertools.groupby(recorded):
        times = len(list(runs))
        trained.append(command if times == 1 else f"{command}  # ran {times} times, resuming from last.pt")
    lines = [
        f"# Pose-module checkpoint `{name}`",
        "",
        f"Trained here on procedural {', '.join(sorted({k for c in collections.values() for k in c['settings']['categories']}))} "
        f"from data collected here: task {'/'.join(tasks)}, robot {'/'.join(robots)}.",
        "",
        "## Commands",
        "",
        "```",
        *commands,
        *trained,
        f"aae release --run {shlex.quote(str(run))} --name {shlex.quote(name)}",
        "```",
        "",
        "## Data",
        "",
        f"- episodes: {episodes}; successes {successes} ({successes / episodes:.1%}); poses reached {reached} "
        f"({reached / episodes:.1%}); refused by the feasibility check {refused} ({refused / episodes:.1%})",
        f"- samples: {samples['training']} training ({balancing}), "
        f"{samples['validation']} validation (natural balance: {validation_successes} successes), validation objects held out "
        f"({training['validation']:.0%} of the objects, seed {training['seed']})",
    ]
    for path, c in collections.items():
        timing = (f"{c['seconds'] / 3600:.2f} h wall time for the {c['timed']} episodes timed "
                  f"({c['timed'] / c['seconds'] * 3600:.0f} episodes/h per worker process)" if c["timed"] else "not timed")
        lines.append(f"- dataset `{path}` (collection check `{c['settings']['precheck']}`): {c['episodes']} episodes, "
                     f"{c['successes']} successes; collection {timing}; its clouds are regenerated from its records "
                     f"with `aae dataset regenerate {shlex.quote(path)}`")
    lines += [
        "",
        "## Training",
        "",
        f"- {len(log)} epochs ({shipped['run']['stopped']}); best validation epoch {shipped['epoch']}; "
        f"{shipped['run']['train_seconds'] / 3600:.2f} h training wall time",
        f"- Adam {training['learning_rate']:g}, batch {training['batch_size']}, {training['points']} points per cloud, "
        f"plateau patience {training['plateau_patience']} (x{training['plateau_factor']:g}, threshold "
        f"{training['plateau_threshold']:.0%}), early stopping patience {training['stop_patience']} "
        f"({training['stop_threshold']:.0%})",
        f"- {recipe_deviations(training)}",
        "",
        f"## Validation (held-out objects, epoch {shipped['epoch']})",
        "",
        "| metric | value |",
        "|---|---|",
        *(f"| {key.removeprefix('val_')} | {float(value):.4f} |" for key, value in metrics.items() if key.startswith("val_")),
        "",
        "## File",
        "",
        f"`{name}.pt`: weights and network config, loads with `torch.load(path, weights_only=True)`; it carries the "
        f"training config, the data's episode counts and each records shard's SHA-256 "
        f"({sum(len(entry['shards']) for entry in shipped['provenance'].values())} shards).",
        "",
    ]
    return "\n".join(lines)
