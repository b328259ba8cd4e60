"""Measure how the object joints respond to a constant push (the calibration in docs/objects-and-assets.md).

``measure_joint_response`` applies a constant joint torque (revolute) or force
(prismatic) to the movable part of a real task env, on top of the joint's own
friction and damping, and reports the speed it settles at.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

LEVER_ARM_M = 0.45
"""Typical handle distance from the hinge, used to express torques as finger forces."""


def measure_joint_response(env_id: str, seed: int, applied: float, seconds: float) -> float:
    """Joint speed (rad/s or m/s) after ``seconds`` of a constant ``applied`` torque/force."""
    env = gym.make(env_id, protocol="full")
    base = env.unwrapped
    env.reset(seed=seed)
    articulation = base.object._objs[0]
    original = base._before_simulation_step

    def pushed():
        original()
        articulation.set_qf(articulation.qf + np.float32(applied))

    base._before_simulation_step = pushed
    for _ in range(int(round(seconds * base.control_freq))):
        base.step(None)
    speed = float(articulation.qvel[0])
    env.close()
    return speed


def calibration_table(cases) -> list[dict]:
    """Rows of measured speeds for ``cases``: (env_id, seed, applied, seconds) tuples."""
    rows = []
    for env_id, seed, applied, seconds in cases:
        rows.append(dict(env_id=env_id, seed=seed, applied=applied, seconds=seconds,
                         speed=measure_joint_response(env_id, seed, applied, seconds)))
    return rows
