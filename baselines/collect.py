"""Training-data collection for the pose module (paper appendix, "Training data collection").

One episode: a task env (``sample`` protocol) is reset; the robot's depth camera
observes the object; a random pose is drawn on the observed movable part (a cloud
point, the finger within 45 deg of pointing straight into the surface there); the
full robot reaches it (up to ``reach_s``) and interacts for ``interact_s`` through
the MPPI controller, or the floating finger starts at the pose and interacts. The
reward is 1 when the interaction moved the object more than 5 deg (prismatic: the
same fraction of its range) toward the target.

Episode i of a run uses category ``categories[i % len]`` and env seed ``seed + i``;
episodes are grouped into shards of ``shard_size``. Every finished episode is written
at once (``shard-K/ep-I.npz``, atomically), so an interrupted run loses none; a
complete shard is merged into ``shard-K.npz`` and its SHA-256 recorded in
``manifest.json`` (under a lock on ``manifest.lock``: workers merge at once).
Running again with the same settings collects exactly the episodes missing, none
twice.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RECORD_KEYS = ("xyz", "normal", "movable", "point", "rotation", "reward", "reached", "task", "start_object", "target",
               "start_robot", "episode", "seed", "params", "wall_s")
"""Per-episode record entries; a merged shard concatenates the clouds (``xyz``, ``normal``, ``movable``) with
``offsets`` and stacks the rest. ``wall_s`` (the episode's wall time) is absent from records written before it
was kept; a shard stacks it only when all of its records have it."""
CLOUD_KEYS = ("xyz", "normal", "movable")


@dataclass(frozen=True)
class CollectConfig:
    """One collection run.

    Attributes:
        task: "open" or "close".
        robot: "mobile_panda_finger" (agent-aware data) or "floating_finger" (end-effector-aware data).
        episodes: how many episodes the run holds in all.
        categories: object categories, taken in turn (paper: trained on ovens and dishwashers).
        seed: env seed of episode 0.
        shard_size: episodes per shard file.
        reach_s, interact_s: the paper's limits on reaching and interacting (s).
        max_points: object points kept per cloud (uniformly drawn from the camera's returns on the object).
    """

    task: str = "open"
    robot: str = "mobile_panda_finger"
    episodes: int = 100
    categories: tuple[str, ...] = ("oven", "dishwasher")
    seed: int = 0
    shard_size: int = 50
    reach_s: float = 30.0
    interact_s: float = 5.0
    max_points: int = 6000

    def __post_init__(self):
        if self.task not in ("open", "close"):
            raise ValueError(f"task must be 'open' or 'close', got {self.task!r}")
        if self.robot not in ("mobile_panda_finger", "floating_finger"):
            raise ValueError(f"robot must be 'mobile_panda_finger' or 'floating_finger', got {self.robot!r}")
        if self.episodes < 1 or self.shard_size < 1:
            raise ValueError(f"episodes and shard_size must be positive, got {self.episodes}, {self.shard_size}")


def object_cloud(base, rng: np.random.Generator, max_points: int) -> dict[str, np.ndarray]:
    """The object's returns in one depth image of the task's camera: ``xyz`` (M, 3), ``normal`` (M, 3),
    ``movable`` (M,) bool; at most ``max_points`` of them, drawn uniformly."""
    from agent_aware_envs.sensors import SEGMENTATION_IDS

    hits = base.sensor.camera.capture(base.sensor.camera_pose())
    cloud = hits.points(np.flatnonzero(hits.valid))
    on_object = np.isin(cloud["segmentation"], [SEGMENTATION_IDS["object_base"], SEGMENTATION_IDS["movable"]])
    index = np.flatnonzero(on_object)
    if len(index) > max_points:
        index = np.sort(rng.choice(index, size=max_points, replace=False))
    return dict(xyz=cloud["xyz"][index], normal=cloud["normal"][index],
                movable=cloud["segmentation"][index] == SEGMENTATION_IDS["movable"])


class FixedPose:
    """A pose proposer that always gives one pose."""

    def __init__(self, pose):
        self.pose = pose

    def propose(self, observation, context):
        return [self.pose]


def _place_floating_finger(base, pose) -> None:
    """Put the floating finger's tip at the pose's point, pointing along its finger axis."""
    from agent_aware_envs.robots.urdf import FINGER_LENGTH, FINGER_MOUNT_THICKNESS

    direction = pose.direction
    yaw, pitch = math.atan2(direction[1], direction[0]), -math.asin(max(-1.0, min(1.0, direction[2])))
    root = pose.point - direction * (FINGER_MOUNT_THICKNESS + FINGER_LENGTH)
    base.agent.robot.set_qpos(np.array([[*root, yaw, pitch, 0.0]], dtype=np.float32))
    base.agent.controller.reset()


def run_collection_episode(config: CollectConfig, episode: int, envs: dict,
                           controller_seed_offset: int = 0) -> dict[str, np.ndarray]:
    """Collect episode ``episode`` of ``config`` (envs: a cache {env id: env} reused across calls); returns its record.

    The controller's sampling is seeded with the episode's env seed plus ``controller_seed_offset``: another
    offset repeats the episode's object, start and pose under other controller noise (:func:`label_repeatability`)."""
    import gymnasium as gym
    import torch

    from agent_aware_envs.protocols import per_degree
    from agent_aware_envs.tasks.registration import env_id
    from baselines.proposers import CONE_HALF_ANGLE, STANDOFF, cone_direction
    from policies.policy import ControllerConfig, MPPIPolicy
    from policies.poses import InteractionPose, frame_along
    from policies.scheduler import Phase, SchedulerConfig

    torch.set_num_threads(1)
    started = time.perf_counter()
    category = config.categories[episode % len(config.categories)]
    name = env_id(config.task, category)
    if name not in envs:
        envs[name] = gym.make(name, protocol="sample", robot_uids=config.robot)
    env = envs[name]
    base = env.unwrapped
    seed = config.seed + episode
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng([seed, 3])
    cloud = object_cloud(base, rng, config.max_points)
    movable = np.flatnonzero(cloud["movable"])
    if len(movable) == 0:
        raise RuntimeError(f"{name} seed {seed}: the camera sees none of the movable part")
    point = int(rng.choice(movable))
    # the random agent's pose, at an observed point: the tip one finger radius off the surface, the finger
    # within 45 deg of pointing straight in
    direction = cone_direction(-cloud["normal"][point].astype(float), CONE_HALF_ANGLE, rng)
    pose = InteractionPose(cloud["xyz"][point] + cloud["normal"][point] * STANDOFF, frame_along(direction))
    start_robot = base.agent.robot.get_qpos()[0].numpy().copy()
    start_object, target = float(info["object_qpos"][0]), float(info["target_qpos"][0])
    controller = ControllerConfig(scheduler=SchedulerConfig(reach_time_s=config.reach_s))
    policy = MPPIPolicy(FixedPose(pose), env, closed_loop=False, config=controller, seed=seed + controller_seed_offset)
    if config.robot == "floating_finger":
        _place_floating_finger(base, pose)
        obs = base.get_obs()
    policy.reset(obs, info)
    interacting_since = None
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        time_s = float(base.elapsed_steps[0]) / base.control_freq
        if interacting_since is None and policy.scheduler.phase is Phase.INTERACTING:
            interacting_since = time_s
        late = interacting_since is not None and time_s - interacting_since >= config.interact_s
        if late or bool(terminated[0]) or bool(truncated[0]) or policy.scheduler.phase is Phase.DONE:
            break
    policy.scheduler.finish(time_s, float(info["object_qpos"][0]), "collection window")
    report = policy.report
    spec = base.object_spec
    params = {**spec.params, "category": category, "per_degree": per_degree(spec.joint.type, spec.joint.range)}
    return dict(
        xyz=cloud["xyz"].astype(np.float16), normal=cloud["normal"].astype(np.float16), movable=cloud["movable"],
        point=np.int32(point), rotation=pose.rotation.astype(np.float32), reward=np.int8(report.motions >= 1),
        reached=np.bool_(any(report.reached)), task=np.float32((target - start_object) / spec.joint.range),
        start_object=np.float32(start_object), target=np.float32(target), start_robot=start_robot.astype(np.float32),
        episode=np.int64(episode), seed=np.int64(seed), params=np.array(json.dumps(params, default=float)),
        wall_s=np.float32(time.perf_counter() - started),
    )


def label_repeatability(rewards: np.ndarray, bootstrap: int = 1000, seed: int = 0) -> dict[str, float]:
    """How far one pose's reward is a property of the pose, from each pose run twice under other controller noise.

    Args:
        rewards: (N, 2) 0/1, the rewards of N episodes' poses in two runs each.
    Returns:
        ``rate`` (success fraction), ``split`` (fraction of poses whose two runs disagree), ``run_as_score_auc``
        (ROC-AUC of run 1's reward as a score for run 2's) and ``ceiling_auc`` with its bootstrap 5-95%
        interval ``ceiling_low``, ``ceiling_high``: the highest ROC-AUC against one run's reward that scoring each
        pose by its true success probability p can reach, over every law of p with the mean and variance the
        pairs give (E[p^2] is the fraction of poses that succeed in both runs; :func:`_ceiling_auc`). No
        predictor, trained on any amount of such data, scores above the ceiling in expectation.
    """
    from baselines.affordance.train import roc_auc

    rewards = np.asarray(rewards, dtype=float)
    if rewards.ndim != 2 or rewards.shape[1] != 2:
        raise ValueError(f"rewards must be (N, 2), got {rewards.shape}")
    first, second = rewards[:, 0] > 0.5, rewards[:, 1] > 0.5
    run_as_score = roc_auc(rewards[:, 0], second)
    rng = np.random.default_rng(seed)
    draws = [_ceiling_auc(rewards[rng.integers(0, len(rewards), len(rewards))]) for _ in range(bootstrap)]
    return dict(rate=float(rewards.mean()), split=float((first != second).mean()), run_as_score_auc=run_as_score,
                ceiling_auc=_ceiling_auc(rewards), ceiling_low=float(np.percentile(draws, 5)),
                ceiling_high=float(np.percentile(draws, 95)))


def _ceiling_auc(rewards: np.ndarray) -> float:
    """The largest ROC-AUC of scoring by p against one Bernoulli(p) label, over every law of p with the pairs'
    mean m and variance v: 1/2 + sqrt(v / 12) / (m (1 - m)), capped at 1.

    Why: for two poses' p and q drawn from the law, AUC m (1 - m) = E[p (1 - q) ([p > q] + [p = q] / 2)]
    = E[p U] - m^2 / 2, U the probability transform of p (ties split at random), uniform on [0, 1]. So
    AUC m (1 - m) = m (1 - m) / 2 + Cov(p, U), and Cauchy-Schwarz bounds the covariance by sqrt(v / 12). A
    uniform p attains it where one with that mean and variance fits in [0, 1]: there no bound from the two
    moments alone is lower.
    """
    mean, both = rewards.mean(), (rewards.sum(1) == 2).mean()
    variance = both - mean**2
    if mean in (0.0, 1.0) or variance <= 0:
        return 0.5  # no pose-to-pose difference in p is visible: nothing ranks better than chance
    return float(min(1.0, 0.5 + np.sqrt(variance / 12) / (mean * (1 - mean))))


# ---------------------------------------------------------------------------- files


def _atomic_save(path: Path, arrays: dict) -> None:
    scratch = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(scratch, **arrays)
    os.replace(scratch, path)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class Collection:
    """The files of one collection run in ``directory`` (see the module docstring)."""

    def __init__(self, directory: str | Path, config: CollectConfig):
        self.directory, self.config = Path(directory), config

    @classmethod
    def create(cls, directory: str | Path, config: CollectConfig) -> Collection:
        """Open ``directory`` for ``config``: a new run, or the same run again (other settings are an error)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        settings = directory / "config.json"
        wanted = json.loads(json.dumps(dataclasses.asdict(config)))
        if settings.exists():
            found = json.loads(settings.read_text())
            if found != wanted:
                raise ValueError(f"{settings} holds another run's settings {found}; resume with those or use another "
                                 f"directory for {wanted}")
        else:
            settings.write_text(json.dumps(wanted, indent=2))
        return cls(directory, config)

    @property
    def shards(self) -> int:
        return math.ceil(self.config.episodes / self.config.shard_size)

    def shard_episodes(self, shard: int) -> range:
        size = self.config.shard_size
        return range(shard * size, min((shard + 1) * size, self.config.episodes))

    def _manifest(self) -> dict:
        path = self.directory / "manifest.json"
        return json.loads(path.read_text()) if path.exists() else {}

    def shard_done(self, shard: int) -> bool:
        entry = self._manifest().get(f"shard-{shard:05d}.npz")
        return entry is not None and entry["episodes"] == list(self.shard_episodes(shard))

    def missing(self, shard: int) -> list[int]:
        if self.shard_done(shard):
            return []
        staging = self.directory / f"shard-{shard:05d}"
        return [i for i in self.shard_episodes(shard) if not (staging / f"ep-{i:07d}.npz").exists()]

    def save_episode(self, shard: int, episode: int, record: dict) -> None:
        staging = self.directory / f"shard-{shard:05d}"
        staging.mkdir(exist_ok=True)
        _atomic_save(staging / f"ep-{episode:07d}.npz", record)

    def finish_shard(self, shard: int) -> None:
        """Merge a shard's episodes into one file (clouds concatenated, with offsets) and record its checksum."""
        staging = self.directory / f"shard-{shard:05d}"
        records = [dict(np.load(staging / f"ep-{i:07d}.npz")) for i in self.shard_episodes(shard)]
        sizes = np.array([len(r["xyz"]) for r in records])
        merged = {key: np.concatenate([r[key] for r in records]) for key in CLOUD_KEYS}
        merged["offsets"] = np.concatenate([[0], np.cumsum(sizes)])
        for key in RECORD_KEYS:
            if key not in CLOUD_KEYS and all(key in r for r in records):
                merged[key] = np.stack([r[key] for r in records])
        path = self.directory / f"shard-{shard:05d}.npz"
        _atomic_save(path, merged)
        entry = dict(sha256=_sha256(path), episodes=list(self.shard_episodes(shard)), successes=int(merged["reward"].sum()))
        if "wall_s" in merged:
            entry["seconds"] = float(merged["wall_s"].sum())
        # workers merge shards at once: without the lock, one's read-modify-write would drop another's entry
        with open(self.directory / "manifest.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            manifest = self._manifest()
            manifest[path.name] = entry
            scratch = self.directory / "manifest.json.tmp"
            scratch.write_text(json.dumps(manifest, indent=1))
            os.replace(scratch, self.directory / "manifest.json")
        for file in staging.iterdir():
            file.unlink()
        staging.rmdir()

    def verify(self) -> int:
        """Check every finished shard against its checksum; returns the episodes they hold."""
        total = 0
        for name, entry in self._manifest().items():
            if _sha256(self.directory / name) != entry["sha256"]:
                raise ValueError(f"{self.directory / name}: checksum mismatch")
            total += len(entry["episodes"])
        return total


def _work(arguments) -> int:
    """Collect one shard's missing episodes and merge it; returns how many were collected."""
    directory, config, shard = arguments
    collection = Collection(directory, config)
    envs: dict = {}
    done = 0
    for episode in collection.missing(shard):
        collection.save_episode(shard, episode, run_collection_episode(config, episode, envs))
        done += 1
    collection.finish_shard(shard)
    for env in envs.values():
        env.close()
    return done


def collect(config: CollectConfig, directory: str | Path, workers: int = 1, quiet: bool = False) -> dict:
    """Collect the missing episodes of ``config`` into ``directory`` with ``workers`` processes (a progress bar
    per finished shard unless ``quiet``); returns counts."""
    from tqdm import tqdm

    collection = Collection.create(directory, config)
    todo = [shard for shard in range(collection.shards) if not collection.shard_done(shard)]
    pending = sum(len(collection.missing(shard)) for shard in todo)
    start, done = time.perf_counter(), 0
    jobs = [(str(directory), config, shard) for shard in todo]
    with tqdm(total=config.episodes, initial=config.episodes - pending, disable=quiet, unit="episode",
              desc=f"{config.task}, {config.robot}") as progress:
        if workers > 1:
            import multiprocessing

            with multiprocessing.get_context("spawn").Pool(workers) as pool:
                for count in pool.imap_unordered(_work, jobs):
                    done += count
                    progress.update(count)
        else:
            for job in jobs:
                count = _work(job)
                done += count
                progress.update(count)
    total = collection.verify()
    manifest = collection._manifest()
    return dict(collected=done, total=total, successes=sum(e["successes"] for e in manifest.values()),
                seconds=time.perf_counter() - start)
