"""Where the random agent's first pose pushes on the Table I close episodes, and which of them succeed.

For each of the first N close episodes of ``paper-table1`` (v1 seeds), the random agent's first pose (the drawn
point, one finger radius off the surface) is expressed in the door's own frame: off the outer face (the handle's
side, facing down on an open bottom-hinged door), the handle, the inner face, the free edge, a side edge or the
hinge edge, and how far from the hinge (0 at the hinge, 1 at the free edge). Written as JSON lines beside this file
(close_poses.jsonl); the summary crosses it with the episodes' success in each result file given.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/close_poses.py N [RESULT_FILE ...]
"""
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import agent_aware_envs  # noqa: F401
import baselines
from leaderboard.runner import read_result_file
from leaderboard.suites import load_suite
from policies.policy import MPPIPolicy

HERE = Path(__file__).parent
HANDLE_M = 0.02
"""A tip further than this off the outer face is at the handle (bars stand 3.5-7 cm off)."""


def door_box(spec):
    """The door's (centre, half extents) in the object frame at joint value 0 (its largest movable box)."""
    boxes = [p for p in spec.movable_parts if hasattr(p, "half_size")]
    box = max(boxes, key=lambda b: float(np.prod(b.half_size)))
    return box.pose[:3, 3], np.asarray(box.half_size)


def where(env, seed: int) -> dict:
    """The first pose of the random agent on episode ``seed``: its face, lever fraction and approach."""
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    policy = MPPIPolicy(baselines.make_agent("random"), env, closed_loop=False, seed=seed)
    policy.reset(obs, info)
    policy.act(obs)
    model = base.object_model
    to_door = np.linalg.inv(model.movable_transform(model.qpos))
    tip = (to_door @ np.append(policy.pose.matrix[:3, 3], 1.0))[:3]
    approach = to_door[:3, :3] @ policy.pose.matrix[:3, 2]  # the finger points along the pose frame's z
    centre, half = door_box(model.spec)
    hinge_z = float(model.spec.joint.origin[2])
    top = centre[2] + half[2]
    outside = np.abs(tip - centre) - half  # how far off each pair of faces the tip stands
    axis = int(np.argmax(outside))
    side = int(np.sign(tip[axis] - centre[axis]))
    if axis == 0 and side > 0 and outside[0] > HANDLE_M:
        face = "handle"
    else:
        face = {(0, 1): "outer face", (0, -1): "inner face", (2, 1): "free edge", (2, -1): "hinge edge"}.get(
            (axis, side), "side edge")
    return dict(seed=seed, face=face, lever=float((tip[2] - hinge_z) / (top - hinge_z)), qpos=model.qpos,
                approach=[round(float(a), 3) for a in approach])


def main(count: int, files: list[str]) -> None:
    """Classify the first ``count`` close episodes' poses (resuming the JSON lines), then summarize per file."""
    out = HERE / "close_poses.jsonl"
    done = {json.loads(line)["id"]: json.loads(line) for line in out.read_text().splitlines()} if out.exists() else {}
    suite = load_suite("paper-table1", version=1)
    episodes = [e for e in suite.run_specs() if e["task"] == "close"][:count]
    envs = {}
    with open(out, "a") as handle:
        for spec in episodes:
            if spec["id"] in done:
                continue
            key = spec["env_id"]
            envs.setdefault(key, gym.make(key, **spec["env_kwargs"]))
            done[spec["id"]] = dict(id=spec["id"], category=spec["category"], **where(envs[key], spec["seed"]))
            handle.write(json.dumps(done[spec["id"]]) + "\n")
            handle.flush()
    for file in files:
        header, outcomes = read_result_file(file)
        lines = [e.to_json() for e in outcomes]
        if header["agent"] != "random":
            raise SystemExit(f"{file}: a {header['agent']} run; the poses classified here are the random agent's")
        success = {e["id"]: bool(e["success"]) for e in lines}
        rows = [done[e["id"]] | dict(success=success[e["id"]]) for e in episodes if e["id"] in success]
        print(f"{file} ({header.get('env_overrides') or header.get('joint_physics') or 'calibrated-balanced'}):")
        for face in ("outer face", "handle", "inner face", "free edge", "side edge", "hinge edge"):
            mine = [r for r in rows if r["face"] == face]
            won = [r for r in mine if r["success"]]
            levers = np.mean([r["lever"] for r in won]) if won else float("nan")
            print(f"  {face:10s}: {len(mine):3d} poses, "
                  f"{len(won):3d} closed ({100 * len(won) / max(len(mine), 1):.0f}%),"
                  f" mean lever of the successes {levers:.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2:])
