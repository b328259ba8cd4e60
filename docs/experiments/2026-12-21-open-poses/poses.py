"""Where the shipped agent_aware opener puts its poses on paper-table4's ovens, and which of them opened.

Reruns the first N open episodes of paper-table4 (the runner's episode, same seeds) and writes, per proposal, the
pose's distance to the handle's surface (its collision boxes and cylinders), to the centre of its front face, and its
offset from that face along the face's outward normal, all from the object model at the moment of the proposal. The
pose point stands 1 cm off the surface the network chose, so a pose on the handle is about 1 cm from it.
Usage: python poses.py N OUT.jsonl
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


class Recorded:
    """The agent, recording each proposal's pose beside the handle's front-face centre and normal at that moment."""

    def __init__(self, agent):
        self.agent, self.proposals = agent, []

    def propose(self, observation, context):
        """The agent's poses, the first recorded."""
        poses = self.agent.propose(observation, context)
        model = context.object_model
        handle, normal = np.asarray(model.handle_point, float), np.asarray(model.handle_normal, float)
        if not poses:
            return poses
        point = poses[0].point  # the policy takes the first
        offset = point - handle
        shapes = [PrimitiveSet.from_primitives(model.handle_geometry, kind, torch.float64)
                  for kind in ("box", "cylinder")]
        surface = float(min_signed_distance(shapes, torch.as_tensor(point, dtype=torch.float64)))
        self.proposals.append(dict(point=np.round(point, 4).tolist(), to_handle_surface_m=round(surface, 4),
                                   to_handle_m=round(float(np.linalg.norm(offset)), 4),
                                   along_normal_m=round(float(offset @ normal), 4)))
        return poses


def main(count: int, out: str) -> None:
    """Run the first ``count`` open episodes and write one JSON line each to ``out``."""
    torch.set_num_threads(1)
    suite = load_suite("paper-table4")
    specs = [e for e in suite.episodes if e.task == "open"][:count]
    env = gym.make(specs[0].env_id, **specs[0].env_kwargs)
    with open(out, "w") as file:
        for spec in specs:
            agent = Recorded(baselines.make_agent("agent_aware"))
            policy = MPPIPolicy(agent, env, closed_loop=spec.closed_loop, seed=spec.seed)
            result = run_episode(env, policy, spec.seed, "agent_aware", max_time_s=spec.max_time_s)
            poses = agent.proposals
            line = dict(id=spec.id, seed=spec.seed, success=result.success, reason=result.reason,
                        interactions=result.interactions, motions=result.motions, reached=result.reached, poses=poses)
            file.write(json.dumps(line) + "\n")
            file.flush()
            print(spec.id, result.success, result.reason, [p["to_handle_m"] for p in poses], flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
