"""Why the oracle's hooked pull fails on closed safes: the joints' static strength beside what happens at the handle.

For each of the behaviour suite's safe-opening episodes (v2: ``sturdy-weighted``), under the episode's own physics:

1. the static pull: for the oracle's first proposal's top hook candidates, the largest force along the door's opening
   motion at the finger tip before any joint reaches its effort limit (tau = J^T f), at the configuration its
   resolved-rate reach ends in;
2. the episode itself (closed loop, as the suite runs it), and over its interacting steps: the torque the finger puts
   on the hinge (the holding spring's deflection times its stiffness), how far the tip is from the pose it tracks
   (attached to the part), and how often each arm joint is at its effort limit.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/probe_hook.py > probe_hook.log
"""
# isort: off
import agent_aware_envs  # noqa: F401  first: it pins the numeric paths, so the episodes replay the committed run's
# isort: on
import gymnasium as gym
import numpy as np
import torch

import baselines
from agent_aware_envs.objects.physics import HOLD_BAND, resolve_joint_physics
from agent_aware_envs.robots.agents import ARM_EFFORT_LIMIT, BASE_EFFORT_LIMIT
from baselines.proposers import APPROACH_DISTANCE, OracleProposer
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.ik_prior import ResolvedRatePrior
from policies.policy import MPPIPolicy
from policies.robot_model import RobotModel

EFFORT = np.concatenate([BASE_EFFORT_LIMIT, ARM_EFFORT_LIMIT])
AT_LIMIT = 0.97
"""A joint counts as at its effort limit from this fraction of it."""


def static_pulls(base, count: int = 6) -> list[float]:
    """The largest tip force (N) along the opening motion for the oracle's ``count`` best-ranked hook candidates."""
    model, robot = base.object_model, RobotModel.from_agent(base.agent)
    q = base.agent.robot.get_qpos()[0].to(robot.dtype)
    oracle = OracleProposer()
    ranked = oracle.rank_by_reach(oracle._hook_poses(model), model, robot, q.numpy())
    lever = model.hook_point - model.origin
    opening = np.cross(model.axis, lever)
    opening = torch.tensor(opening / np.linalg.norm(opening), dtype=robot.dtype)
    effort, prior, pulls = torch.tensor(EFFORT, dtype=robot.dtype), ResolvedRatePrior(robot), []
    for candidate in ranked[:count]:
        pose = torch.tensor(candidate.matrix, dtype=robot.dtype)[None]
        approach = pose.clone()
        approach[:, :3, 3] -= pose[:, :3, 2] * APPROACH_DISTANCE
        reached = prior.solve(prior.solve(q, approach, duration_s=4.0)[:, -1], pose, duration_s=2.0)[0, -1]
        _, _, jacobian = robot.tip_jacobian(reached)
        torque_per_newton = (jacobian[:3].T @ opening).abs().clamp(min=1e-9)
        pulls.append(float((effort / torque_per_newton).min()))
    return pulls


def episode_at_the_handle(spec: dict) -> str:
    """One line: the episode's outcome and its interacting steps' torque, tip distance and joints at their limits."""
    env = gym.make(spec["env_id"], **spec["env_kwargs"])
    base = env.unwrapped
    _, physics = resolve_joint_physics(spec["env_kwargs"]["joint_physics"], spec["joint_type"])
    stiffness = physics.friction / HOLD_BAND[spec["joint_type"]]
    policy = MPPIPolicy(baselines.make_agent("oracle"), env, closed_loop=spec["closed_loop"], seed=spec["seed"])
    rows = []

    def record():
        if not policy.history or policy.history[-1]["phase"] != "interacting":
            return
        part, robot = base.object._objs[0], base.agent.robot._objs[0]
        tip = base.agent.ee_link.pose.p[0].numpy()
        # the pose as the controller tracks it: attached to the part as it moves
        target = policy._part_motion(float(part.qpos[0]) - policy.pose_object_q) @ policy.pose.matrix
        rows.append((stiffness * float(part.qpos[0] - base._anchor_np[0]),
                     float(np.linalg.norm(tip - target[:3, 3])), np.abs(robot.qf) >= AT_LIMIT * EFFORT))

    result = run_episode(env, policy, spec["seed"], "oracle", max_time_s=spec["max_time_s"], on_step=record)
    env.reset(seed=spec["seed"])  # the episode's start again, for the static pulls
    pulls = static_pulls(base)
    env.close()
    torque = np.array([r[0] for r in rows])
    distance = np.array([r[1] for r in rows])
    at_limit = np.array([r[2] for r in rows]).mean(0)[3:]
    return (f"{spec['id']} {spec['category']}: {'success' if result.success else result.reason} "
            f"at {result.time_s:.2f} s, "
            f"{len(rows)} interacting steps; static pull of the top 6 hook candidates "
            f"{', '.join(f'{p:.0f}' for p in pulls)} N; hinge torque p10/p50/p90/max "
            f"{'/'.join(f'{v:.1f}' for v in np.percentile(torque, [10, 50, 90]))}/{torque.max():.1f} N m "
            f"(> +10: {(torque > 10).sum()} steps, < -10: {(torque < -10).sum()}); tip more than 5 cm off its pose "
            f"{(distance > 0.05).mean():.0%} of them; panda_joint1-7 at their effort limit "
            f"{' '.join(f'{v:.0%}' for v in at_limit)} of them")


if __name__ == "__main__":
    torch.set_num_threads(1)  # as the leaderboard's workers run: the outcomes are then the committed run's
    for spec in load_suite("behaviour").run_specs():
        if spec["task"] == "open" and spec["category"] == "safe":
            print(episode_at_the_handle(spec), flush=True)
