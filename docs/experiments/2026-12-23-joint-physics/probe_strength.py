"""How hard the oracle can push a door: the largest joint torque it applies to a door that does not give.

The door's friction is set far above anything the robot can give (500 N m, counterbalanced, so nothing else
loads the joint); the door then stands still and the holding spring's deflection from its anchor, times its
stiffness, is the torque the finger applies about the hinge. Recorded at every control step of the first N
closed-loop ``paper-table2`` (v1 seeds) episodes of each task, capped at 40 simulated seconds.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/probe_strength.py N
"""
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import agent_aware_envs  # noqa: F401
import baselines
from agent_aware_envs.objects.physics import HOLD_BAND, JointPhysics
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.policy import MPPIPolicy

HERE = Path(__file__).parent
WALL = JointPhysics(friction=500.0, damping=20.0, counterbalanced=True)


def strongest_push(spec: dict) -> dict:
    """The episode's largest torque on the door joint (N m), in the opening direction of its task."""
    env = gym.make(spec["env_id"], **{**spec["env_kwargs"], "joint_physics": WALL})
    base = env.unwrapped
    stiffness = WALL.friction / HOLD_BAND["revolute"]
    torques = []

    def record():
        torques.append(float(stiffness * (base.object._objs[0].qpos[0] - base._anchor_np[0])))

    policy = MPPIPolicy(baselines.make_agent("oracle"), env, closed_loop=True, seed=spec["seed"])
    result = run_episode(env, policy, spec["seed"], "oracle", max_time_s=40.0, on_step=record)
    env.close()
    sign = 1.0 if spec["task"] == "open" else -1.0
    pushed = sign * np.array(torques)
    return dict(id=spec["id"], task=spec["task"], category=spec["category"], reached=result.reached,
                max_torque=float(pushed.max()), p90_torque=float(np.percentile(pushed, 90)),
                travel_deg=float(np.degrees(result.final - result.start)))


if __name__ == "__main__":
    count = int(sys.argv[1])
    specs = [s for s in load_suite("paper-table2", version=1).run_specs() if s["closed_loop"]]
    chosen = [s for s in specs if s["task"] == "open"][:count] + [s for s in specs if s["task"] == "close"][:count]
    with open(HERE / "probe_strength.jsonl", "w") as handle:
        for spec in chosen:
            row = strongest_push(spec)
            print(json.dumps(row), flush=True)
            handle.write(json.dumps(row) + "\n")
