"""How often a checkpoint's top proposal opens a shut door, under several controller seeds, against the random pose.

The gate's objects (env seeds from ``GATE_SEED``, ovens and dishwashers in turn) whose door starts within 1 degree
of shut, the first COUNT of each category: as in the gate, the camera observes the object once, the checkpoint's top
proposal and a random pose are drawn from that cloud, and each is tried as a collection tries a pose (one fixed-pose
interaction of 10 s, the sample success: reached, and the door moved 5 degrees), here under SEEDS controller seeds
(the gate's, then offsets 1, 2, ...). Each line also places the top pose against the handle (``places.place``). With
``tilted``, another pose is tried in their place (the run without it tried those two on the same objects and seeds;
they are only placed, and a tilted pose that is the top pose is not tried again): the top proposal's point with, of
the network's 100 orientation proposals there, the one whose finger axis is nearest the hook direction (the same 100
the top pose's best was chosen from; privileged: a diagnostic of the orientation, not an agent).
Usage: python top_pose.py CHECKPOINT COUNT SEEDS OUT.jsonl [tilted]
"""

import agent_aware_envs  # noqa: F401, I001  (first: pins the numeric paths before numpy loads, registers the ids)

import copy
import json
import sys

import numpy as np
import torch

from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.collect import collection_env, try_pose
from baselines.affordance.gate import GATE_SEED, gate_config
from baselines.affordance.inference import AffordanceModel, quaternion_to_rotation
from baselines.affordance.network import NOISE_SIZE
from baselines.proposers import RandomProposer
from places import SHUT_DEG, place
from policies.poses import InteractionPose


@torch.inference_mode()
def most_tilted(model: AffordanceModel, cloud: dict, task: float, rng: np.random.Generator,
                hook: np.ndarray) -> InteractionPose:
    """The most actionable point with, of its ``model.orientations`` proposals, the finger nearest ``hook`` (3,)."""
    index, actionability, context = model.score(cloud, task, rng)
    best = int(np.argmax(actionability))
    noise = torch.as_tensor(rng.standard_normal((model.orientations, NOISE_SIZE)), dtype=torch.float32)
    quaternions = model.network.propose_orientations(context[best][None].expand(model.orientations, -1), noise)
    rotations = quaternion_to_rotation(quaternions).numpy().astype(float)
    chosen = int(np.argmax(rotations[:, :, 2] @ hook))
    point, normal = np.asarray(cloud["xyz"][index[best]], float), np.asarray(cloud["normal"][index[best]], float)
    return InteractionPose(point + normal * model.standoff, rotations[chosen])


def object_line(model: AffordanceModel, env, seed: int, seeds: int, tilted: bool = False) -> dict | None:
    """Both poses' outcomes on ``seed``'s object under ``seeds`` controller seeds; None unless it starts shut."""
    config = gate_config("open", "mobile_panda_finger")
    obs, info = env.reset(seed=seed)
    if np.degrees(float(info["object_qpos"][0])) >= SHUT_DEG:
        return None
    base = env.unwrapped
    rng = np.random.default_rng([seed, 6])
    cloud = base.sensor.observe(rng)
    task = (float(info["target_qpos"][0]) - float(info["object_qpos"][0])) / base.object_spec.joint.range
    tilted_rng = copy.deepcopy(rng)  # the same points fed and the same orientation proposals as the top pose's
    poses = dict(top=model.best_poses(cloud, task, 1, rng)[0],
                 random=RandomProposer.draw(cloud, cloud["movable_mask"], rng)[1])
    object_model = base.task_view().object_model
    if tilted:
        poses["tilted"] = most_tilted(model, cloud, task, tilted_rng, object_model.hook_direction)
    line = {f"{name}_place": place(object_model, pose.point, pose.rotation) for name, pose in poses.items()}
    line["seed"] = seed
    if tilted:
        line["tilted_is_top"] = bool(np.allclose(poses["tilted"].matrix, poses["top"].matrix))
    for name, pose in poses.items():
        if tilted and (name != "tilted" or line["tilted_is_top"]):
            continue
        outcomes = []
        for offset in range(seeds):
            obs, info = env.reset(seed=seed)
            outcomes.append(int(try_pose(config, env, pose, obs, info, seed, seed + offset).reward))
        line[name] = outcomes
    return line


def main(checkpoint: str, count: int, seeds: int, out: str, tilted: bool) -> None:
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
                line = object_line(model, envs[category], seed, seeds, tilted)
                if line is not None:
                    found += 1
                    lines.append(dict(category=category, **line))
                    file.write(json.dumps(lines[-1]) + "\n")
                    file.flush()
    for category in config.categories:
        here = [line for line in lines if line["category"] == category]
        for name in ("tilted",) if tilted else ("top", "random"):
            if tilted:
                print(f"{category}: the tilted pose is the top pose on {sum(line['tilted_is_top'] for line in here)} "
                      f"of {len(here)} shut doors")
                here = [line for line in here if not line["tilted_is_top"]]
            tries = [o for line in here for o in line[name]]
            print(f"{category} {name}: {sum(tries)} of {len(tries)} tries on {len(here)} shut doors; objects with any "
                  f"success {sum(any(line[name]) for line in here)}")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5:] == ["tilted"])
