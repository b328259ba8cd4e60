"""Training-data collection for the pose module (paper appendix, "Training data collection").

One episode: a task env (``sample`` protocol) is reset; the robot's depth camera
observes the object; a random pose is drawn on the observed movable part (a cloud
point, the finger within 45 deg of pointing straight into the surface there); the
full robot's feasibility check (``precheck``) may refuse it, which labels it a
failure; else the full robot reaches it (up to ``reach_s``) and interacts for
``interact_s`` through the MPPI controller, or the floating finger starts at the pose
and interacts. The reward (``reward``) is 1 when the interaction moved the object more than 5 deg
(prismatic: the same fraction of its range) toward the target, or, with ``reward="sample_success"``, when the env's
``sample`` protocol counts the episode a success (5 deg toward the target over the episode, the reach included).

Episode i of a run uses category ``categories[i % len]`` and env seed ``seed + i``;
episodes are grouped into shards of ``shard_size``. A run's folder is a dataset:

- what persists, small enough to commit: ``config.json`` (the run's settings),
  ``records/shard-K.jsonl`` (one JSON line per episode: seeds, task, pose, start, target,
  reward, reach flag, the feasibility check's verdict, and the SHA-256 of its cloud),
  ``reference/shard-K.npz`` (what its clouds are checked against on another CPU,
  :mod:`baselines.affordance.references`; written with each episode, so an unfinished shard has them too) and
  ``manifest.json`` (per finished shard, its records' SHA-256, counts, and the CPU and code paths it was collected on,
  :mod:`agent_aware_envs.numerics`);
- what is regenerated from the seeds: ``clouds/`` (each episode's camera cloud, which
  :func:`regenerate_clouds` rebuilds from the env seed and checks against the record's
  checksum, or on a CPU that rounds differently against its reference within tolerance,
  so a dataset moves to a new machine as its records).

Every finished episode's record is appended and flushed to disk at once (its cloud
written first, atomically), so an interrupted run loses none; a complete shard's
records are sorted, its clouds merged into ``clouds/shard-K.npz`` and its checksum
recorded in ``manifest.json`` (under a lock on ``manifest.lock``: workers merge at
once). Running again with the same settings collects exactly the episodes missing,
none twice, on this machine or on another holding the records.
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

import gymnasium as gym
import numpy as np
import torch

from agent_aware_envs.numerics import numerics
from agent_aware_envs.protocols import per_degree
from agent_aware_envs.robots import FLOATING_FINGER
from agent_aware_envs.robots.agents import FloatingFinger
from agent_aware_envs.sensors import SEGMENTATION_IDS
from agent_aware_envs.tasks.registration import env_id
from baselines.affordance.config import CollectConfig, settings_as_collected
from baselines.affordance.record import EpisodeRecord, PoseOutcome, TrajectoryOutcome
from baselines.affordance.references import CloudReference, CloudTolerance, load_references, save_references
from baselines.feasibility import pose_refusal
from baselines.proposers import RandomProposer
from baselines.vatmart.trajectory import sample_offsets, waypoint_poses
from policies.episode import run_policy
from policies.policy import ControllerConfig, MPPIPolicy
from policies.poses import InteractionPose, ProposalContext
from policies.robot_model import RobotModel
from policies.scheduler import Phase, SchedulerConfig

CLOUD_KEYS = ("xyz", "normal", "movable")
"""A stored cloud's arrays: ``xyz`` (M, 3) and ``normal`` (M, 3) float16, ``movable`` (M,) bool."""


@dataclass(frozen=True)
class CollectedEpisode:
    """One collected episode: its cloud as stored (:data:`CLOUD_KEYS`, the regenerable cache) and its record."""

    cloud: dict[str, np.ndarray]
    record: EpisodeRecord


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
    base.agent.robot.set_qpos(FloatingFinger.qpos_at(pose.point, pose.direction)[None].astype(np.float32))
    base.agent.controller.reset()


def collection_env(config: CollectConfig, name: str):
    """The env a collection of ``config`` runs task ``name`` in.

    Poses run under the sample protocol, trajectories under vatmart's (its start and target set the door the camera
    sees, so regenerating a cloud needs the same).
    """
    protocol = "vatmart" if config.interaction == "trajectory" else "sample"
    return gym.make(name, protocol=protocol, robot_uids=config.robot, camera_backend=config.camera_backend,
                    joint_physics=config.joint_physics)


def run_collection_episode(config: CollectConfig, episode: int, envs: dict, controller_seed_offset: int = 0,
                           run_refused: bool = False) -> CollectedEpisode:
    """Collect episode ``episode`` of ``config`` (envs: a cache {env id: env} reused across calls).

    The controller's sampling is seeded with the episode's env seed plus ``controller_seed_offset``: another
    offset repeats the episode's object, start and pose under other controller noise
    (:func:`~baselines.affordance.metrics.label_repeatability`). A pose the feasibility check
    (``config.precheck``) refuses is a failure without a controller run, unless ``run_refused``: then the controller
    runs anyway and the record keeps its reward beside the refusal (the label bench compares both).
    """
    torch.set_num_threads(1)
    started = time.perf_counter()
    category = config.categories[episode % len(config.categories)]
    name = env_id(config.task, category)
    if name not in envs:
        envs[name] = collection_env(config, name)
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
    spec = base.object_spec
    unit = per_degree(spec.joint.type, spec.joint.range)
    stored = dict(xyz=cloud["xyz"].astype(np.float16), normal=cloud["normal"].astype(np.float16),
                  movable=cloud["movable"])
    common = dict(
        point=np.int32(point), rotation=pose.rotation.astype(np.float32),
        task=np.float32((target - start_object) / spec.joint.range), start_object=np.float32(start_object),
        target=np.float32(target), start_robot=start_robot.astype(np.float32), episode=episode, seed=seed,
        params={**spec.params, "category": category, "per_degree": unit},
        cloud_points=len(stored["xyz"]), cloud_sha256=cloud_checksum(stored),
    )
    if config.interaction == "trajectory":
        outcome = _trajectory_outcome(env, pose, target - start_object, rng)
        return CollectedEpisode(stored, EpisodeRecord.of(outcome, **common, wall_s=np.float32(
            time.perf_counter() - started)))
    refusal = ""
    if config.robot != FLOATING_FINGER and config.precheck != "none":
        contacts = base.robot_contacts_at if config.precheck == "ik_collision" else None
        refusal, _ = pose_refusal(RobotModel.from_agent(base.agent), pose, start_robot,
                                  np.random.default_rng([seed, 4]), robot_contacts=contacts)
    if refusal and not run_refused:
        outcome = PoseOutcome.refused()
    else:
        outcome = try_pose(config, env, pose, obs, info, seed, seed + controller_seed_offset)
    return CollectedEpisode(stored, EpisodeRecord.of(outcome, **common, wall_s=np.float32(
        time.perf_counter() - started), precheck=refusal))


def try_pose(config: CollectConfig, env, pose: InteractionPose, obs, info, seed: int,
             controller_seed: int) -> PoseOutcome:
    """The robot of ``env`` (just reset with ``seed`` to ``obs``, ``info``) tries ``pose`` as a collection does.

    The full robot reaches it (up to ``config.reach_s``) and interacts for ``config.interact_s``, one interaction,
    never re-planned; the floating finger starts at it. The outcome's ``reward`` follows ``config.reward``.
    """
    base = env.unwrapped
    start_object, target = float(info["object_qpos"][0]), float(info["target_qpos"][0])
    spec = base.object_spec
    controller = ControllerConfig(scheduler=SchedulerConfig(reach_time_s=config.reach_s, closed_loop=False))
    policy = MPPIPolicy(FixedPose(pose), env, config=controller, seed=controller_seed)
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
    toward = math.copysign(1.0, target - start_object) / per_degree(spec.joint.type, spec.joint.range)
    interacting = [step["object_q"] for step in result.history if step["phase"] == Phase.INTERACTING.value]
    reach_moved = ((interacting[0] if interacting else result.final) - start_object) * toward
    reward = result.success if config.reward == "sample_success" else result.motions >= 1
    return PoseOutcome(reward=int(reward), reached=any(result.reached),
                       moved_deg=float(np.float32((result.final - start_object) * toward)),
                       reach_moved_deg=float(np.float32(reach_moved)), sample_success=bool(result.success))


WAYPOINT_S = 1.5
"""The floating finger moves on to a trajectory's next waypoint after this long (s), or once it is there."""
SETTLE_S = 0.5
"""After the last waypoint the finger holds still this long (s) before the motion is measured."""
FINGER_GAIN = 5.0
"""The floating finger's joint-space gain (1/s) toward a waypoint."""
VATMART_TOLERANCE = 0.15
"""VAT-Mart's success rule: the achieved motion within this share of the task."""


def _trajectory_outcome(env, pose: InteractionPose, task: float, rng: np.random.Generator) -> TrajectoryOutcome:
    """Follow a sampled trajectory from ``pose`` with the floating finger, open loop; how it ended.

    ``task`` is the episode's task (joint units, signed).
    """
    base = env.unwrapped
    model = base.object_model
    offsets, guided = sample_offsets(model, pose.point, task, rng)
    _place_floating_finger(base, pose)
    lower, upper = base.agent.velocity_lower, base.agent.velocity_upper
    robot = base.agent.robot
    start = float(base.object.get_qpos()[0, 0])
    steps = round(WAYPOINT_S * base.control_freq)
    reached_all = True
    for waypoint in waypoint_poses(pose.point, pose.rotation, offsets):
        goal = FloatingFinger.qpos_at(waypoint[:3, 3], waypoint[:3, 2])
        for _ in range(steps):
            q = robot.get_qpos()[0].numpy().astype(float)
            error = goal - q
            error[3:] = np.remainder(error[3:] + np.pi, 2 * np.pi) - np.pi  # angles the short way round
            if np.abs(error[:3]).max() < 0.005 and np.abs(error[3:]).max() < math.radians(2.0):
                break
            env.step(np.clip(FINGER_GAIN * error, lower, upper).astype(np.float32))
        else:
            reached_all = False
    for _ in range(round(SETTLE_S * base.control_freq)):
        env.step(np.zeros(len(lower), dtype=np.float32))
    joint = base.object_spec.joint
    achieved = (float(base.object.get_qpos()[0, 0]) - start) / joint.range
    wanted = task / joint.range
    return TrajectoryOutcome(waypoints=offsets.astype(np.float32), guided=bool(guided),
                             achieved=float(np.float32(achieved)),
                             reward=int(abs(achieved - wanted) <= VATMART_TOLERANCE * abs(wanted)),
                             reached=reached_all)


# ---------------------------------------------------------------------------- files


def _atomic_save(path: Path, arrays: dict) -> None:
    scratch = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(scratch, **arrays)
    os.replace(scratch, path)


def append_json_line(path: Path, line: dict) -> None:
    """Append ``line`` to the JSON-lines file ``path`` (made with its folder if missing), flushed and fsynced."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(line) + "\n"
    with open(path, "a") as handle:
        if handle.tell() and not path.read_text().endswith("\n"):
            text = "\n" + text  # after a line cut short, start a new one
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())


def read_json_lines(path: Path) -> list[dict]:
    """The lines of a JSON-lines file written by :func:`append_json_line`, none if it is missing.

    A line cut short by a kill is dropped.
    """
    path = Path(path)
    if not path.exists():
        return []
    lines = []
    for text in path.read_text().splitlines():
        try:
            lines.append(json.loads(text))
        except json.JSONDecodeError:
            continue  # only an append cut short leaves one
    return lines


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def cloud_checksum(cloud: dict) -> str:
    """SHA-256 of a record's cloud as stored (``xyz``, ``normal`` float16, ``movable`` bool), in that order."""
    digest = hashlib.sha256()
    for key, dtype in (("xyz", np.float16), ("normal", np.float16), ("movable", np.bool_)):
        digest.update(np.ascontiguousarray(np.asarray(cloud[key]).astype(dtype)).tobytes())
    return digest.hexdigest()


class Collection:
    """The files of one collection run, a dataset, in ``directory`` (see the module docstring)."""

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
            found = settings_as_collected(json.loads(settings.read_text()))
            if found != wanted:
                raise ValueError(f"{settings} holds another run's settings {found}; resume with those or use another "
                                 f"directory for {wanted}")
        else:
            settings.write_text(json.dumps(wanted, indent=2) + "\n")
            # the clouds are regenerated from the seeds: they stay out of version control
            (directory / ".gitignore").write_text("clouds/\nmanifest.lock\n")
        return cls(directory, config)

    @classmethod
    def open(cls, directory: str | Path) -> Collection:
        """The dataset in ``directory``, with the settings its ``config.json`` holds."""
        directory = Path(directory)
        settings = directory / "config.json"
        if not settings.exists():
            raise FileNotFoundError(f"{directory} holds no dataset ({settings} is missing; aae collect writes it)")
        found = settings_as_collected(json.loads(settings.read_text()))
        return cls(directory, CollectConfig(**{**found, "categories": tuple(found["categories"])}))

    @property
    def shards(self) -> int:
        """Number of shards of the run: ``episodes`` over ``shard_size``, rounded up."""
        return math.ceil(self.config.episodes / self.config.shard_size)

    def shard_episodes(self, shard: int) -> range:
        """Indices of the episodes of shard ``shard``."""
        size = self.config.shard_size
        return range(shard * size, min((shard + 1) * size, self.config.episodes))

    def records_path(self, shard: int) -> Path:
        """The JSON-lines file of shard ``shard``'s records."""
        return self.directory / "records" / f"shard-{shard:05d}.jsonl"

    def clouds_path(self, shard: int) -> Path:
        """The merged clouds of shard ``shard`` (regenerable)."""
        return self.directory / "clouds" / f"shard-{shard:05d}.npz"

    def references_path(self, shard: int) -> Path:
        """The references of shard ``shard``'s clouds (:mod:`baselines.affordance.references`; committed)."""
        return self.directory / "reference" / f"shard-{shard:05d}.npz"

    def _manifest(self) -> dict:
        path = self.directory / "manifest.json"
        return json.loads(path.read_text()) if path.exists() else {}

    def records(self, shard: int) -> list[EpisodeRecord]:
        """The records written for shard ``shard``, by episode (a last line cut short by a crash is dropped)."""
        schema = self._manifest().get(self.records_path(shard).name, {}).get("record_schema", EpisodeRecord.SCHEMA)
        lines = read_json_lines(self.records_path(shard))  # a line cut short: its episode is collected again
        records = {line["episode"]: EpisodeRecord.from_json(line, schema) for line in lines}
        return [records[episode] for episode in sorted(records)]

    def shard_done(self, shard: int) -> bool:
        """Whether shard ``shard`` is finished and recorded in the manifest with exactly its episodes."""
        entry = self._manifest().get(self.records_path(shard).name)
        return entry is not None and entry["episodes"] == list(self.shard_episodes(shard))

    def missing(self, shard: int) -> list[int]:
        """Indices of the episodes of shard ``shard`` not yet recorded; none once the shard is done."""
        if self.shard_done(shard):
            return []
        have = {record.episode for record in self.records(shard)}
        return [i for i in self.shard_episodes(shard) if i not in have]

    def save_episode(self, shard: int, episode: int, collected: CollectedEpisode) -> None:
        """Write episode ``episode``: its cloud into the cache, its reference, then its record's line, flushed.

        The reference goes beside the records before the line does: a shard left unfinished by a handover keeps
        them, and another CPU then checks its clouds as it checks a finished shard's.
        """
        staging = self.directory / "clouds" / f"shard-{shard:05d}"
        staging.mkdir(parents=True, exist_ok=True)
        _atomic_save(staging / f"ep-{episode:07d}.npz", collected.cloud)
        references = {**load_references(self.references_path(shard)), episode: CloudReference.of(collected.cloud)}
        save_references(self.references_path(shard), sorted(references), [references[k] for k in sorted(references)])
        append_json_line(self.records_path(shard), collected.record.to_json())

    def finish_shard(self, shard: int) -> None:
        """Sort a complete shard's records, merge its clouds (regenerating any missing) and record its checksum."""
        records = self.records(shard)
        if [record.episode for record in records] != list(self.shard_episodes(shard)):
            raise ValueError(f"{self.records_path(shard)} does not hold exactly the episodes of shard {shard}")
        path = self.records_path(shard)
        scratch = path.with_name(path.name + ".tmp")
        scratch.write_text("".join(json.dumps(record.to_json()) + "\n" for record in records))
        os.replace(scratch, path)
        staging = self.directory / "clouds" / f"shard-{shard:05d}"
        if all((staging / f"ep-{i:07d}.npz").exists() for i in self.shard_episodes(shard)):
            clouds = [dict(np.load(staging / f"ep-{i:07d}.npz")) for i in self.shard_episodes(shard)]
            _atomic_save(self.clouds_path(shard), merge_clouds(clouds))
            save_references(self.references_path(shard), list(self.shard_episodes(shard)),
                            [CloudReference.of(cloud) for cloud in clouds])
        else:
            regenerate_clouds(self, [shard])
        entry = dict(sha256=file_sha256(path), episodes=list(self.shard_episodes(shard)),
                     successes=sum(int(record.reward) for record in records), numerics=numerics().as_json(),
                     record_schema=EpisodeRecord.SCHEMA)
        if all(record.wall_s is not None for record in records):
            entry["seconds"] = float(sum(record.wall_s for record in records))
        # workers merge shards at once: without the lock, one's read-modify-write would drop another's entry
        with open(self.directory / "manifest.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            manifest = self._manifest()
            manifest[path.name] = entry
            manifest_scratch = self.directory / "manifest.json.tmp"
            manifest_scratch.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
            os.replace(manifest_scratch, self.directory / "manifest.json")
        if staging.exists():
            for file in staging.iterdir():
                file.unlink()
            staging.rmdir()

    def verify(self) -> int:
        """Check every finished shard's records against their checksum; returns the episodes they hold."""
        total = 0
        for name, entry in self._manifest().items():
            if file_sha256(self.directory / "records" / name) != entry["sha256"]:
                raise ValueError(f"{self.directory / 'records' / name}: checksum mismatch")
            total += len(entry["episodes"])
        return total

    def finished_shards(self) -> list[int]:
        """The finished shards, in order."""
        return sorted(int(name[len("shard-"):-len(".jsonl")]) for name in self._manifest())

    def shard_arrays(self, shard: int) -> dict:
        """A finished shard as arrays: its clouds and its records' entries stacked.

        The clouds (``xyz``, ``normal``, ``movable`` with ``offsets``) are regenerated and checked where the cache
        lacks them.
        """
        path = self.clouds_path(shard)
        if not path.exists():
            regenerate_clouds(self, [shard])
        arrays = dict(np.load(path))
        records = self.records(shard)
        for k, record in enumerate(records):
            points = arrays["offsets"][k + 1] - arrays["offsets"][k]
            if points != record.cloud_points:
                raise ValueError(f"{path}: episode {record.episode} has {points} points, its record "
                                 f"{record.cloud_points}; delete {path} to regenerate it")
        fields = [record.arrays() for record in records]
        for key in fields[0]:
            arrays[key] = np.stack([entry[key] for entry in fields])
        return arrays


def merge_clouds(clouds: list[dict]) -> dict:
    """Episodes' clouds concatenated (``xyz``, ``normal``, ``movable``) with ``offsets`` (E + 1,)."""
    sizes = np.array([len(cloud["xyz"]) for cloud in clouds])
    merged = {key: np.concatenate([cloud[key] for cloud in clouds]) for key in CLOUD_KEYS}
    merged["offsets"] = np.concatenate([[0], np.cumsum(sizes)])
    return merged


ROTATION_ATOL = 1e-4
"""How far a regenerated pose's rotation entries may lie from the record's. The rotation turns the drawn point's
normal; on another code path that normal may lie a few 1e-6 off (measured: 2.6e-6 with numpy's or OpenBLAS's path
forced), while another draw lies 0.1 or more off."""


def regenerate_cloud(config: CollectConfig, record: EpisodeRecord, envs: dict,
                     reference: CloudReference | None = None) -> tuple[dict, bool]:
    """(The cloud of a record rebuilt from its env seed and checked, whether its bytes are the recorded ones).

    ``envs`` is a cache {env id: env}. The env is reset with the record's seed and the robot's camera captures the
    cloud with the episode's generator, as the collection did. A cloud whose bytes differ from the record's (its
    SHA-256) must match ``reference`` within :class:`~baselines.affordance.references.CloudTolerance` (another CPU
    may round the last bits differently). The random pose drawn next must be the recorded one: the same point (in a
    cloud whose bytes differ, as many places along the movable part away as points may change sides between the door
    and the frame: the draw picks the k-th movable point; measured, the next one, with the same rotation to 8e-8),
    and the rotation within :data:`ROTATION_ATOL`. Raises ``ValueError`` naming the episode and by how much it
    differs.
    """
    episode, seed = record.episode, record.seed
    name = env_id(config.task, config.categories[episode % len(config.categories)])
    if name not in envs:
        envs[name] = collection_env(config, name)
    base = envs[name].unwrapped
    envs[name].reset(seed=seed)
    rng = np.random.default_rng([seed, 3])
    cloud = object_cloud(base, rng, config.max_points)
    stored = dict(xyz=cloud["xyz"].astype(np.float16), normal=cloud["normal"].astype(np.float16),
                  movable=cloud["movable"])
    identical = cloud_checksum(stored) == record.cloud_sha256
    if not identical:
        where = f"episode {episode} (env seed {seed}): the regenerated cloud ({len(stored['xyz'])} points) differs"
        if reference is None:
            raise ValueError(f"{where} from the recorded one ({record.cloud_points} points, SHA-256 "
                             f"{record.cloud_sha256[:12]}...), and the shard has no reference to check it within "
                             f"tolerance")
        problems = reference.differences(stored)
        if problems:
            raise ValueError(f"{where} from its reference beyond tolerance: " + "; ".join(problems))
    point, pose = RandomProposer.draw(cloud, cloud["movable"], rng)
    # the draw picks the k-th movable point: k points changed sides before it move it k places along the part
    movable = np.flatnonzero(cloud["movable"])
    places = abs(int(np.searchsorted(movable, point)) - int(np.searchsorted(movable, record.point)))
    allowed = 0 if identical else int(max(1, CloudTolerance().movable_share * len(cloud["xyz"])))
    if places > allowed or not np.allclose(pose.rotation, record.rotation, rtol=0.0, atol=ROTATION_ATOL):
        worst = float(np.max(np.abs(pose.rotation - record.rotation)))
        raise ValueError(f"episode {episode} (env seed {seed}): the regenerated pose differs from the recorded one "
                         f"(point {point}, recorded {record.point}, {places} places apart on the part, tolerance "
                         f"{allowed}; rotation entries up to {worst:.2g} off, tolerance {ROTATION_ATOL:g})")
    return stored, identical


@dataclass
class Regeneration:
    """What :func:`regenerate_clouds` checked: clouds with the recorded bytes, and clouds within tolerance."""

    identical: int = 0
    within_tolerance: int = 0

    @property
    def checked(self) -> int:
        """Every episode checked."""
        return self.identical + self.within_tolerance

    def __add__(self, other: Regeneration) -> Regeneration:
        return Regeneration(self.identical + other.identical, self.within_tolerance + other.within_tolerance)


def regenerate_clouds(collection: Collection, shards=None, episodes: int | None = None,
                      write: bool = True) -> Regeneration:
    """Rebuild and check the clouds of ``shards`` (default: every finished shard) from their records' seeds.

    ``episodes``: only the first this many of each shard (then nothing is written). With ``write``, each complete
    shard's clouds go to its :meth:`Collection.clouds_path`, and a shard without references whose clouds all have
    the recorded bytes gets them. Raises ``ValueError`` at the first cloud that differs from its record beyond
    tolerance.
    """
    envs: dict = {}
    done = Regeneration()
    try:
        for shard in collection.finished_shards() if shards is None else shards:
            records = collection.records(shard)[:episodes]
            references = load_references(collection.references_path(shard))
            checked = [regenerate_cloud(collection.config, record, envs, references.get(record.episode))
                       for record in records]
            clouds = [cloud for cloud, _ in checked]
            same = sum(identical for _, identical in checked)
            done.identical += same
            done.within_tolerance += len(checked) - same
            if write and episodes is None:
                collection.clouds_path(shard).parent.mkdir(exist_ok=True)
                _atomic_save(collection.clouds_path(shard), merge_clouds(clouds))
                if not references and same == len(checked):
                    save_references(collection.references_path(shard), [record.episode for record in records],
                                    [CloudReference.of(cloud) for cloud in clouds])
    finally:
        for env in envs.values():
            env.close()
    return done


def regenerate_shard(arguments) -> int:
    """:func:`regenerate_clouds` of one shard, for a worker process: (dataset directory, shard) -> its counts."""
    directory, shard = arguments
    return regenerate_clouds(Collection.open(directory), [shard])


DATASET_DIR = Path(__file__).with_name("datasets")
"""Where the shipped datasets live, one folder each (``{agent}-{task}``, as the checkpoints trained on them)."""


def shipped_datasets() -> list[Path]:
    """The dataset folders in :data:`DATASET_DIR`, sorted."""
    return sorted(path.parent for path in DATASET_DIR.glob("*/config.json"))


def _work(arguments) -> int:
    """Collect one shard's missing episodes and merge it; returns how many were collected."""
    directory, config, shard = arguments
    collection = Collection(directory, config)
    envs: dict = {}
    done = 0
    for episode in collection.missing(shard):
        collection.save_episode(shard, episode, run_collection_episode(config, episode, envs))
        done += 1
    for env in envs.values():
        env.close()
    collection.finish_shard(shard)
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
