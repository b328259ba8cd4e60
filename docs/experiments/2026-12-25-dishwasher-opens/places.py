"""Where poses lie in the handle's frame on doors that start shut: a dataset's successes, or an opener's proposals.

A pose point is measured against the object model at that moment: ``radial_m``, its distance from the hinge axis less
the handle front face's (negative: between the handle and the hinge; positive: towards the door's free edge);
``along_axis_m``, its offset from the handle's centre along the hinge axis; ``along_normal_m``, its offset from the
handle's front face along the face's outward normal (the door's face lies about one standoff behind); ``to_surface_m``,
its distance to the handle's collision shapes; and ``finger_to_hook_deg``, the angle between the finger's axis and the
hook direction behind the handle (0: the finger points the way it enters behind the bar).

  python places.py data DATASET_DIR CATEGORY OUT.jsonl [all]     every success from shut of CATEGORY (with all:
                                                                   every episode from shut the precheck let run)
  python places.py table2 CHECKPOINT CATEGORY N OUT.jsonl [fixed] the first N closed-loop full opens of CATEGORY
                                                                   in paper-table2's first 800, as `agent_aware`
                                                                   (with fixed: the fixed-pose ones)
  python places.py gaps DATASET_DIR                               the success rate from shut by the gap behind the bar
  python places.py bins DATA_ALL.jsonl                            the success rate by radial band of such a file,
                                                                   and above the bar by the finger's angle to the hook
"""

import agent_aware_envs  # noqa: F401, I001  (first: pins the numeric paths before numpy loads, registers the ids)

import json
import sys

import numpy as np
import torch

from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.collect import Collection, collection_env
from policies.geometry import PrimitiveSet, min_signed_distance

SHUT_DEG = 1.0
"""A door within this many degrees of its closed limit starts shut."""


def starts_shut(record) -> bool:
    """Whether a collection record's door starts within :data:`SHUT_DEG` of shut."""
    return bool(np.degrees(record.start_object) < SHUT_DEG)


def place(model, point: np.ndarray, rotation: np.ndarray) -> dict:
    """The point's and the finger's place relative to ``model``'s handle (see the module's docstring)."""
    axis, origin = np.asarray(model.axis, float), np.asarray(model.origin, float)
    handle, normal = np.asarray(model.handle_point, float), np.asarray(model.handle_normal, float)

    def radius(p: np.ndarray) -> float:
        offset = p - origin
        return float(np.linalg.norm(offset - (offset @ axis) * axis))

    shapes = [PrimitiveSet.from_primitives(model.handle_geometry, kind, torch.float64) for kind in ("box", "cylinder")]
    surface = float(min_signed_distance(shapes, torch.as_tensor(point, dtype=torch.float64)))
    finger = np.asarray(rotation, float)[:, 2]
    hook = np.asarray(model.hook_direction, float)
    return dict(radial_m=round(radius(point) - radius(handle), 4),
                along_axis_m=round(float((point - handle) @ axis), 4),
                along_normal_m=round(float((point - handle) @ normal), 4), to_surface_m=round(surface, 4),
                finger_to_hook_deg=round(float(np.degrees(np.arccos(np.clip(finger @ hook, -1, 1)))), 1))


def data_places(directory: str, category: str, out: str, every: bool = False) -> None:
    """Every success from shut of ``category`` in the dataset (``every``: each episode the precheck let run)."""
    collection = Collection.open(directory)
    env = collection_env(collection.config, env_id(collection.config.task, category))
    with open(out, "w") as file:
        for shard in collection.finished_shards():
            clouds = np.load(collection.clouds_path(shard))
            for k, record in enumerate(collection.records(shard)):
                kept = record.reward or (every and not record.precheck)
                if record.params["category"] != category or not kept or not starts_shut(record):
                    continue
                env.reset(seed=record.seed)
                model = env.unwrapped.task_view().object_model
                point = clouds["xyz"][clouds["offsets"][k] + record.point].astype(float)
                line = dict(episode=record.episode, reward=record.reward,
                            **place(model, point, np.asarray(record.rotation)))
                file.write(json.dumps(line) + "\n")


class Placed:
    """An agent whose first pose of each proposal is placed (:func:`place`) and kept."""

    def __init__(self, agent):
        self.agent, self.places = agent, []

    def propose(self, observation, context):
        """The agent's poses; the first placed."""
        poses = self.agent.propose(observation, context)
        if poses:
            model = context.object_model
            self.places.append(dict(qpos_deg=round(float(np.degrees(model.qpos)), 2),
                                    **place(model, poses[0].point, poses[0].rotation)))
        return poses


def table2_places(checkpoint: str, category: str, count: int, out: str, closed_loop: bool = True) -> None:
    """The first ``count`` full opens of ``category`` in ``closed_loop`` or fixed pose (the runner's episodes)."""
    import gymnasium as gym

    import baselines
    from leaderboard.suites import load_suite
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    torch.set_num_threads(1)
    specs = [e for e in load_suite("paper-table2").run_specs(800)
             if e["task"] == "open" and e["closed_loop"] == closed_loop and e["category"] == category][:count]
    with open(out, "w") as file:
        for spec in specs:
            env = gym.make(spec["env_id"], **spec["env_kwargs"])
            agent = Placed(baselines.make_agent("agent_aware", checkpoint=checkpoint))
            policy = MPPIPolicy(agent, env, closed_loop=closed_loop, seed=spec["seed"])
            result = run_episode(env, policy, spec["seed"], "agent_aware", max_time_s=spec["max_time_s"])
            line = dict(id=spec["id"], success=result.success, motions=result.motions, final_deg=round(float(
                np.degrees(result.final)), 2), reason=result.reason, sim_s=round(result.time_s, 2), poses=agent.places)
            file.write(json.dumps(line) + "\n")
            file.flush()
            print(spec["id"], result.success, [(p["radial_m"], p["along_normal_m"]) for p in agent.places], flush=True)
            env.close()


RADIAL_BANDS_M = (-1.0, -0.15, -0.06, -0.02, 0.0, 0.02, 0.06, 0.15, 1.0)
"""Bands of ``radial_m`` for :func:`bins` (m; negative: between the bar and the hinge)."""
ABOVE_BAR_M = (0.0, 0.06)
"""The band above the bar where :func:`bins` also splits by ``finger_to_hook_deg``."""
HOOK_BANDS_DEG = (0.0, 60.0, 75.0, 90.0, 180.0)
"""Bands of ``finger_to_hook_deg`` for :func:`bins`."""


def _band_line(name: str, here: np.ndarray, reward: np.ndarray) -> str:
    rate = f"{100 * reward[here].mean():.1f}%" if here.any() else "-"
    return f"{name}: {here.sum()} poses, {reward[here].sum()} successes ({rate})"


def bins(path: str) -> None:
    """Print a ``data ... all`` file's poses and successes by :data:`RADIAL_BANDS_M`, then above the bar by tilt."""
    rows = [json.loads(line) for line in open(path)]
    radial, reward = np.array([r["radial_m"] for r in rows]), np.array([r["reward"] for r in rows])
    print(f"{len(rows)} poses, {reward.sum()} successes")
    for low, high in zip(RADIAL_BANDS_M[:-1], RADIAL_BANDS_M[1:], strict=False):
        print(_band_line(f"radial {100 * low:+.0f} to {100 * high:+.0f} cm", (radial >= low) & (radial < high), reward))
    above = (radial >= ABOVE_BAR_M[0]) & (radial < ABOVE_BAR_M[1])
    hook = np.array([r["finger_to_hook_deg"] for r in rows])
    for low, high in zip(HOOK_BANDS_DEG[:-1], HOOK_BANDS_DEG[1:], strict=False):
        print(_band_line(f"above the bar, finger {low:.0f} to {high:.0f} deg from the hook direction",
                         above & (hook >= low) & (hook < high), reward))


GAP_BANDS_M = (0.0, 0.025, 0.035, 0.045, 1.0)
"""Bands of the gap behind the bar for :func:`gaps` (m)."""


def gaps(directory: str) -> None:
    """Print the shut episodes the precheck let run and their successes by category and gap behind the bar.

    The gap is the handle's standoff (face to bar axis) less half the bar's depth (a flat bar is 1.2 radii deep).
    """
    collection = Collection.open(directory)
    rows = [(r.params["category"], r.params["handle_standoff"] - r.params["handle_radius"]
             * (0.6 if r.params["handle_type"] == "flat_bar" else 1.0), r.reward)
            for shard in collection.finished_shards() for r in collection.records(shard)
            if starts_shut(r) and not r.precheck]
    for category in collection.config.categories:
        gap = np.array([g for c, g, _ in rows if c == category])
        reward = np.array([y for c, _, y in rows if c == category])
        print(f"{category}: gap median {100 * np.median(gap):.1f} cm, 5th to 95th percentile "
              f"{100 * np.percentile(gap, 5):.1f} to {100 * np.percentile(gap, 95):.1f} cm")
        for low, high in zip(GAP_BANDS_M[:-1], GAP_BANDS_M[1:], strict=False):
            print("  " + _band_line(f"gap {100 * low:.1f} to {100 * high:.1f} cm", (gap >= low) & (gap < high), reward))


if __name__ == "__main__":
    if sys.argv[1] == "data":
        data_places(*sys.argv[2:5], every=sys.argv[5:] == ["all"])
    elif sys.argv[1] == "gaps":
        gaps(sys.argv[2])
    elif sys.argv[1] == "bins":
        bins(sys.argv[2])
    else:
        table2_places(sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5], closed_loop=sys.argv[6:] != ["fixed"])
