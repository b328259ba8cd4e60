"""Where an agent's first proposal lies on paper-table3's open episodes, beside the handle.

For each open episode of paper-table3 (optionally one joint type), resets the env with the runner's seed and mode,
builds the runner's policy, and stops the episode at the agent's first proposal, the pose a fixed-pose episode keeps
to the end. Writes per episode the pose's distance to the handle's surface (its collision boxes and cylinders), its
offset from the handle's front face along that face's outward normal, the angle between the finger axis and that
normal (180 deg: pointing straight into the face), all from the object model at the proposal, and the finger axis
(world frame). The pose point stands 1 cm off the surface the agent chose, so a pose on the handle is about 1 cm
from it.
Usage: python first_poses.py AGENT OUT.jsonl [revolute|prismatic]
"""

import json
import sys

import gymnasium as gym
import numpy as np
import torch

import agent_aware_envs  # noqa: F401  (registers the ids)
import baselines
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.geometry import PrimitiveSet, min_signed_distance
from policies.policy import MPPIPolicy


class FirstPose(Exception):
    """Raised with the first proposal, to end the episode there."""

    def __init__(self, record: dict):
        super().__init__("first proposal taken")
        self.record = record


class StopAtFirstPose:
    """The agent, ending the episode with its first proposal beside the handle."""

    def __init__(self, agent):
        self.agent = agent

    def propose(self, observation, context):
        """Raise :class:`FirstPose` with the first pose the agent proposes (the policy takes the first)."""
        poses = self.agent.propose(observation, context)
        if not poses:
            raise FirstPose(dict(pose=None))
        model = context.object_model
        handle, normal = np.asarray(model.handle_point, float), np.asarray(model.handle_normal, float)
        pose = poses[0]
        shapes = [PrimitiveSet.from_primitives(model.handle_geometry, kind, torch.float64)
                  for kind in ("box", "cylinder")]
        surface = float(min_signed_distance(shapes, torch.as_tensor(pose.point, dtype=torch.float64)))
        angle = np.degrees(np.arccos(np.clip(pose.rotation[:, 2] @ normal, -1.0, 1.0)))
        raise FirstPose(dict(pose=dict(point=np.round(pose.point, 4).tolist(), to_handle_surface_m=round(surface, 4),
                                       along_normal_m=round(float((pose.point - handle) @ normal), 4),
                                       finger_to_normal_deg=round(float(angle), 1),
                                       finger_axis=np.round(pose.rotation[:, 2], 4).tolist())))


def main(agent: str, out: str, joint_type: str | None = None) -> None:
    """Write one JSON line per open episode of paper-table3 (of ``joint_type`` if given) to ``out``."""
    torch.set_num_threads(1)
    specs = [e for e in load_suite("paper-table3").episodes
             if e.task == "open" and joint_type in (None, e.joint_type)]
    envs = {}  # one per task id and protocol, as the runner keeps them
    with open(out, "w") as file:
        for spec in specs:
            key = (spec.env_id, json.dumps(spec.env_kwargs, sort_keys=True))
            if key not in envs:
                envs[key] = gym.make(spec.env_id, **spec.env_kwargs)
            env = envs[key]
            policy = MPPIPolicy(StopAtFirstPose(baselines.make_agent(agent)), env, closed_loop=spec.closed_loop,
                                seed=spec.seed)
            try:
                run_episode(env, policy, spec.seed, agent, max_time_s=spec.max_time_s)
                record = dict(pose=None)  # ended before any proposal
            except FirstPose as first:
                record = first.record
            line = dict(id=spec.id, agent=agent, joint_type=spec.joint_type, category=spec.category,
                        closed_loop=spec.closed_loop, **record)
            file.write(json.dumps(line) + "\n")
            file.flush()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], *sys.argv[3:])
