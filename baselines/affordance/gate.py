"""The shipping gate of a pose-module checkpoint: its top proposal against the random pose, on held-out objects.

On each of N unseen objects (env seeds from :data:`GATE_SEED`, ovens and dishwashers in
turn), the robot's camera observes the object once; from that cloud the checkpoint's
top proposal and the random agent's pose are drawn, and the robot tries each from the
same start (:func:`~baselines.affordance.collect.try_pose`: one interaction, never
re-planned). A pose succeeds as Table I counts a sample success: it was reached, and
the part moved 5 deg toward the target. A checkpoint ships when its pose succeeds more
often, significant at p < 0.01 by a one-sided paired sign test on the objects where
exactly one of the two succeeded. Each row also keeps the env's sample success alone
(the part moved, a push during the reach included), which the counts report beside.

The random pose depends on the object and the trials' settings, not on the checkpoint,
and a trial is deterministic, so a gate may take the random pose's outcomes from an
earlier gate of the same settings (``random_from``): on each object where the pose
drawn now has the SHA-256 recorded there, its outcome is copied instead of tried again.
That halves the cost of gating a run's later epochs.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict

import numpy as np
import torch

from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.collect import append_json_line, collection_env, file_sha256, read_json_lines, try_pose
from baselines.affordance.config import CollectConfig
from baselines.affordance.inference import AffordanceModel
from baselines.proposers import RandomProposer

GATE_SEED = 1_000_000
"""First env seed of the gate: the evaluations' range, clear of every collection (from 0)."""
GATE_P = 0.01
"""A checkpoint ships below this p-value."""
GATE_INTERACT_S = 10.0
"""The gate's interaction window (s)."""


def sign_test(wins: int, losses: int) -> float:
    """One-sided p-value of ``wins`` against ``losses`` discordant pairs: P(X >= wins), X ~ Binomial(n, 1/2)."""
    n = wins + losses
    return float(sum(math.comb(n, k) for k in range(wins, n + 1)) / 2**n) if n else 1.0


def pose_sha256(pose) -> str:
    """The SHA-256 of a pose's matrix (float64 bytes): the same pose drawn again has the same digest."""
    return hashlib.sha256(np.ascontiguousarray(pose.matrix, dtype=np.float64).tobytes()).hexdigest()


def config_sha256(config: CollectConfig) -> str:
    """The SHA-256 of a gate's trial settings (canonical JSON of the config)."""
    return hashlib.sha256(json.dumps(asdict(config), sort_keys=True).encode()).hexdigest()


def gate_object(arguments) -> dict:
    """One object of the gate: (checkpoint, config, index, known) -> its seed and both poses' outcomes.

    ``known``: an earlier gate's row of this object and these settings, or None. Where its ``random_pose_sha256`` is
    the random pose's drawn now, its random outcome is taken (``random_reused``) instead of tried again.
    """
    checkpoint, config, index, known = arguments
    torch.set_num_threads(1)
    model = AffordanceModel.load(checkpoint)
    seed = config.seed + index
    env = collection_env(config, env_id(config.task, config.categories[index % len(config.categories)]))
    try:
        obs, info = env.reset(seed=seed)
        base = env.unwrapped
        rng = np.random.default_rng([seed, 6])
        cloud = base.sensor.observe(rng)
        task = (float(info["target_qpos"][0]) - float(info["object_qpos"][0])) / base.object_spec.joint.range
        poses = dict(model=model.best_poses(cloud, task, 1, rng)[0],
                     random=RandomProposer.draw(cloud, cloud["movable_mask"], rng)[1])
        outcome = dict(random_pose_sha256=pose_sha256(poses["random"]), random_reused=False)
        if known is not None and known["random_pose_sha256"] == outcome["random_pose_sha256"]:
            outcome.update(random=known["random"], random_reached=known["random_reached"], random_reused=True)
            del poses["random"]
        for name, pose in poses.items():
            obs, info = env.reset(seed=seed)
            tried = try_pose(config, env, pose, obs, info, seed, seed)
            outcome[name], outcome[f"{name}_reached"] = bool(tried.reward), tried.reached
    finally:
        env.close()
    return dict(index=index, seed=seed, **outcome)


def task_gate(checkpoint, config: CollectConfig, objects: int = 200, workers: int = 1, out=None,
              random_from=()) -> dict:
    """The gate of ``checkpoint`` on ``objects`` unseen objects, each tried as ``config`` says (its seed is the first).

    ``out``: a JSON-lines file each object's row is appended to (fsynced) as it ends; a gate run again with the same
    file resumes, trying only the objects it lacks.
    ``random_from``: earlier gate files of the same settings, whose random outcomes are taken where the random pose is
    the same (see the module docstring); ValueError where one of them holds no row of these settings.

    Returns the per-object ``rows`` by object (each names the checkpoint file's and the settings' SHA-256) and
    :func:`gate_counts`.
    """
    digest, settings = file_sha256(checkpoint), config_sha256(config)
    done = {}
    for row in read_json_lines(out) if out is not None else []:
        if (row.get("checkpoint_sha256") != digest or row.get("config_sha256", settings) != settings
                or row["seed"] != config.seed + row["index"] or ROW_KEYS - set(row)):
            raise ValueError(f"{out} holds another gate run (another checkpoint, other settings or seeds, or rows from "
                             "before the reach was recorded): give a new --out")
        done[row["index"]] = row
    known = {}
    for path in random_from:
        rows = [row for row in read_json_lines(path) if row.get("config_sha256") == settings]
        if not rows:
            raise ValueError(f"{path} holds no gate row of these settings (task, robot, seeds and window) with the "
                             "random pose's SHA-256")
        for row in rows:
            known.setdefault(row["index"], row)
    jobs = [(str(checkpoint), config, index, known.get(index)) for index in range(objects) if index not in done]
    pool = None
    if workers > 1 and len(jobs) > 1:
        import multiprocessing

        pool = multiprocessing.get_context("spawn").Pool(workers)
    try:
        for row in pool.imap_unordered(gate_object, jobs) if pool else map(gate_object, jobs):
            done[row["index"]] = row = dict(row, checkpoint_sha256=digest, config_sha256=settings)
            if out is not None:
                append_json_line(out, row)
    finally:
        if pool:
            pool.close()
            pool.join()
    rows = [done[index] for index in range(objects)]
    return dict(rows=rows, **gate_counts(rows))


ROW_KEYS = {"model", "model_reached", "random", "random_reached"}
"""Each pose's outcomes in a gate row: the env's sample success (the part moved 5 deg toward the target) and the
reach."""


def gate_counts(rows: list[dict]) -> dict:
    """The gate's counts over its per-object ``rows`` (:data:`ROW_KEYS`, see :func:`task_gate`).

    ``model`` and ``random``: the poses' successes (reached, and the part moved); ``wins``: the model's pose alone
    succeeded; ``losses``: the random pose alone; the sign test's ``p`` and whether it ``passes``. Beside them,
    ``model_moved`` and ``random_moved`` count the env's sample success alone (a push during the reach included), and
    ``random_reused`` the objects whose random outcome was taken from an earlier gate.
    Raises ValueError for rows without the reach (gate files written before it was recorded).
    """
    if any(ROW_KEYS - set(row) for row in rows):
        raise ValueError(f"gate rows need {sorted(ROW_KEYS)}: rows from before the reach was recorded count a push "
                         "during the reach as a success; run the gate again into a new file")
    succeeded = [{name: row[name] and row[f"{name}_reached"] for name in ("model", "random")} for row in rows]
    wins = sum(s["model"] and not s["random"] for s in succeeded)
    losses = sum(s["random"] and not s["model"] for s in succeeded)
    p = sign_test(wins, losses)
    return dict(objects=len(rows), model=sum(s["model"] for s in succeeded), random=sum(s["random"] for s in succeeded),
                wins=wins, losses=losses, p=p, passes=p < GATE_P and wins > losses,
                model_moved=sum(row["model"] for row in rows), random_moved=sum(row["random"] for row in rows),
                random_reused=sum(bool(row.get("random_reused")) for row in rows))


def gate_config(task: str, robot: str, objects_seed: int = GATE_SEED) -> CollectConfig:
    """The gate's trial settings: a collection's reach and window, no feasibility check, the sample success."""
    return CollectConfig(task=task, robot=robot, seed=objects_seed, precheck="none", reward="sample_success",
                         interact_s=GATE_INTERACT_S)
