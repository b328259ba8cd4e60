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
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from agent_aware_envs.protocols import per_degree
from agent_aware_envs.robots import FLOATING_FINGER
from agent_aware_envs.robots.urdf import FINGER_LENGTH, FINGER_MOUNT_THICKNESS
from agent_aware_envs.sensors import SEGMENTATION_IDS
from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.config import CollectConfig
from baselines.proposers import RandomProposer
from policies.episode import run_policy
from policies.policy import ControllerConfig, MPPIPolicy
from policies.poses import InteractionPose, ProposalContext
from policies.scheduler import Phase, SchedulerConfig

RECORD_KEYS = ("xyz", "normal", "movable", "point", "rotation", "reward", "reached", "task", "start_object", "target",
               "start_robot", "episode", "seed", "params", "wall_s")
"""Per-episode record entries; a merged shard concatenates the clouds (``xyz``, ``normal``, ``movable``) with
``offsets`` and stacks the rest. ``wall_s`` (the episode's wall time) is absent from records written before it
was kept; a shard stacks it only when all of its records have it."""
CLOUD_KEYS = ("xyz", "normal", "movable")


def object_cloud(base, rng: np.random.Generator, max_points: int) -> dict[str, np.ndarray]:
    """The object's returns in one depth image of the task's camera, at most ``max_points`` of them, drawn uniformly.

    The arrays are ``xyz`` (M, 3), ``normal`` (M, 3) and ``movable`` (M,) bool.
    """
    hits = base.sensor.camera.capture(base.sensor.camera_pose())
    valid = np.flatnonzero(hits.valid)
    on_object = np.isin(hits.segmentation[valid], [SEGMENTATION_IDS["object_base"], SEGMENTATION_IDS["movable"]])
    index = np.flatnonzero(on_object)
    if len(index) > max_points:
        index = np.sort(rng.choice(index, size=max_points, replace=False))
    cloud = hits.points(valid[index])  # a pixel's point and normal are its own: only the kept ones are computed
    return dict(xyz=cloud["xyz"], normal=cloud["normal"], movable=cloud["segmentation"] == SEGMENTATION_IDS["movable"])


class FixedPose:
    """A pose proposer that always gives one pose."""

    def __init__(self, pose: InteractionPose):
        self.pose = pose

    def propose(self, observation, context: ProposalContext) -> list[InteractionPose]:
        """The pose, whatever the observation."""
        return [self.pose]


def _place_floating_finger(base, pose: InteractionPose) -> None:
    """Put the floating finger's tip at the pose's point, pointing along its finger axis."""
    direction = pose.direction
    yaw, pitch = math.atan2(direction[1], direction[0]), -math.asin(max(-1.0, min(1.0, direction[2])))
    root = pose.point - direction * (FINGER_MOUNT_THICKNESS + FINGER_LENGTH)
    base.agent.robot.set_qpos(np.array([[*root, yaw, pitch, 0.0]], dtype=np.float32))
    base.agent.controller.reset()


def run_collection_episode(config: CollectConfig, episode: int, envs: dict,
                           controller_seed_offset: int = 0) -> dict[str, np.ndarray]:
    """Collect episode ``episode`` of ``config`` (envs: a cache {env id: env} reused across calls); returns its record.

    The controller's sampling is seeded with the episode's env seed plus ``controller_seed_offset``: another
    offset repeats the episode's object, start and pose under other controller noise
    (:func:`~baselines.affordance.metrics.label_repeatability`).
    """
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
    if not cloud["movable"].any():
        raise RuntimeError(f"{name} seed {seed}: the camera sees none of the movable part")
    point, pose = RandomProposer.draw(cloud, cloud["movable"], rng)
    start_robot = base.agent.robot.get_qpos()[0].numpy().copy()
    start_object, target = float(info["object_qpos"][0]), float(info["target_qpos"][0])
    controller = ControllerConfig(scheduler=SchedulerConfig(reach_time_s=config.reach_s, closed_loop=False))
    policy = MPPIPolicy(FixedPose(pose), env, config=controller, seed=seed + controller_seed_offset)
    if config.robot == FLOATING_FINGER:
        _place_floating_finger(base, pose)
        obs = base.get_obs()
    interacting_since = None

    def window(time_s: float) -> str | None:
        """Ends the episode ``interact_s`` after the interaction began."""
        nonlocal interacting_since
        if interacting_since is None and policy.scheduler.phase is Phase.INTERACTING:
            interacting_since = time_s
        late = interacting_since is not None and time_s - interacting_since >= config.interact_s
        return "collection window" if late else None

    result = run_policy(env, policy, obs, info, seed, "random", stop=window)
    spec = base.object_spec
    params = {**spec.params, "category": category, "per_degree": per_degree(spec.joint.type, spec.joint.range)}
    return dict(
        xyz=cloud["xyz"].astype(np.float16), normal=cloud["normal"].astype(np.float16), movable=cloud["movable"],
        point=np.int32(point), rotation=pose.rotation.astype(np.float32), reward=np.int8(result.motions >= 1),
        reached=np.bool_(any(result.reached)), task=np.float32((target - start_object) / spec.joint.range),
        start_object=np.float32(start_object), target=np.float32(target), start_robot=start_robot.astype(np.float32),
        episode=np.int64(episode), seed=np.int64(seed), params=np.array(json.dumps(params, default=float)),
        wall_s=np.float32(time.perf_counter() - started),
    )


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
        """Number of shards of the run: ``episodes`` over ``shard_size``, rounded up."""
        return math.ceil(self.config.episodes / self.config.shard_size)

    def shard_episodes(self, shard: int) -> range:
        """Indices of the episodes of shard ``shard``."""
        size = self.config.shard_size
        return range(shard * size, min((shard + 1) * size, self.config.episodes))

    def _manifest(self) -> dict:
        path = self.directory / "manifest.json"
        return json.loads(path.read_text()) if path.exists() else {}

    def shard_done(self, shard: int) -> bool:
        """Whether shard ``shard`` is merged and recorded in the manifest with exactly its episodes."""
        entry = self._manifest().get(f"shard-{shard:05d}.npz")
        return entry is not None and entry["episodes"] == list(self.shard_episodes(shard))

    def missing(self, shard: int) -> list[int]:
        """Indices of the episodes of shard ``shard`` not yet written; none once the shard is done."""
        if self.shard_done(shard):
            return []
        staging = self.directory / f"shard-{shard:05d}"
        return [i for i in self.shard_episodes(shard) if not (staging / f"ep-{i:07d}.npz").exists()]

    def save_episode(self, shard: int, episode: int, record: dict) -> None:
        """Write ``record`` of episode ``episode`` atomically into shard ``shard``'s staging folder."""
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
    """Collect the missing episodes of ``config`` into ``directory`` with ``workers`` processes; returns counts.

    A progress bar is shown per finished shard unless ``quiet``.
    """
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
