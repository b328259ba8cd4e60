"""The floating finger at the oracle's hook poses: does it open doors that start shut or ajar, and how hard it pushes.

Part 1: for the first COUNT env seeds of the floating-finger opening collection's settings (`ee_aware-open-v2`: 10 s
of interaction, the interaction's 5 degree rule) whose door starts in each band, the finger is placed at each of the
oracle's first three hook poses (behind the handle) and interacts as a collection episode does; a line per seed: the
start, and per pose whether it opened the door 5 degrees and by how much it moved it.
Part 2: the finger placed at the first hook pose of seed 5 (a dishwasher 57 degrees open) is driven into the door's
face at 0.1 m/s for 4 s; the contact force between finger and door, every 0.4 s.
Usage: python hooks.py COUNT OUT.jsonl
"""

import json
import sys

import numpy as np
import torch

import agent_aware_envs  # noqa: F401  (pins the numeric paths, registers the ids)
from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.collect import _place_floating_finger, collection_env, try_pose
from baselines.affordance.config import CollectConfig
from baselines.proposers import OracleProposer

CONFIG = CollectConfig(task="open", robot="floating_finger", episodes=12000, seed=0, shard_size=50, precheck="ik",
                       reward="interaction", interact_s=10.0, interaction="pose")
BANDS_DEG = {"shut": (0.0, 1.0), "10-30": (10.0, 30.0), "30-60": (30.0, 60.0)}


def hook_trials(count: int, envs: dict) -> list[dict]:
    """Part 1's lines, ``count`` seeds per band."""
    lines, found = [], dict.fromkeys(BANDS_DEG, 0)
    seed = 0
    while min(found.values()) < count:
        name = env_id(CONFIG.task, CONFIG.categories[seed % len(CONFIG.categories)])
        env = envs.setdefault(name, collection_env(CONFIG, name))
        obs, info = env.reset(seed=seed)
        start = float(np.degrees(info["object_qpos"][0]))
        band = next((b for b, (lo, hi) in BANDS_DEG.items() if lo <= start < hi), None)
        if band is not None and found[band] < count:
            found[band] += 1
            outcomes = []
            for pose in OracleProposer()._hook_poses(env.unwrapped.task_view().object_model)[:3]:
                obs, info = env.reset(seed=seed)
                outcome = try_pose(CONFIG, env, pose, obs, info, seed, seed)
                outcomes.append(dict(opened=bool(outcome.reward), moved_deg=round(outcome.moved_deg, 2)))
            lines.append(dict(part="hooks", seed=seed, env_id=name, band=band, start_deg=round(start, 1),
                              poses=outcomes))
            print(json.dumps(lines[-1]), flush=True)
        seed += 1
    return lines


def push_force(envs: dict) -> dict:
    """Part 2's line."""
    name = env_id(CONFIG.task, "dishwasher")
    env = envs.setdefault(name, collection_env(CONFIG, name))
    base = env.unwrapped
    env.reset(seed=5)
    model = base.task_view().object_model
    _place_floating_finger(base, OracleProposer()._hook_poses(model)[0])
    into_face = -0.1 * np.asarray(model.handle_normal, float)
    forces, door = [], []
    for step in range(200):
        action = np.zeros(6, dtype=np.float32)
        action[:3] = into_face
        *_, info = env.step(torch.as_tensor(action)[None])
        if step % 20 == 19:
            impulse = sum((np.asarray(point.impulse) for contact in base.scene.get_contacts()
                           if "finger" in (contact.bodies[0].entity.name, contact.bodies[1].entity.name)
                           for point in contact.points), np.zeros(3))
            forces.append(round(float(np.linalg.norm(impulse)) * base.sim_config.sim_freq, 1))
            door.append(round(float(np.degrees(float(info["object_qpos"][0]))), 2))
    return dict(part="push", seed=5, env_id=name, contact_force_n=forces, door_deg=door)


def main(count: int, out: str) -> None:
    """Both parts; their lines to ``out``."""
    torch.set_num_threads(1)
    envs = {}
    lines = hook_trials(count, envs) + [push_force(envs)]
    print(json.dumps(lines[-1]))
    with open(out, "w") as file:
        file.writelines(json.dumps(line) + "\n" for line in lines)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
