import json, sys, os
import agent_aware_envs.robots.pi_controller as pc
pc.PIJointVelControllerConfig.integral_limit = float(os.environ.get("ILIM", "0.2"))
import numpy as np
import agent_aware_envs.robots.agents as ag
_orig = ag._pi_modes
GAIN = float(os.environ.get("WRIST_GAIN", "1"))
def _scaled(lower, upper, kd, ki, **rest):
    kd, ki = np.array(kd, dtype=float), np.array(ki, dtype=float)
    first = int(os.environ.get("FIRST", "7")); kd[first:] *= GAIN; ki[first:] *= GAIN
    return _orig(lower, upper, kd, ki, **rest)
ag._pi_modes = _scaled
import agent_aware_envs, baselines, gymnasium as gym
from agent_aware_envs.objects.physics import HOLD_BAND, JointPhysics
from agent_aware_envs.robots.agents import ARM_EFFORT_LIMIT, BASE_EFFORT_LIMIT
from leaderboard.suites import load_suite
from policies.episode import run_episode
from policies.policy import MPPIPolicy
WALL = JointPhysics(friction=500.0, damping=20.0, counterbalanced=True)
sid = sys.argv[1]
spec = [s for s in load_suite("paper-table2", version=1).run_specs() if s["id"] == sid][0]
env = gym.make(spec["env_id"], **{**spec["env_kwargs"], "joint_physics": WALL}); base = env.unwrapped
K = WALL.friction / HOLD_BAND["revolute"]
effort = np.concatenate([BASE_EFFORT_LIMIT, ARM_EFFORT_LIMIT])
rows = []
extra = []
def rec():
    part = base.object._objs[0]; robot = base.agent.robot._objs[0]
    tq = float(K * (part.qpos[0] - base._anchor_np[0]))
    qf = robot.qf[:10]
    tip = base.agent.ee_link.pose.p[0].numpy(); model = base.object_model
    rows.append((float(base.elapsed_steps[0]) * 0.02, tq, np.abs(qf) / effort, str(policy.scheduler.phase)))
    extra.append((last.get("a", np.zeros(10)), float(np.linalg.norm(tip - model.hook_point)), robot.qvel[:10].copy()))
policy = MPPIPolicy(baselines.make_agent("oracle"), env, closed_loop=True, seed=spec["seed"])
last = {}
act = policy.act
def logged(obs):
    a = act(obs); last["a"] = np.asarray(a, dtype=float).copy(); return a
policy.act = logged
r = run_episode(env, policy, spec["seed"], "oracle", max_time_s=30.0, on_step=rec)
for t, tq, sat, ph in rows[::10]:
    print(f"{t:5.1f} {ph:22s} door {tq:7.2f} N m  effort use " + " ".join(f"{x:.2f}" for x in sat))
print("loaded steps:")
for (t, tq, sat, ph), (a, gap, qd) in zip(rows, extra):
    if abs(tq) > 3 and int(t * 50) % 5 == 0:
        print(f"{t:5.2f} door {tq:6.2f} N m  tip-hook {gap*100:5.1f} cm  command " + " ".join(f"{x:+.2f}" for x in a) + "  qvel " + " ".join(f"{x:+.2f}" for x in qd))
print(r.reached, r.reason)
