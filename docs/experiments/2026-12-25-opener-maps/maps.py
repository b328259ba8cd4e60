"""What a pose-module opener learned: its actionability over unseen ovens at rest, ajar and half open.

For each of N unseen ovens (env seeds from 1 000 000, as the suites' objects) and each door opening, the door is
placed there, the robot's camera captures the cloud, and the checkpoint scores the movable points for the task of
fully opening the door. A picture per case (this cloud's lowest to highest score, the most actionable point crossed)
and one JSON line: the scores' spread, and how far the most actionable point lies from the handle's surface and
from the hook point behind it, beside the same for the movable point nearest the handle (the best the map could do).
Usage: python maps.py CHECKPOINT OUT_DIR [N]
"""

import json
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import agent_aware_envs  # noqa: F401  (pins the numeric paths, registers the ids)
from agent_aware_envs.sensors import SEGMENTATION_IDS
from agent_aware_envs.sensors.plots import plot_point_scores
from baselines.affordance.inference import AffordanceModel
from policies.geometry import PrimitiveSet, min_signed_distance

OPENINGS_DEG = {"at rest": 0.0, "ajar": 15.0, "half open": 45.0}
"""The door's openings looked at, from shut."""
FIRST_SEED = 1_000_000


def handle_distance(model, points: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (P, 3) to the handle's collision shapes (negative inside)."""
    shapes = [PrimitiveSet.from_primitives(model.handle_geometry, kind, torch.float64) for kind in ("box", "cylinder")]
    return min_signed_distance(shapes, torch.as_tensor(points, dtype=torch.float64)).numpy()


def one_case(env, scorer: AffordanceModel, seed: int, opening_deg: float, out: Path, name: str) -> dict:
    """Score the cloud of oven ``seed`` with its door ``opening_deg`` open; write its picture; return its line."""
    base = env.unwrapped
    env.reset(seed=seed)
    lower, upper = base.object_spec.joint.limits
    q = lower + math.radians(opening_deg)
    base.place_object(q)
    view = base.task_view()
    cloud = view.observe_cloud(np.random.default_rng(seed))
    task = (upper - q) / base.object_spec.joint.range
    index, scores, _ = scorer.score(cloud, task, np.random.default_rng(seed))
    points = cloud["xyz"][index]
    model = view.object_model
    to_handle = handle_distance(model, points)
    best = int(np.argmax(scores))
    nearest = int(np.argmin(to_handle))
    picture = plot_point_scores(
        points, scores, str(out / f"{name}.png"), title=f"oven {seed}, {opening_deg:.0f} deg open: actionability",
        marker=points[best], context=cloud["xyz"][cloud["segmentation"] == SEGMENTATION_IDS["object_base"]],
        score_label="actionability (this cloud's lowest to highest)", score_range=None)
    hook = np.asarray(model.hook_point, float)
    return dict(seed=seed, opening_deg=opening_deg, task=round(float(task), 4), points=len(points),
                score_low=round(float(scores.min()), 4), score_high=round(float(scores.max()), 4),
                best_to_handle_m=round(float(to_handle[best]), 4),
                best_to_hook_m=round(float(np.linalg.norm(points[best] - hook)), 4),
                nearest_to_handle_m=round(float(to_handle[nearest]), 4),
                nearest_score_rank=int((scores > scores[nearest]).sum()), picture=Path(picture).name)


def main(checkpoint: str, out_dir: str, count: int = 3) -> None:
    """Every case of ``count`` ovens; one JSON line each to ``OUT_DIR/maps.jsonl``."""
    torch.set_num_threads(1)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scorer = AffordanceModel.load(checkpoint)
    env = gym.make("AgentAware/OpenOven-v0", protocol="full")
    with open(out / "maps.jsonl", "w") as lines:
        for seed in range(FIRST_SEED, FIRST_SEED + count):
            for label, opening in OPENINGS_DEG.items():
                line = one_case(env, scorer, seed, opening, out, f"oven{seed}-{label.replace(' ', '-')}")
                lines.write(json.dumps(line) + "\n")
                print(json.dumps(line), flush=True)
    env.close()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 3)
