"""The holding friction: a door under its weight for 60 s, a push's steady speed; PhysX's own joint friction.

PhysX's joint friction (``set_friction``) is measured with the holding drive off, under the same loads.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/probe_hold.py
"""
import math

import gymnasium as gym
import numpy as np

import agent_aware_envs  # noqa: F401


def run(env_id, seed, joint_physics, start, applied, seconds, native_friction=None):
    """(joint value, speed, door mass) after ``seconds`` from ``start`` under a constant ``applied`` joint torque."""
    env = gym.make(env_id, protocol="full", joint_physics=joint_physics)
    base = env.unwrapped
    env.reset(seed=seed)
    part = base.object._objs[0]
    joint = part.get_active_joints()[0]
    base.place_object(start)
    original = base._before_simulation_step
    if native_friction is not None:
        joint.set_drive_properties(stiffness=0.0, damping=0.0, force_limit=0.0, mode="force")
        joint.set_friction(native_friction)
    damping = np.float32(base.object_spec.physics.damping)

    def pushed():
        if native_friction is None:
            original()
        else:
            part.set_qf(-damping * part.qvel)
        part.set_qf(part.qf + np.float32(applied))

    base._before_simulation_step = pushed
    for _ in range(int(round(seconds * base.control_freq))):
        base.step(None)
    q, qd = float(part.qpos[0]), float(part.qvel[0])
    mass = part.get_links()[1].get_mass()
    env.close()
    return q, qd, mass


print("A door left under its own weight, 60 s")
for env_id, seed in (("AgentAware/OpenOven-v0", 1100000), ("AgentAware/OpenDishwasher-v0", 1100001)):
    for physics in ("calibrated-weighted", "friction-weighted", "paper-weighted", "paper-balanced", "damping-weighted"):
        for start in (math.radians(45), math.radians(85)):
            q, qd, mass = run(env_id, seed, physics, start, 0.0, 60.0)
            print(f"  {env_id} {physics:20s} door {mass:.1f} kg left at {math.degrees(start):.0f} deg: after 60 s "
                  f"{math.degrees(q):7.3f} deg, reported speed {math.degrees(qd):8.4f} deg/s", flush=True)
print("A constant push from 6 deg (oven 1100000, no weight), speed after the time given")
for physics, applied, seconds in (("calibrated-balanced", 0.9, 3.0), ("calibrated-balanced", 1.5, 3.0),
                                  ("calibrated-balanced", 3.0, 0.6), ("paper-balanced", 39.0, 3.0),
                                  ("paper-balanced", 50.0, 1.0), ("paper-balanced", 60.0, 0.6)):
    q, qd, _ = run("AgentAware/OpenOven-v0", 1100000, physics, 0.1, applied, seconds)
    print(f"  push {applied:5.1f} N m on {physics}: {qd:.4f} rad/s after {seconds} s; "
          f"(push - damping x speed) = {applied - (2.0 if physics.startswith('cal') else 20.0) * qd:.2f} N m",
          flush=True)
print("PhysX's joint friction coefficient instead (holding drive off, paper damping 20), oven 1100000")
for coefficient in (0.05, 0.5, 5.0, 40.0):
    q, qd, _ = run("AgentAware/OpenOven-v0", 1100000, "paper-weighted", math.radians(45), 0.0, 10.0, coefficient)
    held = run("AgentAware/OpenOven-v0", 1100000, "paper-balanced", 0.1, 30.0, 0.6, coefficient)
    print(f"  coefficient {coefficient:5.2f}: weighted door left at 45 deg is at {math.degrees(q):.2f} deg after 10 s; "
          f"balanced door under a 30 N m push moves at {held[1]:.3f} rad/s (no friction: {(30 / 20):.3f} steady)",
          flush=True)
