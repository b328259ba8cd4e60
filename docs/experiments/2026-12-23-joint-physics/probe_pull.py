"""Why the oracle's hooked finger pulls so little: the pull on a door that does not give, and the wrist meanwhile.

As ``probe_strength.py`` (the door at 500 N m friction, so the holding spring's deflection is the finger's torque
about the hinge), for one ``paper-table2`` (v1) episode, with the PI controller's gains on the wrist joints
(``panda_joint5``-``7``) multiplied by ``--wrist-gain`` and its anti-windup bound set by ``--integral-limit``.
Prints the episode's three strongest pulls and, at the strongest, the wrist joint speeds beside their commands.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/probe_pull.py EPISODE_ID [--wrist-gain G]
     [--integral-limit L]
"""
import argparse

import gymnasium as gym
import numpy as np

import agent_aware_envs  # noqa: F401
import agent_aware_envs.robots.agents as agents
import agent_aware_envs.robots.pi_controller as pi_controller
import baselines
from agent_aware_envs.objects.physics import HOLD_BAND, JointPhysics
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.policy import MPPIPolicy

WALL = JointPhysics(friction=500.0, damping=20.0, counterbalanced=True)
WRIST = slice(7, 10)
"""The wrist joints' places in the robot's 10 inputs (3 base, then panda_joint1-7)."""


def with_wrist_gain(gain: float):
    """The robot's PI modes with the wrist joints' k_d and k_i multiplied by ``gain``."""
    original = agents._pi_modes

    def scaled(lower, upper, kd, ki, **rest):
        kd, ki = np.array(kd, dtype=float), np.array(ki, dtype=float)
        kd[WRIST], ki[WRIST] = kd[WRIST] * gain, ki[WRIST] * gain
        return original(lower, upper, kd, ki, **rest)

    return scaled


def main() -> None:
    """Run the episode and print its strongest pulls (see the module docstring)."""
    parser = argparse.ArgumentParser()
    parser.add_argument("episode")
    parser.add_argument("--wrist-gain", type=float, default=1.0)
    parser.add_argument("--integral-limit", type=float, default=pi_controller.PIJointVelControllerConfig.integral_limit)
    args = parser.parse_args()
    agents._pi_modes = with_wrist_gain(args.wrist_gain)
    pi_controller.PIJointVelControllerConfig.integral_limit = args.integral_limit
    spec = next(s for s in load_suite("paper-table2", version=1).run_specs() if s["id"] == args.episode)
    env = gym.make(spec["env_id"], **{**spec["env_kwargs"], "joint_physics": WALL})
    base = env.unwrapped
    stiffness = WALL.friction / HOLD_BAND["revolute"]
    policy = MPPIPolicy(baselines.make_agent("oracle"), env, closed_loop=True, seed=spec["seed"])
    commands, rows = {}, []
    act = policy.act

    def logged_act(obs):
        commands["last"] = np.asarray(act(obs), dtype=float)
        return commands["last"]

    def record():
        part, robot = base.object._objs[0], base.agent.robot._objs[0]
        torque = float(stiffness * (part.qpos[0] - float(base._anchors()[0, 0])))
        rows.append((float(base.elapsed_steps[0]) / base.control_freq, torque, robot.qvel[WRIST].copy(),
                     commands.get("last", np.zeros(10))[WRIST]))

    policy.act = logged_act
    run_episode(env, policy, spec["seed"], "oracle", max_time_s=30.0, on_step=record)
    sign = 1.0 if spec["task"] == "open" else -1.0
    strongest = sorted(rows, key=lambda row: -sign * row[1])[:3]
    print(f"{args.episode} ({spec['task']} {spec['category']}), wrist gain x{args.wrist_gain:g}, integral limit "
          f"{args.integral_limit:g}: strongest pulls " + ", ".join(f"{sign * r[1]:.1f} N m at {r[0]:.2f} s"
                                                                    for r in strongest))
    t, _, speed, command = strongest[0]
    print(f"  at {t:.2f} s: wrist speeds {np.round(speed, 2).tolist()} rad/s, "
          f"commanded {np.round(command, 2).tolist()}")
    env.close()


if __name__ == "__main__":
    main()
