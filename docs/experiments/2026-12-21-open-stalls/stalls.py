"""Would the closed-loop scheduler have given up the poses that open a door in fixed pose?

Reruns fixed-pose open episodes of paper-table2 that succeeded in a committed result file (same seeds, so the same
first pose), and replays each one's history through a closed-loop TaskScheduler: the first time that scheduler would
have called the interaction a stall (the door's cost (q - q*)^2 improving by less than 10% over 5 s) is recorded with
the door's angle then. Each seed is then run again in closed loop, where that stall makes the robot back off and ask
for a new pose. One JSON line per episode.
Usage: python stalls.py RESULTS.jsonl COUNT OUT.jsonl
"""

import json
import math
import sys

import gymnasium as gym
import torch

import agent_aware_envs  # noqa: F401  (registers the ids)
import baselines
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.policy import MPPIPolicy
from policies.scheduler import Phase, SchedulerConfig, TaskScheduler


def first_stall(history: list[dict], target: float, tolerance: float) -> dict | None:
    """Time (s) and door angle (deg) at which a closed-loop scheduler fed this history first calls a stall."""
    shadow = TaskScheduler(SchedulerConfig(closed_loop=True))
    shadow.reset(target, tolerance, 0.0)
    shadow.pose_received(0.0)
    for step in history:
        if shadow.update(step["time"], step["object_q"], step["phase"] == Phase.INTERACTING.value) is Phase.BACKING_OFF:
            return dict(time_s=round(step["time"], 2), angle_deg=round(math.degrees(step["object_q"]), 1))
    return None


def run(env, agent: str, spec, closed_loop: bool):
    """The policy and result of ``spec`` run as the leaderboard runs it, in the mode asked for."""
    policy = MPPIPolicy(baselines.make_agent(agent), env, closed_loop=closed_loop, seed=spec.seed)
    return policy, run_episode(env, policy, spec.seed, agent, max_time_s=spec.max_time_s)


def main(results: str, count: int, out: str) -> None:
    """Rerun the first ``count`` fixed-pose open successes of ``results`` and write one line each to ``out``."""
    torch.set_num_threads(1)
    lines = [json.loads(line) for line in open(results)]
    agent, suite = lines[0]["header"]["agent"], lines[0]["header"]["suite"]
    specs = {spec.id: spec for spec in load_suite(suite).episodes}
    succeeded = [specs[line["episode"]["id"]] for line in lines[1:] if line["episode"]["success"]]
    chosen = [spec for spec in succeeded if spec.task == "open" and not spec.closed_loop][:count]
    envs = {}
    with open(out, "w") as file:
        for spec in chosen:
            env = envs.setdefault(spec.env_id, gym.make(spec.env_id, **spec.env_kwargs))
            policy, fixed = run(env, agent, spec, closed_loop=False)
            first_interaction = next((s["time"] for s in fixed.history if s["phase"] == Phase.INTERACTING.value), None)
            stall = first_stall(fixed.history, fixed.target, policy.scheduler.tolerance)
            _, closed = run(env, agent, spec, closed_loop=True)
            line = dict(id=spec.id, agent=agent, seed=spec.seed, category=spec.category,
                        fixed=dict(success=fixed.success, reason=fixed.reason, time_s=round(fixed.time_s, 2),
                                   interaction_from_s=first_interaction, first_stall=stall),
                        closed=dict(success=closed.success, reason=closed.reason, time_s=round(closed.time_s, 2),
                                    interactions=closed.interactions, motions=closed.motions))
            file.write(json.dumps(line) + "\n")
            file.flush()
            print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
