"""Collect a dataset's first episodes again with this code and compare each record with the committed one.

    python docs/experiments/2026-12-24-speed-ratios/same_labels.py DATASET_DIR [DATASET_DIR ...] [--episodes N]

Every recorded value but the wall time must come out the same to the bit (floats compared as the JSON floats the
records hold, which convert back to their float32 exactly). Prints one line per dataset and exits 1 on a difference.
"""

from __future__ import annotations

import argparse
import sys

import agent_aware_envs  # noqa: F401  first: it pins numpy's code paths before numpy loads, as aae collect does
from baselines.affordance.collect import Collection, run_collection_episode


def differences(directory: str, episodes: int) -> tuple[int, list[str]]:
    """(episodes compared, "episode E: key" for each value that differs) for the first ``episodes`` episodes."""
    collection = Collection.open(directory)
    size = collection.config.shard_size
    recorded = {record.episode: record.to_json() for shard in range(-(-episodes // size))
                for record in collection.records(shard)}
    envs: dict = {}
    found = []
    compared = 0
    for episode in range(episodes):
        if episode not in recorded:
            continue
        again = run_collection_episode(collection.config, episode, envs).record.to_json()
        old = recorded[episode]
        found += [f"episode {episode}: {key}" for key in sorted(set(old) | set(again))
                  if key != "wall_s" and old.get(key) != again.get(key)]
        compared += 1
    for env in envs.values():
        env.close()
    return compared, found


def main() -> int:
    """Compare; the exit status is 1 where anything differs or nothing was compared."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+")
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    failed = False
    for directory in args.dirs:
        compared, found = differences(directory, args.episodes)
        print(f"{directory}: {compared} episodes collected again, {len(found)} values differ"
              + (": " + "; ".join(found[:20]) if found else ""), flush=True)
        failed |= bool(found) or compared == 0
    return int(failed)


if __name__ == "__main__":
    sys.exit(main())
