"""The shipping gate of a pose-module checkpoint: its top proposal against the random pose, on held-out objects.

On each of N unseen objects (env seeds from :data:`GATE_SEED`, ovens and dishwashers in
turn), the robot's camera observes the object once; from that cloud the checkpoint's
top proposal and the random agent's pose are drawn, and the robot tries each from the
same start (:func:`~baselines.affordance.collect.try_pose`: one interaction, never
re-planned, the env's sample success as the outcome). A checkpoint ships when its
pose succeeds more often, significant at p < 0.01 by a one-sided paired sign test on
the objects where exactly one of the two succeeded.
"""

from __future__ import annotations

import math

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


def gate_object(arguments) -> dict:
    """One object of the gate: (checkpoint, config, index) -> its seed and both poses' outcomes."""
    checkpoint, config, index = arguments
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
        outcome = {}
        for name, pose in poses.items():
            obs, info = env.reset(seed=seed)
            outcome[name] = bool(try_pose(config, env, pose, obs, info, seed, seed)["reward"])
    finally:
        env.close()
    return dict(index=index, seed=seed, **outcome)


def task_gate(checkpoint, config: CollectConfig, objects: int = 200, workers: int = 1, out=None) -> dict:
    """The gate of ``checkpoint`` on ``objects`` unseen objects, each tried as ``config`` says (its seed is the first).

    ``out``: a JSON-lines file each object's row is appended to (fsynced) as it ends; a gate run again with the same
    file resumes, trying only the objects it lacks.

    Returns the per-object ``rows`` by object (each names the checkpoint file's SHA-256) and the counts:
    ``model`` and ``random`` successes, ``wins`` (the model's pose alone succeeded), ``losses`` (the random pose
    alone), the sign test's ``p`` and whether it ``passes``.
    """
    digest = file_sha256(checkpoint)
    done = {}
    for row in read_json_lines(out) if out is not None else []:
        if row.get("checkpoint_sha256") != digest or row["seed"] != config.seed + row["index"]:
            raise ValueError(f"{out} holds another gate run (another checkpoint or other seeds): give a new --out")
        done[row["index"]] = row
    jobs = [(str(checkpoint), config, index) for index in range(objects) if index not in done]
    pool = None
    if workers > 1 and len(jobs) > 1:
        import multiprocessing

        pool = multiprocessing.get_context("spawn").Pool(workers)
    try:
        for row in pool.imap_unordered(gate_object, jobs) if pool else map(gate_object, jobs):
            done[row["index"]] = row = dict(row, checkpoint_sha256=digest)
            if out is not None:
                append_json_line(out, row)
    finally:
        if pool:
            pool.close()
            pool.join()
    rows = [done[index] for index in range(objects)]
    return dict(rows=rows, **gate_counts(rows))


def gate_counts(rows: list[dict]) -> dict:
    """The gate's counts over its per-object ``rows``, each with ``model`` and ``random`` outcomes (see :func:`task_gate`)."""
    wins = sum(row["model"] and not row["random"] for row in rows)
    losses = sum(row["random"] and not row["model"] for row in rows)
    p = sign_test(wins, losses)
    return dict(objects=len(rows), model=sum(row["model"] for row in rows), random=sum(row["random"] for row in rows),
                wins=wins, losses=losses, p=p, passes=p < GATE_P and wins > losses)


def gate_config(task: str, robot: str, objects_seed: int = GATE_SEED) -> CollectConfig:
    """The gate's trial settings: a collection's reach and window, no feasibility check, the sample success."""
    return CollectConfig(task=task, robot=robot, seed=objects_seed, precheck="none", reward="sample_success",
                         interact_s=GATE_INTERACT_S)
