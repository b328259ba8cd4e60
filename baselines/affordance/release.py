"""Shipped pose-module checkpoints and their model cards.

A training run (``aae train``) leaves ``best.pt`` (its run's record beside the weights); :func:`release`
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

from agent_aware_envs.numerics import Numerics
from baselines.affordance.collect import Collection, file_sha256
from baselines.affordance.config import CollectConfig, TrainConfig, settings_as_collected
from baselines.affordance.gate import GATE_INTERACT_S, GATE_P, gate_counts
from baselines.affordance.inference import CHECKPOINT_DIR
from baselines.affordance.metrics import PRECHECK_REFUSALS, label_statistics
from baselines.affordance.train import EarlyStopping, changed_settings, completed_settings, model_kind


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
    records = []
    for name, digest in provenance["shards"].items():
        if manifest.get(name, {}).get("sha256") != digest:
            raise ValueError(f"{directory / 'records' / name} changed since training (checksum differs)")
        records += collection.records(int(name[len("shard-"):-len(".jsonl")]))
    records = records[:provenance["episodes"]]
    timed = [record.wall_s for record in records if record.wall_s is not None]
    rewards = np.array([record.reward for record in records])
    refused = sum(1 for record in records if record.precheck)
    # Table I's sample success (the label reached_success), where the records keep the env's sample success
    reached_successes = (sum(bool(record.reached and record.sample_success) for record in records)
                         if all(record.sample_success is not None for record in records) else None)
    return dict(settings=dataclasses.asdict(collection.config), episodes=len(records), successes=int(rewards.sum()),
                reached=sum(bool(record.reached) for record in records), refused=refused, seconds=float(sum(timed)),
                timed=len(timed), reached_successes=reached_successes)


def stop_reason(last: dict) -> str:
    """Why the run whose newest checkpoint is ``last`` (its ``last.pt``) ended.

    The reason is early stopping, the epoch cap, or neither, when it was released before it finished.
    """
    training, stale = last["training"], last["stale"]
    if EarlyStopping(training["stop_patience"], training["stop_threshold"], stale=stale).done:
        return "stopped by early stopping"
    if last["epoch"] >= training["max_epochs"]:
        return f"stopped by the {training['max_epochs']}-epoch cap"
    return (f"not finished: released with {stale} of the {training['stop_patience']} epochs without a "
            f"{training['stop_threshold']:.0%} improvement that stop it")


def _collect_command(directory: Path, settings: dict) -> str:
    """The ``aae collect`` command that makes a dataset with these settings (each one that has a flag)."""
    settings = settings_as_collected(settings)
    words = ["aae", "collect", "--task", settings["task"], "--robot", settings["robot"], "--episodes",
             str(settings["episodes"]), "--seed", str(settings["seed"]), "--shard-size", str(settings["shard_size"]),
             "--precheck", settings["precheck"], "--reward", settings["reward"], "--interact-s",
             f"{settings['interact_s']:g}", "--interaction", settings["interaction"], "--joint-physics",
             settings["joint_physics"], "--out", str(directory)]
    return shlex.join(words)


def release(run: str | Path, name: str, directory: str | Path | None = None, gate: str | Path | None = None,
            labels: tuple = (), labels_before: tuple = ()) -> tuple[Path, Path]:
    """Ship the best epoch of training run ``run`` as ``NAME.pt`` with its model card ``NAME.md``; returns both paths.

    Both go into ``directory`` (default :data:`CHECKPOINT_DIR`). The card adds, where given:

    - ``gate``: an ``aae gate --out`` file of the run's ``best.pt`` (its rows name the file's SHA-256, checked here):
      the shipping gate's counts and p-value;
    - ``labels``: ``aae bench labels --out`` files whose poses were run as the data's collection ran: how often a
      pose's two runs disagree under the data's collection check and reward;
    - ``labels_before``: such files read with the paper's labelling (the collection defaults: the IK check and the
      interaction's reward), for the flip rate before the data's labelling.
    """
    run = Path(run)
    directory = Path(CHECKPOINT_DIR if directory is None else directory)
    directory.mkdir(parents=True, exist_ok=True)
    best = torch.load(run / "best.pt", weights_only=True)
    shipped = {key: best[key]
               for key in ("weights", "network", "training", "provenance", "samples", "metrics", "epoch")}
    shipped["kind"] = best.get("kind", "pose_module")
    shipped["numerics"] = best.get("numerics", [])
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
    sections = [model_card(name, shipped, collections, log, run)]
    if gate is not None:
        sections.append(gate_section(Path(gate), run / "best.pt"))
    if labels or labels_before:
        sections.append(labels_section(collections, [Path(f) for f in labels], [Path(f) for f in labels_before],
                                       completed_settings(shipped["training"])["label"]))
    card.write_text("\n\n".join(section.strip("\n") for section in sections) + "\n")
    return checkpoint, card


def gate_section(gate: Path, checkpoint: Path) -> str:
    """The card's shipping-gate section from an ``aae gate --out`` file of ``checkpoint``."""
    rows = [json.loads(line) for line in gate.read_text().splitlines() if line.strip()]
    digest = file_sha256(checkpoint)
    others = {row.get("checkpoint_sha256") for row in rows} - {digest}
    if not rows or others:
        raise ValueError(f"{gate} is not a gate run of {checkpoint} (SHA-256 {digest[:12]}...; the file names "
                         f"{sorted(str(o)[:12] for o in others) or 'no rows'})")
    counts = gate_counts(rows)
    seeds = [row["seed"] for row in rows]
    return "\n".join([
        "## Shipping gate",
        "",
        f"On {counts['objects']} unseen objects (env seeds {min(seeds)}..{max(seeds)}), the top proposal and the "
        "random pose, drawn from one observed cloud and each tried once from the same start (`aae gate`: no "
        f"feasibility check, a {GATE_INTERACT_S:g} s interaction). A pose succeeds as Table I counts it: reached, and "
        "the part moved 5 deg toward the target:",
        "",
        "| top proposal | random pose | only the top proposal | only the random pose | one-sided sign test | gate |",
        "|---|---|---|---|---|---|",
        f"| {counts['model']}/{counts['objects']} ({counts['model'] / counts['objects']:.1%}) | {counts['random']}/"
        f"{counts['objects']} ({counts['random'] / counts['objects']:.1%}) | {counts['wins']} | {counts['losses']} | "
        f"p = {counts['p']:.2g} | {'passes' if counts['passes'] else 'does not pass'} (p < {GATE_P}) |",
        "",
        f"Counting the env's sample success alone (the part moved, a push during the reach included): top proposal "
        f"{counts['model_moved']}/{counts['objects']}, random pose {counts['random_moved']}/{counts['objects']}.",
        "",
        *([f"On {counts['random_reused']} objects the random pose's outcome was taken from an earlier gate of the same "
           "settings, where the same pose (same SHA-256) had been tried (`aae gate --random-from`).", ""]
          if counts["random_reused"] else []),
        f"Per-object outcomes: `{gate}`.",
        "",
        "",
    ])


def labels_section(collections: dict[str, dict], labels: list[Path], labels_before: list[Path],
                   label: str = "reward") -> str:
    """The card's label-repeatability section: each pose run twice under other controller noise (``aae bench labels``).

    ``labels`` are read with the data's collection check and reward as training's ``label`` read them,
    ``labels_before`` with the paper's labelling.
    """
    settings = {(c["settings"]["precheck"], c["settings"]["reward"]) for c in collections.values()}
    if len(settings) != 1:
        raise ValueError(f"the datasets were labelled in {len(settings)} ways ({sorted(settings)}): no one flip rate")
    paper = CollectConfig()
    rows = []
    for files, (check, reward), read, what in (
            (labels_before, (paper.precheck, paper.reward), "reward", "before: the paper's"),
            (labels, next(iter(settings)), label, "this data's")):
        if not files:
            continue
        pairs = [json.loads(line) for f in files for line in f.read_text().splitlines() if line.strip()]
        result = label_statistics(pairs, PRECHECK_REFUSALS[check], reward, read)
        relabelled = "" if read == "reward" else f", label `{read}`"
        rows.append(f"| {what} (check `{check}`, reward `{reward}`{relabelled}) | {len(pairs)} | "
                    f"{result['split']:.1%} | "
                    f"{result['ceiling_auc']:.3f} ({result['ceiling_low']:.3f} to {result['ceiling_high']:.3f}) | "
                    f"{', '.join(f'`{f}`' for f in files)} |")
    return "\n".join([
        "## Label repeatability",
        "",
        "Each pose run twice from the same object, start and pose under other controller noise (`aae bench labels`): "
        "the share of poses whose two labels differ, and the highest held-out ROC-AUC any predictor can reach "
        "against one run's labels (bootstrap 5-95%).",
        "",
        "| labelling | poses | labels differ | ROC-AUC ceiling | pairs |",
        "|---|---|---|---|---|",
        *rows,
        "",
        "",
    ])


def recipe_deviations(training: dict) -> str:
    """Where a run's training settings differ from the paper's recipe (the TrainConfig defaults), in words."""
    changed = [f"{key} {value:g} (paper {paper:g})" if isinstance(paper, float) else f"{key} {value} (paper {paper})"
               for key, (value, paper) in changed_settings(training, dataclasses.asdict(TrainConfig())).items()]
    return "differs from the paper's recipe in: " + ", ".join(changed) if changed else "the paper's recipe"


def numerics_lines(records: list[dict]) -> list[str]:
    """The card's lines on the CPU and code paths its training ran on (:mod:`agent_aware_envs.numerics`)."""
    if not records:
        return ["- not recorded (trained before runs recorded their CPU and code paths)"]
    return [f"- trained on {Numerics.from_json(record).summary()}" for record in records]


def model_card(name: str, shipped: dict, collections: dict[str, dict], log: list[dict], run: Path) -> str:
    """The card's Markdown text (see :func:`release`)."""
    metrics, training, samples = shipped["metrics"], shipped["training"], shipped["samples"]
    episodes = sum(c["episodes"] for c in collections.values())
    successes = sum(c["successes"] for c in collections.values())
    reached = sum(c["reached"] for c in collections.values())
    refused = sum(c["refused"] for c in collections.values())
    labelled = ""
    settings = completed_settings(training)
    if settings["label"] == "reached_success":
        count = sum(c["reached_successes"] for c in collections.values())
        labelled = (f", {count} ({count / episodes:.1%}) by the run's label `reached_success` (reached, and the part "
                    "moved)")
    robots = sorted({c["settings"]["robot"] for c in collections.values()})
    tasks = sorted({c["settings"]["task"] for c in collections.values()})
    balancing = f"balanced by {settings['balance_by']}" if training["balance"] else "unbalanced"
    if settings["max_training_samples"]:
        balancing += f", capped at {settings['max_training_samples']}"
    commands = [_collect_command(Path(path), c["settings"]) for path, c in collections.items()]
    recorded = (run / "commands.txt").read_text().splitlines() if (run / "commands.txt").exists() else []
    # a resumed run records its command again: one line, with how often it ran
    trained = []
    for command, runs in itertools.groupby(recorded):
        times = len(list(runs))
        trained.append(command if times == 1 else f"{command}  # ran {times} times, resuming from last.pt")
    kind = model_kind(shipped["kind"])
    lines = [
        f"# {kind.title} `{name}`",
        "",
        *(line for note in kind.card_notes for line in (note, "")),
        f"Trained here on procedural "
        f"{', '.join(sorted({k for c in collections.values() for k in c['settings']['categories']}))} "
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
        f"- episodes: {episodes}; successes {successes} ({successes / episodes:.1%}) as recorded{labelled}; "
        f"poses reached {reached} "
        f"({reached / episodes:.1%}); refused by the feasibility check {refused} ({refused / episodes:.1%})",
        f"- samples: {samples['training']} training ({balancing}), "
        f"{samples['validation']} validation (natural balance: {samples['validation_successes']} successes), "
        "validation objects held out "
        f"({training['validation']:.0%} of the objects, seed {training['seed']})",
    ]
    for path, c in collections.items():
        timing = (f"{c['seconds'] / 3600:.2f} h wall time for the {c['timed']} episodes timed "
                  f"({c['timed'] / c['seconds'] * 3600:.0f} episodes/h per worker process)"
                  if c["timed"] else "not timed")
        check = ("the floating finger starts at the pose: no check" if c["settings"]["robot"] == "floating_finger"
                 else f"collection check `{c['settings']['precheck']}`")
        lines.append(f"- dataset `{path}` ({check}): {c['episodes']} episodes, "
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
        *(f"| {key.removeprefix('val_')} | {float(value):.4f} |" for key, value in metrics.items()
          if key.startswith("val_")),
        "",
        "## Numerics",
        "",
        *numerics_lines(shipped["numerics"]),
        "",
        "## File",
        "",
        f"`{name}.pt`: weights and network config, loads with `torch.load(path, weights_only=True)`; it carries the "
        f"training config, the data's episode counts and each records shard's SHA-256 "
        f"({sum(len(entry['shards']) for entry in shipped['provenance'].values())} shards).",
        "",
    ]
    return "\n".join(lines)
