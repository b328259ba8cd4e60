"""Where a pose dataset's poses lie relative to the handle, on doors that start shut: successes against failures.

For every success and a sample of the failures (each with probability COUNT / 6000) among the episodes whose door
starts within 1 degree of shut, the env is reset with the episode's seed, and the drawn pose's point (read from the
dataset's cloud cache) is measured against the handle of the object model: its distance to the handle's surface
(collision boxes and cylinders), its offset from the handle's front face along the face's outward normal (the door's
face lies about one handle standoff behind it), and its distance to the hook point behind the handle.
Usage: python where_successes.py DATASET_DIR COUNT OUT.json
"""

import json
import sys

import numpy as np
import torch

import agent_aware_envs  # noqa: F401  (pins the numeric paths, registers the ids)
from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.collect import Collection, collection_env
from policies.geometry import PrimitiveSet, min_signed_distance

SHUT_DEG = 1.0


def measure(env, record, point: np.ndarray) -> dict:
    """The pose point's place relative to the handle of ``record``'s object at its start."""
    env.reset(seed=record.seed)
    model = env.unwrapped.task_view().object_model
    shapes = [PrimitiveSet.from_primitives(model.handle_geometry, kind, torch.float64) for kind in ("box", "cylinder")]
    surface = float(min_signed_distance(shapes, torch.as_tensor(point, dtype=torch.float64)))
    hook, normal = np.asarray(model.handle_point, float), np.asarray(model.handle_normal, float)
    return dict(category=record.params["category"], reward=record.reward, reached=bool(record.reached),
                to_surface_m=round(surface, 4), along_normal_m=round(float((point - hook) @ normal), 4),
                to_hook_m=round(float(np.linalg.norm(point - hook)), 4))


def main(directory: str, count: int, out: str) -> None:
    """Measure the episodes of ``directory`` chosen as the module says; print the medians, write the rows to ``out``."""
    torch.set_num_threads(1)
    collection = Collection.open(directory)
    config, envs, rng, rows = collection.config, {}, np.random.default_rng(0), []
    for shard in collection.finished_shards():
        clouds = np.load(collection.clouds_path(shard))
        for k, record in enumerate(collection.records(shard)):
            if np.degrees(record.start_object) >= SHUT_DEG or not (record.reward or rng.random() < count / 6000):
                continue
            name = env_id(config.task, record.params["category"])
            if name not in envs:
                envs[name] = collection_env(config, name)
            point = clouds["xyz"][clouds["offsets"][k] + record.point].astype(float)
            rows.append(measure(envs[name], record, point))
    for category in config.categories:
        for reward in (1, 0):
            rows_here = [r for r in rows if r["category"] == category and r["reward"] == reward]
            if rows_here:
                surface = np.array([r["to_surface_m"] for r in rows_here])
                print(f"{category} {'successes' if reward else 'failures'}: {len(rows_here)}; to the handle's surface "
                      f"median {np.median(surface):.3f} m, within 2 cm {np.mean(surface < 0.02):.0%}; along the "
                      f"normal median {np.median([r['along_normal_m'] for r in rows_here]):.3f} m; to the hook point "
                      f"median {np.median([r['to_hook_m'] for r in rows_here]):.3f} m")
    with open(out, "w") as file:
        json.dump(rows, file)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
