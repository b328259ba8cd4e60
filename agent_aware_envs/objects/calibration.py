"""Measure how the object joints respond to a constant push (the calibration in docs/objects-and-assets.md).

``measure_joint_response`` applies a constant joint torque (revolute) or force
(prismatic) to the movable part of a real task env, on top of the joint's own
friction, damping and (where it is not counterbalanced) weight, and reports the
speed it settles at and how far it travelled. ``JOINT_CASES``-style rows are
tabulated by ``calibration_table`` (``aae bench joints``).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

LEVER_ARM_M = 0.45
"""Typical handle distance from the hinge, used to express torques as finger forces."""


@dataclass(frozen=True)
class JointResponse:
    """What a constant push did.

    Attributes:
        speed: joint speed at the end (rad/s or m/s), as PhysX reports it.
        travel: joint value at the end minus at the start (rad or m).
    """

    speed: float
    travel: float


def measure_joint_response(env_id: str, seed: int, applied: float, seconds: float, joint_physics=None,
                           start: float | None = None) -> JointResponse:
    """The joint after ``seconds`` of a constant ``applied`` torque/force (0: left alone).

    ``joint_physics`` is the env's kwarg (None: its default); ``start`` a joint value to start from instead of
    the episode's (the holding friction anchored there).
    """
    env = gym.make(env_id, protocol="full", **({} if joint_physics is None else dict(joint_physics=joint_physics)))
    base = env.unwrapped
    env.reset(seed=seed)
    articulation = base.object._objs[0]
    if start is not None:
        base.place_object(start)
    before = float(articulation.qpos[0])
    original = base._before_simulation_step

    def pushed():
        original()
        articulation.set_qf(articulation.qf + np.float32(applied))

    base._before_simulation_step = pushed
    for _ in range(int(round(seconds * base.control_freq))):
        base.step(None)
    response = JointResponse(speed=float(articulation.qvel[0]), travel=float(articulation.qpos[0]) - before)
    env.close()
    return response


def calibration_table(cases, joint_physics=None) -> list[dict]:
    """Rows of measured speeds for ``cases``: (env_id, seed, applied, seconds) tuples."""
    rows = []
    for env_id, seed, applied, seconds in cases:
        response = measure_joint_response(env_id, seed, applied, seconds, joint_physics)
        rows.append(dict(env_id=env_id, seed=seed, applied=applied, seconds=seconds, speed=response.speed,
                         travel=response.travel))
    return rows
