"""Which of ee_aware's first poses on paper-table1's first 200 episodes each IK rule refuses.

For every episode: reset the env with the suite's seed, let MPPIPolicy ask ``ee_aware`` for its first pose, and
judge that pose from the robot's start configuration by three IK rules:

- ``suite``: policies.ik.solve_pose_ik with its defaults;
- ``stall``: the same, but a start is given up as the paper authors' solver does it: every 10 steps the moving
  average of the last 20 errors must have fallen by 10% since the last check;
- ``world_axes``: the suite's solver, then the authors' base test: refused where the finger tip is within the
  base's half-length along the world x axis OR within its half-width along world y (this robot's base size).

Writes one JSON line per episode (id, the rules' verdicts, and whether ee_aware reached its pose in the committed
result file). Run from the repository root: python docs/experiments/2026-12-21-ik-rules/measure.py OUT.jsonl
"""

import json
import sys

import gymnasium as gym
import numpy as np
import torch

import agent_aware_envs  # noqa: F401
import baselines
import policies.ik as ik
from agent_aware_envs.robots.urdf import BASE_SIZE
from leaderboard.runner import read_result_file
from leaderboard.suites import load_suite
from policies.policy import MPPIPolicy


def authors_stall_round(robot, starts, pose, config):
    """ik._solve_round with the authors' give-up rule instead of the suite's."""
    q = starts.clone()
    lower, upper = robot.joint_lower.to(q.dtype), robot.joint_upper.to(q.dtype)
    target = torch.cat([pose[:3, 3], pose[:3, 2]])
    identity = torch.eye(6, dtype=q.dtype)
    active = torch.ones(q.shape[0], dtype=torch.bool)
    error = torch.full((q.shape[0],), float("inf"), dtype=q.dtype)
    window, last_average = [], torch.full((q.shape[0],), 1000.0, dtype=q.dtype)
    for iteration in range(1, config.max_iterations + 1):
        tip, axis, jacobian = robot.tip_jacobian(q[active], config.jacobian_step)
        residual = target - torch.cat([tip, axis], dim=-1)
        error[active] = residual.norm(dim=-1)
        window = (window + [error.clone()])[-20:]
        stalled = torch.zeros_like(active)
        if (iteration - 1) % 10 == 0 and iteration > 1:
            average = torch.stack(window).mean(dim=0)
            improved = average < last_average * 0.9
            stalled = ~improved
            last_average = torch.where(improved, average, last_average)
        still = (error >= config.tolerance)[active] & ~stalled[active]
        active[active.clone()] = still
        ok = (error < config.tolerance) & ~ik.over_footprint(robot, q, pose[:3, 3], config.footprint_margin)
        if ok.any() or not active.any():
            return q, error, ok, iteration
        jacobian, residual = jacobian[still], residual[still]
        gram = jacobian @ jacobian.transpose(-1, -2) + config.damping**2 * identity
        step = (jacobian.transpose(-1, -2) @ torch.linalg.solve(gram, residual[..., None]))[..., 0]
        step = step * (config.max_step / step.norm(dim=-1, keepdim=True).clamp_min(config.max_step))
        moved = (robot.input_to_joint_velocity(q[active]) @ step[..., None])[..., 0]
        q[active] = torch.minimum(torch.maximum(q[active] + moved, lower), upper)
    ok = (error < config.tolerance) & ~ik.over_footprint(robot, q, pose[:3, 3], config.footprint_margin)
    return q, error, ok, config.max_iterations


def world_axes_refused(robot, q, point):
    """The authors' base test: the tip within the base's half-length along world x or its half-width along y."""
    ix, iy, _ = robot.base_index
    return bool(abs(point[0] - q[ix]) < BASE_SIZE[0] / 2 or abs(point[1] - q[iy]) < BASE_SIZE[1] / 2)


class FirstPose(Exception):
    """Carries ee_aware's first pose and its context out of the policy's first step."""


class Recorder:
    """ee_aware, recording its first pose and context, then stopping the episode."""

    def __init__(self):
        self.agent = baselines.make_agent("ee_aware")

    def propose(self, observation, context):
        """Stop at the first proposal, carrying it out."""
        pose = self.agent.propose(observation, context)[0]
        raise FirstPose(pose, context)


def main(out):
    """Judge each of the 200 first poses by the three rules; one JSON line per episode into ``out``."""
    torch.set_num_threads(1)
    specs = load_suite("paper-table1").episodes[:200]
    episodes = [e.to_json() for e in read_result_file("leaderboard/results/paper-table1/ee_aware.jsonl")[1]]
    reached = {e["id"]: bool(e["reached"] and e["reached"][0]) for e in episodes}
    envs = {}
    suite_solver = ik._solve_round
    with open(out, "w") as file:
        for spec in specs:
            key = (spec.env_id, json.dumps(spec.env_kwargs, sort_keys=True))
            env = envs.setdefault(key, gym.make(spec.env_id, **spec.env_kwargs))
            obs, info = env.reset(seed=spec.seed)
            policy = MPPIPolicy(Recorder(), env, closed_loop=spec.closed_loop, seed=spec.seed)
            policy.reset(obs, info)
            try:
                policy.act(obs)
                raise RuntimeError(f"{spec.id}: no pose was asked for at the first step")
            except FirstPose as stop:
                pose, context = stop.args
            verdict = {}
            for rule in ("suite", "stall"):
                ik._solve_round = suite_solver if rule == "suite" else authors_stall_round
                result = ik.solve_pose_ik(context.robot, pose.matrix, context.robot_q, np.random.default_rng(0))
                verdict[rule] = "" if result.success else result.reason
                if rule == "suite":
                    verdict["world_axes"] = ("" if result.success and not world_axes_refused(
                        context.robot, result.q, pose.matrix[:3, 3]) else "refused")
                    verdict["suite_iterations"] = result.iterations
            ik._solve_round = suite_solver
            line = dict(id=spec.id, task=spec.task, reached=reached[spec.id], **verdict)
            file.write(json.dumps(line) + "\n")
            file.flush()
            print(line, flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
