"""Where a pose-module opener puts its poses on paper-table4's ovens, and which of them opened: a checkpoint's.

As `2026-12-21-open-poses/poses.py` (the runner's episode, same seeds; per proposal the pose's distance to the
handle's surface, to the centre of its front face, and its offset along the face's outward normal), with the agent
`agent_aware` on CHECKPOINT for both tasks.
Usage: python first_poses.py CHECKPOINT N OUT.jsonl
"""

import json
import sys
from pathlib import Path

import gymnasium as gym
import torch

import agent_aware_envs  # noqa: F401  (registers the ids)
import baselines
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.policy import MPPIPolicy

sys.path.insert(0, str(Path(__file__).parents[1] / "2026-12-21-open-poses"))
from poses import Recorded  # noqa: E402  (the earlier record's recorder)


def main(checkpoint: str, count: int, out: str) -> None:
    """Run the first ``count`` open episodes and write one JSON line each to ``out``."""
    torch.set_num_threads(1)
    specs = [e for e in load_suite("paper-table4").episodes if e.task == "open"][:count]
    env = gym.make(specs[0].env_id, **specs[0].env_kwargs)
    with open(out, "w") as file:
        for spec in specs:
            agent = Recorded(baselines.make_agent("agent_aware", checkpoint=checkpoint))
            policy = MPPIPolicy(agent, env, closed_loop=spec.closed_loop, seed=spec.seed)
            result = run_episode(env, policy, spec.seed, "agent_aware", max_time_s=spec.max_time_s)
            line = dict(id=spec.id, seed=spec.seed, success=result.success, reason=result.reason,
                        interactions=result.interactions, motions=result.motions, reached=result.reached,
                        poses=agent.proposals)
            file.write(json.dumps(line) + "\n")
            file.flush()
            print(spec.id, result.success, result.reason, [p["to_handle_surface_m"] for p in agent.proposals],
                  flush=True)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
