"""Whether the hook holds when the pull is a plain resolved-rate law instead of MPPI's interacting mode.

For each of the behaviour suite's episodes the oracle fails under the default (v2: ``sturdy-weighted``), and the one
closed safe it opens, the episode is run three ways, closed loop as the suite runs it:

1. ``mppi``: the oracle as committed (MPPI's interacting mode, the resolved-rate candidate among its samples);
2. ``law-15``: while interacting, the command is the resolved-rate law itself (``policies.ik_prior``, gain 2 1/s), aimed
   as MPPI's candidate is, at the pose attached to the part carried 15 degrees toward the target;
3. ``law-5``: the same law with gain 6 1/s, aimed 5 degrees ahead
(and, on request, ``law-15-fast``: gain 6 1/s, 15 degrees ahead; ``law-5-stiff``: gain 18 1/s, 5 degrees ahead).

Reaching is MPPI's in all three; while the law pulls, MPPI still plans each step, unused, so it is warm when
reaching resumes. Each line: the outcome, the simulated time, the largest joint value reached, and how
far the finger tip ended up from the pose it tracks (along the handle's normal, the hook's entry direction, and the
side).

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/probe_pull_law.py > probe_pull_law.log
(``WAY [SHARD COUNT]`` or ``WAY ID...``, e.g. ``law-5 0 2`` and ``law-5 1 2`` side by side into
``probe_pull_law-behaviour.log``: every episode of the behaviour suite run that way, those whose index is SHARD
modulo COUNT.)
"""
# isort: off
import agent_aware_envs  # noqa: F401  first: it pins the numeric paths, so the episodes replay the committed run's
# isort: on
import sys
from dataclasses import replace

import gymnasium as gym
import numpy as np
import torch

import baselines
from agent_aware_envs.protocols import per_degree
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.ik_prior import ResolvedRateConfig, ResolvedRatePrior
from policies.policy import MPPIPolicy
from policies.scheduler import Phase

EPISODES = ("behaviour/00004", "behaviour/00014", "behaviour/00024", "behaviour/00026", "behaviour/00034")
LAWS = {"law-15": (15.0, 2.0), "law-5": (5.0, 6.0), "law-15-fast": (15.0, 6.0), "law-5-stiff": (5.0, 18.0)}
"""Pull laws: (degrees ahead, gain 1/s)."""


class LawPolicy(MPPIPolicy):
    """The oracle's policy with the interacting command replaced by the resolved-rate law (reaching unchanged)."""

    def __init__(self, *args, step_deg: float, gain: float, **kwargs):
        super().__init__(*args, **kwargs)
        self.step_deg = step_deg
        self.law = ResolvedRatePrior(self.robot, replace(ResolvedRateConfig(), gain=gain))

    def _optimize(self, state, phase):
        if phase is not Phase.INTERACTING or self.pose.waypoints:
            return super()._optimize(state, phase)
        pose = self._part_motion(state.object_q - self.pose_object_q) @ self.pose.matrix
        joint = self.base.object_spec.joint
        reach = self.step_deg * per_degree(joint.type, joint.range)
        towards = min(max(self.scheduler.target - state.object_q, -reach), reach)
        aim = torch.from_numpy((self._part_motion(towards) @ pose).astype(np.float32))
        super()._optimize(state, phase)  # MPPI keeps planning (unused), so its sequence is warm when reaching resumes
        return self.law.velocity(state.q, aim).clone()


def run(spec: dict, way: str) -> str:
    """One line: the episode run ``way`` (see the module docstring)."""
    env = gym.make(spec["env_id"], **spec["env_kwargs"])
    base = env.unwrapped
    kwargs = dict(closed_loop=spec["closed_loop"], seed=spec["seed"])
    oracle = baselines.make_agent("oracle")
    if way == "mppi":
        policy = MPPIPolicy(oracle, env, **kwargs)
    else:
        step_deg, gain = LAWS[way]
        policy = LawPolicy(oracle, env, step_deg=step_deg, gain=gain, **kwargs)
    furthest = [0.0]

    def record():
        furthest[0] = max(furthest[0], abs(float(base.object._objs[0].qpos[0]) - float(base.start_qpos[0])))

    result = run_episode(env, policy, spec["seed"], "oracle", max_time_s=spec["max_time_s"], on_step=record)
    model = base.object_model
    change = float(base.object._objs[0].qpos[0]) - policy.pose_object_q
    target = policy._part_motion(change) @ policy.pose.matrix
    carried = policy._part_motion(change)[:3, :3]
    normal, entry = carried @ model.handle_normal, carried @ model.hook_direction
    offset = base.agent.ee_link.pose.p[0].numpy() - target[:3, 3]
    env.close()
    unit = "deg" if spec["joint_type"] == "revolute" else "m"
    scale = np.degrees(1.0) if unit == "deg" else 1.0
    return (f"{spec['id']} {spec['category']} {way}: {'success' if result.success else result.reason} at "
            f"{result.time_s:.2f} s, {result.interactions} interactions, furthest {furthest[0] * scale:.2f} {unit}; "
            f"tip off its pose (normal, entry, side) {offset @ normal:+.3f} {offset @ entry:+.3f} "
            f"{offset @ np.cross(entry, normal):+.3f} m")


if __name__ == "__main__":
    torch.set_num_threads(1)  # as the leaderboard's workers run: the mppi lines are then the committed run's
    specs = load_suite("behaviour").run_specs()
    if len(sys.argv) > 1:
        way, picked = sys.argv[1], sys.argv[2:]
        if picked and picked[0].startswith("behaviour/"):
            chosen = [spec for spec in specs if spec["id"] in picked]
        else:
            shard, count = map(int, picked or (0, 1))
            chosen = specs[shard::count]
        for spec in chosen:
            print(run(spec, way), flush=True)
    else:
        by_id = {spec["id"]: spec for spec in specs}
        for episode in EPISODES:
            for way in ("mppi", "law-15", "law-5"):
                print(run(by_id[episode], way), flush=True)
