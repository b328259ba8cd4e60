"""How a dataset's poses on shut doors fare when run again: the same run, the same pose under other controller noise.

Every success (up to LIMIT per category) among the episodes whose door starts within 1 degree of shut, and as many
failures from shut drawn at random among those the precheck let run, is run again as the collection ran it (its
seed, pose and controller seed; one fixed-pose interaction of the dataset's ``interact_s``), keeping the
controller's history, and once more with the controller seeded otherwise (``controller_seed_offset=1``, as the label
bench repeats a pose). Per episode: whether each rerun succeeds, the seconds from the interaction's start until the
door has gained 1 and 4.6 degrees and until the run ended (``last_s``; a success ends it), and whether the closed-
loop scheduler's stall rule (the object cost (o - o*)^2 improved by under 10% within the last 5 s, checked from 5 s
on) would have ended the interaction first for Table II's full open (a target 90 degrees from shut; the rule then
asks for 4.6 degrees in the first 5 s).
Usage: python timing.py DATASET_DIR OUT.jsonl LIMIT (an episode OUT.jsonl holds already is not run again)
"""

import agent_aware_envs  # noqa: F401, I001  (first: pins the numeric paths before numpy loads, registers the ids)

import json
import sys
from collections import deque
from pathlib import Path

import numpy as np

from baselines.affordance import collect
from baselines.affordance.collect import Collection, run_collection_episode
from places import starts_shut
from policies.scheduler import Phase, SchedulerConfig


def recording(run_policy, results: list):
    """``run_policy`` that also appends each result (with its history) to ``results``."""
    def run(*args, **kwargs):
        result = run_policy(*args, **kwargs)
        results.append(result)
        return result
    return run


def stall_time(steps: list[tuple[float, float]], target: float, config: SchedulerConfig) -> float | None:
    """Seconds into the interaction at which the closed-loop stall rule fires on ``steps`` ((t, q) from its start)."""
    costs = deque()
    for time_s, q in steps:
        cost = (q - target) ** 2
        costs.append((time_s, cost))
        while costs and costs[0][0] < time_s - config.stall_window_s:
            costs.popleft()
        if time_s >= config.stall_window_s and cost > (1.0 - config.stall_improvement) * costs[0][1]:
            return time_s
    return None


def timing(record, result) -> dict:
    """The rerun's gains over time, from the interaction's start (none where the reach itself ended the run)."""
    interacting = [s for s in result.history if s["phase"] == Phase.INTERACTING.value]
    if not interacting:
        return dict(during_reach=True)
    start_time, start_q = interacting[0]["time"], record.start_object
    toward = np.sign(record.target - start_q)
    steps = [(s["time"] - start_time, s["object_q"]) for s in interacting]
    gain = {d: next((t for t, q in steps if (q - start_q) * toward >= np.radians(d)), None) for d in (1.0, 4.6)}
    return dict(during_reach=False, gain_1deg_s=gain[1.0], gain_4p6deg_s=gain[4.6], last_s=round(steps[-1][0], 2),
                last_gain_deg=round(float(np.degrees((steps[-1][1] - start_q) * toward)), 2),
                stall_s=stall_time(steps, start_q + toward * np.pi / 2, SchedulerConfig()))


def rerun(collection: Collection, record, envs: dict, results: list) -> dict:
    """``record`` run again as collected and under other controller noise."""
    reward = {}
    for offset in (0, 1):
        results.clear()
        reward[offset] = run_collection_episode(collection.config, record.episode, envs, offset).record.reward
        if offset == 0:
            timed = timing(record, results[-1])
    return dict(category=record.params["category"], episode=record.episode, label=record.reward,
                same_run=reward[0], other_noise=reward[1], **timed)


def main(directory: str, out: str, limit: int) -> None:
    """Rerun up to ``limit`` shut-door successes and as many failures per category; write one line each."""
    collection = Collection.open(directory)
    results, envs, rng = [], {}, np.random.default_rng(0)
    rows = [json.loads(line) for line in open(out)] if Path(out).exists() else []
    done = {row["episode"] for row in rows}
    collect.run_policy = recording(collect.run_policy, results)
    shut = [r for shard in collection.finished_shards() for r in collection.records(shard) if starts_shut(r)]
    with open(out, "a") as file:
        for category in collection.config.categories:
            here = [r for r in shut if r.params["category"] == category]
            successes = [r for r in here if r.reward][:limit]
            failures = [here[i] for i in rng.permutation(len(here)) if not (here[i].reward or here[i].precheck)]
            for record in [r for r in successes + failures[:len(successes)] if r.episode not in done]:
                rows.append(rerun(collection, record, envs, results))
                file.write(json.dumps(rows[-1]) + "\n")
                file.flush()
    for category in collection.config.categories:
        for label in (1, 0):
            here = [r for r in rows if r["category"] == category and r["label"] == label]
            print(f"{category}, labelled {label}: {len(here)}; the same run gives {sum(r['same_run'] for r in here)} "
                  f"successes, other controller noise {sum(r['other_noise'] for r in here)}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
