"""How often a checkpoint's top proposal opens a shut door, under several controller seeds, against the random pose.

The gate's objects (env seeds from ``GATE_SEED``, ovens and dishwashers in turn) whose door starts within 1 degree of
shut, the first COUNT of each category: as in the gate, the camera observes the object once, the checkpoint's top
proposal and a random pose are drawn from that cloud, and each is tried as a collection tries a pose (one fixed-pose
interaction of 10 s, the sample success: reached, and the door moved 5 degrees), here under SEEDS controller seeds
(the gate's, then offsets 1, 2, ...). Each line also places the top pose against the handle (``places.place``).
Usage: python top_pose.py CHECKPOINT COUNT SEEDS OUT.jsonl
"""

import agent_aware_envs  # noqa: F401, I001  (first: pins the numeric paths before numpy loads, registers the ids)

import json
import sys

import numpy as np
import torch

from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.collect import collection_env, try_pose
from baselines.affordance.gate import GATE_SEED, gate_config
from baselines.affordance.inference import AffordanceModel
from baselines.proposers import RandomProposer
from places import place

SHUT_DEG = 1.0


def object_line(model: AffordanceModel, env, seed: int, seeds: int) -> dict | None:
    """Both poses' outcomes on ``seed``'s object under ``seeds`` controller seeds; None unless it starts shut."""
    config = gate_config("open", "mobile_panda_finger")
    obs, info = env.reset(seed=seed)
    if np.degrees(float(info["object_qpos"][0])) >= SHUT_DEG:
        return None
    base = env.unwrapped
    rng = np.random.default_rng([seed, 6])
    cloud = base.sensor.observe(rng)
    task = (float(info["target_qpos"][0]) - float(info["object_qpos"][0])) / base.object_spec.joint.range
    poses = dict(top=model.best_poses(cloud, task, 1, rng)[0],
                 random=RandomProposer.draw(cloud, cloud["movable_mask"], rng)[1])
    line = dict(seed=seed, top_place=place(base.task_view().object_model, poses["top"].point, poses["top"].rotation))
    for name, pose in poses.items():
        outcomes = []
        for offset in range(seeds):
            obs, info = env.reset(seed=seed)
            outcomes.append(int(try_pose(config, env, pose, obs, info, seed, seed + offset).reward))
        line[name] = outcomes
    return line


def main(checkpoint: str, count: int, seeds: int, out: str) -> None:
    """Try the first ``count`` shut objects of each category; write one line each, print the rates."""
    torch.set_num_threads(1)
    model, config, lines = AffordanceModel.load(checkpoint), gate_config("open", "mobile_panda_finger"), []
    envs = {category: collection_env(config, env_id("open", category)) for category in config.categories}
    with open(out, "w") as file:
        for category in config.categories:
            index, found = 0, 0
            while found < count:
                seed = GATE_SEED + 2 * index + config.categories.index(category)
                index += 1
                line = object_line(model, envs[category], seed, seeds)
                if line is not None:
                    found += 1
                    lines.append(dict(category=category, **line))
                    file.write(json.dumps(lines[-1]) + "\n")
                    file.flush()
    for category in config.categories:
        here = [line for line in lines if line["category"] == category]
        for name in ("top", "random"):
            tries = [o for line in here for o in line[name]]
            print(f"{category} {name}: {sum(tries)} of {len(tries)} tries on {len(here)} shut doors; objects with any "
                  f"success {sum(any(line[name]) for line in here)}")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4])
