"""The pose module's ``aae`` commands: ``collect``, ``train``, ``release`` and the benches ``affordance``, ``labels``.

    aae collect --task open|close --robot R --episodes N [--workers W] [--seed S] [--shard-size K] --out DIR
        training data for the pose module: random poses on the observed movable part, tried by the full
        robot (mobile_panda_finger) or the bare finger (floating_finger); resumable (see
        baselines.affordance.collect).
    aae dataset list|verify|regenerate [DIR ...] [--episodes N] [--workers W]
        the datasets' counts; their records' checksums and the first N clouds rebuilt from the seeds
        against theirs; every cloud rebuilt into DIR/clouds (training does this where clouds are missing).
    aae train --data DIR [DIR ...] --out DIR [--epochs N] [--points N] [--learning-rate X] [--batch-size N] ...
        train the pose module on collected data (resumes from DIR/last.pt; see baselines.affordance.train).
        The defaults are the paper's recipe; each TrainConfig setting has a flag (aae train --help), and a
        model card lists where its run differed from the recipe.
    aae gate --checkpoint PATH --task T [--robot R] [--objects N] [--workers W] [--out FILE] [--random-from FILE ...]
        the shipping gate: on N unseen objects, the checkpoint's top proposal against the random pose,
        each tried once by the robot; counts and the paired sign test's p-value. --random-from takes the
        random pose's outcomes from earlier gates of the same settings where the pose is the same.
    aae release --run DIR --name AGENT-TASK [--dir DIR] [--gate FILE] [--labels FILE ...] [--labels-before FILE ...]
        ship a run's best epoch without optimizer state, with a model card built from the run and
        its data (default into baselines/affordance/checkpoints, where the agents look); the card adds
        the gate's outcome and the labels' flip rate from those commands' --out files.
    aae bench affordance [--episodes N]
        collection throughput (episodes per hour per core, both robots) beside the paper's, and the
        inference latency of one cloud.
    aae bench labels [--task T] [--robot R] [--episodes N] [--seed S] [--workers W] [--out FILE]
        N collection poses each run twice under other controller noise: how often the rewards
        agree, and the ROC-AUC ceiling that sets for any pose module trained on such data, for
        each collection check (none, ik, ik_collision).

Parsing imports no simulator and no torch; each command imports what it runs.
"""

from __future__ import annotations

import argparse
import time

from agent_aware_envs.cli import positive_int
from agent_aware_envs.protocols import TASKS
from agent_aware_envs.robots import ROBOT_UIDS
from baselines.affordance.config import (
    BALANCING,
    INTERACTIONS,
    LABELS,
    MODEL_KINDS,
    PRECHECKS,
    REWARDS,
    VALIDATION_LOSSES,
    CollectConfig,
    TrainConfig,
)


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Add ``collect``, ``train`` and ``release`` to the ``aae`` subcommands."""
    defaults = CollectConfig()
    p_collect = commands.add_parser("collect", help="collect pose-module training data (resumable)")
    p_collect.add_argument("--task", required=True, choices=list(TASKS))
    p_collect.add_argument("--robot", default=defaults.robot, choices=list(ROBOT_UIDS))
    p_collect.add_argument("--episodes", type=positive_int, required=True)
    p_collect.add_argument("--workers", type=positive_int, default=1)
    p_collect.add_argument("--seed", type=int, default=defaults.seed)
    p_collect.add_argument("--shard-size", type=positive_int, default=defaults.shard_size)
    p_collect.add_argument("--precheck", default=defaults.precheck, choices=sorted(PRECHECKS),
                           help="the full robot's feasibility check of each drawn pose (a refused pose is a failure)")
    p_collect.add_argument("--reward", default=defaults.reward, choices=sorted(REWARDS),
                           help="what labels a pose a success: the interaction's 5 deg (the paper's) or the env's "
                                "sample success over the episode")
    p_collect.add_argument("--interact-s", type=float, default=defaults.interact_s, help="the interaction window (s)")
    p_collect.add_argument("--interaction", default=defaults.interaction, choices=sorted(INTERACTIONS),
                           help="what an episode tries: a pose (the paper's) or a VAT-Mart trajectory (floating "
                                "finger)")
    p_collect.add_argument("--joint-physics", default=defaults.joint_physics,
                           help="the object joint's physics preset "
                                f"(default: the envs' default, {defaults.joint_physics})")
    p_collect.add_argument("--out", required=True)
    p_collect.set_defaults(func=lambda args: collect(args.task, args.robot, args.episodes, args.workers, args.seed,
                                                     args.shard_size, args.out, args.precheck, args.reward,
                                                     args.interact_s, args.interaction, args.joint_physics))
    p_dataset = commands.add_parser("dataset", help="pose-module datasets: list, verify, regenerate their clouds")
    datasets = p_dataset.add_subparsers(dest="dataset_command", required=True)
    p_list = datasets.add_parser("list", help="each dataset's counts and whether its clouds are regenerated")
    p_list.add_argument("dirs", nargs="*", help=f"default: every dataset in {DATASETS_HELP}")
    p_list.set_defaults(func=lambda args: list_datasets(args.dirs))
    p_verify = datasets.add_parser("verify", help="check the records' checksums and regenerate the first episodes' "
                                                  "clouds against theirs")
    p_verify.add_argument("dirs", nargs="*", help=f"default: every dataset in {DATASETS_HELP}")
    p_verify.add_argument("--episodes", type=positive_int, default=50,
                          help="episodes per dataset whose clouds are rebuilt")
    p_verify.set_defaults(func=lambda args: verify_datasets(args.dirs, args.episodes))
    p_regenerate = datasets.add_parser("regenerate", help="rebuild every cloud of a dataset from its seeds, checked")
    p_regenerate.add_argument("dir")
    p_regenerate.add_argument("--workers", type=positive_int, default=1)
    p_regenerate.set_defaults(func=lambda args: regenerate_dataset(args.dir, args.workers))
    p_train = commands.add_parser("train", help="train the pose module on collected data (resumable)")
    p_train.add_argument("--data", nargs="+", required=True)
    p_train.add_argument("--out", required=True)
    p_train.add_argument("--epochs", type=positive_int, default=TrainConfig.max_epochs,
                         help="at most this many (early stopping may end sooner)")
    p_train.add_argument("--points", type=positive_int, default=TrainConfig.points)
    choices = dict(balance_by=sorted(BALANCING), validation_loss=sorted(VALIDATION_LOSSES), label=sorted(LABELS))
    for key, text in RECIPE_FLAGS.items():
        default = TrainConfig.__dataclass_fields__[key].default
        # None: only the flags given are recorded and passed, the rest keep TrainConfig's (the paper's) values
        shown = default if isinstance(default, str) else f"{default:g}"
        p_train.add_argument(_recipe_flag(key), type=type(default), default=None, help=f"{text} (default {shown})",
                             choices=choices.get(key))
    p_train.add_argument("--model", default="pose_module", choices=list(MODEL_KINDS),
                         help="what to train: the paper's pose module, or the VAT-Mart networks on trajectory datasets")
    p_train.set_defaults(func=_train_command)
    p_gate = commands.add_parser("gate", help="a checkpoint's top proposal against the random pose on unseen objects")
    p_gate.add_argument("--checkpoint", required=True)
    p_gate.add_argument("--task", required=True, choices=list(TASKS))
    p_gate.add_argument("--robot", default=defaults.robot, choices=list(ROBOT_UIDS))
    p_gate.add_argument("--objects", type=positive_int, default=200)
    p_gate.add_argument("--workers", type=positive_int, default=1)
    p_gate.add_argument("--out", default=None, help="append each object's outcomes here as it ends (JSON lines); "
                                                      "the same file resumes the run")
    p_gate.add_argument("--random-from", nargs="+", default=(), metavar="FILE",
                        help="earlier aae gate --out files of the same task and robot: the random pose's outcome is "
                             "taken from them on each object where that pose is the same (SHA-256), not tried again")
    p_gate.set_defaults(func=lambda args: gate(args.checkpoint, args.task, args.robot, args.objects, args.workers,
                                               args.out, args.random_from))
    p_release = commands.add_parser("release", help="ship a training run's best epoch with its model card")
    p_release.add_argument("--run", required=True, help="an aae train --out folder")
    p_release.add_argument("--name", required=True, help="e.g. agent_aware-open (the agents look for AGENT-TASK)")
    p_release.add_argument("--dir", default=None, help="default: baselines/affordance/checkpoints")
    p_release.add_argument("--gate", default=None, help="an aae gate --out file of the run's best.pt, for the card")
    p_release.add_argument("--labels", nargs="+", default=(),
                           help="aae bench labels --out files run as the data was collected, for the card's flip rate")
    p_release.add_argument("--labels-before", nargs="+", default=(),
                           help="aae bench labels --out files read with the paper's labelling, for the flip rate "
                                "before the data's")
    p_release.set_defaults(func=lambda args: release_checkpoint(args.run, args.name, args.dir, args.gate, args.labels,
                                                                args.labels_before))


def add_benches(benches: argparse._SubParsersAction) -> None:
    """Add the benches ``affordance`` and ``labels`` to ``aae bench``."""
    p_affordance = benches.add_parser("affordance", help="collection throughput per core and one cloud's inference")
    p_affordance.add_argument("--episodes", type=positive_int, default=6, help="episodes per robot")
    p_affordance.set_defaults(func=lambda args: bench_affordance(args.episodes))
    p_labels = benches.add_parser("labels", help="collection poses run twice: how far their rewards agree")
    p_labels.add_argument("--task", default="close", choices=list(TASKS))
    p_labels.add_argument("--robot", default=CollectConfig.robot, choices=list(ROBOT_UIDS))
    p_labels.add_argument("--episodes", type=positive_int, default=6, help="poses, each run twice")
    p_labels.add_argument("--seed", type=int, default=LABEL_BENCH_SEED)
    p_labels.add_argument("--workers", type=positive_int, default=1)
    p_labels.add_argument("--out", default=None, help="write each pose's two runs here (JSON lines)")
    p_labels.add_argument("--interact-s", type=float, default=CollectConfig.interact_s,
                          help="the collection's interaction window (s)")
    p_labels.add_argument("--reward", default=CollectConfig.reward, choices=sorted(REWARDS),
                          help="the label the figures are of")
    p_labels.set_defaults(func=lambda args: bench_labels(args.task, args.robot, args.episodes, args.seed, args.workers,
                                                         args.out, args.interact_s, args.reward))


def _train_command(args: argparse.Namespace) -> None:
    recipe = {key: getattr(args, key) for key in RECIPE_FLAGS if getattr(args, key) is not None}
    try:
        train_pose_module(args.data, args.out, args.epochs, args.points, recipe, args.model)
    except ValueError as error:
        raise SystemExit(f"error: {error}") from error


def collect(task: str, robot: str, episodes: int, workers: int, seed: int, shard_size: int, out: str,
            precheck: str = CollectConfig.precheck, reward: str = CollectConfig.reward,
            interact_s: float = CollectConfig.interact_s, interaction: str = CollectConfig.interaction,
            joint_physics: str = CollectConfig.joint_physics) -> dict:
    """Collect (or finish collecting) a pose-module dataset; prints progress and a summary."""
    from baselines.affordance.collect import collect as run_collection

    config = CollectConfig(task=task, robot=robot, episodes=episodes, seed=seed, shard_size=shard_size,
                           precheck=precheck, reward=reward, interact_s=interact_s, interaction=interaction,
                           joint_physics=joint_physics)
    result = run_collection(config, out, workers=workers)
    rate = result["collected"] / result["seconds"] * 3600 if result["collected"] else 0.0
    print(f"{out}: {result['total']}/{episodes} episodes ({result['collected']} collected now, {rate:.0f}/h with "
          f"{workers} worker(s)); "
          f"successes {result['successes']} = {result['successes'] / max(result['total'], 1):.1%}")
    return result


DATASETS_HELP = "baselines/affordance/datasets"
"""Where the shipped datasets live (the command line names it without importing the package's data module)."""


def _dataset_dirs(dirs: list[str]) -> list[str]:
    from baselines.affordance.collect import shipped_datasets

    return dirs or [str(path) for path in shipped_datasets()]


def list_datasets(dirs: list[str]) -> list[dict]:
    """Print each dataset's settings, counts and cloud cache; returns the rows."""
    from baselines.affordance.collect import Collection

    rows = []
    for directory in _dataset_dirs(dirs):
        collection = Collection.open(directory)
        config, shards = collection.config, collection.finished_shards()
        records = [record for shard in shards for record in collection.records(shard)]
        cached = sum(collection.clouds_path(shard).exists() for shard in shards)
        row = dict(dataset=directory, task=config.task, robot=config.robot, precheck=config.precheck,
                   episodes=len(records), planned=config.episodes, successes=sum(r.reward for r in records),
                   refused=sum(1 for r in records if r.precheck), shards=len(shards), clouds=cached)
        rows.append(row)
        print(f"{directory}: {config.task}, {config.robot}, check {config.precheck}; "
              f"{row['episodes']}/{config.episodes} "
              f"episodes in {len(shards)} finished shards, {row['successes']} successes, {row['refused']} refused; "
              f"clouds regenerated for {cached}/{len(shards)} shards")
    return rows


def verify_datasets(dirs: list[str], episodes: int) -> int:
    """Check each dataset's records and rebuild its first ``episodes`` clouds against them.

    A cloud must have its record's bytes or, where this CPU rounds differently, lie within tolerance of its
    reference. Prints a line per dataset and returns the episodes checked (a cloud beyond tolerance is an error).
    """
    from baselines.affordance.collect import Collection, Regeneration, regenerate_clouds

    checked = 0
    for directory in _dataset_dirs(dirs):
        collection = Collection.open(directory)
        try:
            total = collection.verify()
        except ValueError as error:
            raise SystemExit(f"error: {error}") from error
        todo, done = episodes, Regeneration()
        for shard in collection.finished_shards():
            if todo <= 0:
                break
            try:
                part = regenerate_clouds(collection, [shard], episodes=min(todo, len(collection.shard_episodes(shard))),
                                         write=False)
            except ValueError as error:
                raise SystemExit(f"error: {directory}: {error}") from error
            done += part
            todo -= part.checked
        checked += done.checked
        print(f"{directory}: records of {total} episodes match their checksums; the clouds of the first "
              f"{done.checked} regenerated from their seeds match theirs ({_regeneration_counts(done)})")
    return checked


def _regeneration_counts(done) -> str:
    return f"{done.identical} to the byte, {done.within_tolerance} within tolerance of their references"


def regenerate_dataset(directory: str, workers: int) -> int:
    """Rebuild every finished shard's clouds of a dataset into its ``clouds/``, checked; returns the episodes."""
    from baselines.affordance.collect import Collection, Regeneration, regenerate_clouds, regenerate_shard

    collection = Collection.open(directory)
    shards = collection.finished_shards()
    started = time.perf_counter()
    if workers > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            done = sum(pool.map(regenerate_shard, [(directory, shard) for shard in shards], chunksize=1),
                       Regeneration())
    else:
        done = regenerate_clouds(collection, shards)
    print(f"{directory}: the clouds of {done.checked} episodes in {len(shards)} shards regenerated and checked "
          f"({_regeneration_counts(done)}; {time.perf_counter() - started:.0f} s)")
    return done.checked


def gate(checkpoint: str, task: str, robot: str, objects: int, workers: int, out: str | None,
         random_from=()) -> dict:
    """Run the shipping gate (:func:`baselines.affordance.gate.task_gate`) and print its counts and p-value."""
    from baselines.affordance.gate import GATE_P, gate_config, task_gate

    config = gate_config(task, robot)
    result = task_gate(checkpoint, config, objects, workers, out, random_from)
    print(f"gate, {checkpoint}, {task}, {robot}: {objects} unseen objects (env seeds {config.seed}..."
          f"{config.seed + objects - 1}); reached and moved: top proposal {result['model']}/{objects}, random pose "
          f"{result['random']}/{objects}; alone {result['wins']} against {result['losses']}, sign test p = "
          f"{result['p']:.2g}: {'passes' if result['passes'] else 'does not pass'} (p < {GATE_P}); moved, reached or "
          f"not: {result['model_moved']}/{objects} and {result['random_moved']}/{objects}; random outcomes taken from "
          f"an earlier gate: {result['random_reused']}")
    return result


RECIPE_FLAGS = {
    "learning_rate": "Adam's learning rate",
    "batch_size": "samples per batch",
    "plateau_patience": "epochs without a plateau-threshold gain before the learning rate is cut",
    "plateau_factor": "the cut's factor",
    "plateau_threshold": "relative gain the schedule counts as one",
    "min_learning_rate": "the schedule's floor",
    "stop_patience": "epochs without a stop-threshold gain before training stops",
    "stop_threshold": "relative gain early stopping counts as one",
    "validation": "share of the objects held out",
    "balance_by": "how the training set gets as many successes as failures: dropping the larger class, or "
                  "repeating the smaller one (every episode kept)",
    "validation_loss": "how the held-out episodes weigh in the validation loss the schedule and early stopping "
                       "follow: successes and failures half each (balanced), or each episode once (natural)",
    "seed": "the split's, the balancing's, the sampling's and the initial weights' seed",
    "data_episodes": "train on the first this many episodes of each dataset (0: all)",
    "max_training_samples": "at most this many training samples after balancing, half of each class (0: all; the "
                            "paper's balanced set held about 3300)",
    "label": "a sample's label: the reward its collection recorded, or Table I's sample success (the pose reached "
             "and the part moved 5 deg toward the target), both read from the records",
}
"""TrainConfig fields with an ``aae train`` flag (``--learning-rate`` and so on); unset ones keep the paper's value."""


def _recipe_flag(key: str) -> str:
    """The ``aae train`` flag of TrainConfig field ``key``."""
    return f"--{key.replace('_', '-')}"


def train_pose_module(data: list[str], out: str, epochs: int, points: int, recipe: dict | None = None,
                      model: str = "pose_module") -> dict:
    """Train (or resume training) the pose module, or another of :data:`MODEL_KINDS`; prints one line per epoch.

    ``recipe`` overrides :class:`~baselines.affordance.train.TrainConfig` fields named in :data:`RECIPE_FLAGS`.
    """
    from baselines.affordance.release import record_command
    from baselines.affordance.train import model_kind, resumable_state, train

    recipe = recipe or {}
    unknown = set(recipe) - set(RECIPE_FLAGS)
    if unknown:
        raise ValueError(f"no training setting {sorted(unknown)}; the settings are {sorted(RECIPE_FLAGS)}")
    kind = model_kind(model)
    config = TrainConfig(max_epochs=epochs, points=points, **recipe)
    resumable_state(out, config)  # a run resumed with other settings fails here, before its command is recorded
    flags = [word for key, value in recipe.items() for word in (_recipe_flag(key), str(value))]
    if model != "pose_module":
        flags += ["--model", model]
    record_command(out, ["train", "--data", *data, "--out", out, "--epochs", str(epochs), "--points", str(points),
                         *flags])
    result = train(data, out, config, kind=kind)
    print(f"{out}: {result['epochs']} epochs, best validation loss {result['best']:.4f}")
    return result


def release_checkpoint(run: str, name: str, directory: str | None, gate: str | None = None, labels=(),
                       labels_before=()) -> tuple:
    """Ship a training run's best epoch as NAME.pt with its model card NAME.md; prints both paths."""
    from baselines.affordance.release import release

    checkpoint, card = release(run, name, directory, gate, tuple(labels), tuple(labels_before))
    print(f"{checkpoint} ({checkpoint.stat().st_size / 1e6:.1f} MB), model card {card}")
    return checkpoint, card


PAPER_COLLECTION_RATE = 12000 / 15.0 / 4
"""Paper: 12 000 episodes in about 15 h on a 4-core laptop CPU (episodes per hour per core)."""


def _timed_collection(robot: str, episodes: int) -> tuple[float, float]:
    """Wall and physics (``scene.step``) seconds of collection episodes 0 .. ``episodes`` - 1 of ``robot``.

    One untimed episode per category comes first: a process's first env (the robot's files, the render device, the
    kernels' builds) takes seconds once, which a collection of thousands of episodes never sees again.
    """
    from mani_skill.envs.scene import ManiSkillScene

    from agent_aware_envs.profiling import SectionTimer
    from baselines.affordance.collect import run_collection_episode

    config = CollectConfig(robot=robot, episodes=episodes)
    envs: dict = {}
    for episode in range(len(config.categories)):
        run_collection_episode(config, episode, envs)
    timer = SectionTimer()
    timer.wrap(ManiSkillScene, "step", "physics")  # the class's: an episode's reset builds its scene anew
    start = time.perf_counter()
    for episode in range(episodes):
        run_collection_episode(config, episode, envs)
    wall = time.perf_counter() - start
    timer.uninstall()
    for env in envs.values():
        env.close()
    return wall, timer.seconds["physics"]


def _env_step_seconds(env_id: str, steps: int = 50) -> float:
    """Seconds of one ``env.step`` (zero action, the default observation) after 20 untimed ones."""
    import gymnasium as gym
    import numpy as np

    env = gym.make(env_id)
    env.reset(seed=0)
    action = np.zeros(env.unwrapped.single_action_space.shape, dtype=np.float32)
    for _ in range(20):
        env.step(action)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    seconds = (time.perf_counter() - start) / steps
    env.close()
    return seconds


def bench_affordance(episodes: int) -> dict:
    """Collection throughput per core for both robots, and one cloud's inference latency, side by side.

    Each robot's episodes are timed after one untimed episode per category (:func:`_timed_collection`); the speed
    lines divide their wall time by their physics time, and the inference by one ``env.step`` of the same run.
    """
    import gymnasium as gym
    import torch

    from agent_aware_envs.profiling import SpeedLine
    from baselines.affordance.inference import AffordanceModel
    from baselines.affordance.network import AffordanceNetwork

    torch.set_num_threads(1)
    result = {}
    for robot in ROBOT_UIDS:
        wall, physics = _timed_collection(robot, episodes)
        result[robot] = episodes / wall * 3600
        print(f"collection, {robot:19s}: {result[robot]:6.0f} episodes/h on one core "
              f"= {result[robot] / PAPER_COLLECTION_RATE:.1f}x the paper's {PAPER_COLLECTION_RATE:.0f}/h per core")
        print(SpeedLine(f"collection episode / its physics, {robot}", wall / episodes, physics / episodes).text())
    model = AffordanceModel(AffordanceNetwork())
    env = gym.make("AgentAware/OpenOven-v0", obs_mode="pointcloud")
    obs, _ = env.reset(seed=0)
    cloud = {key: obs[key][0].numpy() for key in ("xyz", "normal", "movable_mask")}
    env.close()
    model.best_poses(cloud, 0.5)
    start = time.perf_counter()
    for _ in range(3):
        model.best_poses(cloud, 0.5)
    result["inference_ms"] = (time.perf_counter() - start) / 3 * 1e3
    print(f"inference, one cloud ({model.points} points, {model.orientations} orientations), one core: "
          f"{result['inference_ms']:.0f} ms")
    print(SpeedLine("pose inference / env.step", result["inference_ms"] / 1e3,
                    _env_step_seconds("AgentAware/OpenOven-v0")).text())
    return result


LABEL_BENCH_SEED = 2_000_000
"""First env seed of ``aae bench labels``: clear of the collections (from 0) and the evaluations (from 1 000 000)."""


REPEAT_SEED_OFFSET = 7919
"""What ``aae bench labels`` adds to each episode's controller seed for its second run."""


def _label_pair(arguments) -> dict:
    """One pose of the label bench run twice: its env seed, both runs' rewards and reach flags, and the refusal."""
    from baselines.affordance.collect import run_collection_episode

    config, episode = arguments
    envs: dict = {}
    runs = [run_collection_episode(config, episode, envs, offset, run_refused=True).record
            for offset in (0, REPEAT_SEED_OFFSET)]
    for env in envs.values():
        env.close()
    return dict(episode=episode, seed=config.seed + episode, reward=[r.reward for r in runs],
                reached=[r.reached for r in runs], precheck=runs[0].precheck,
                moved_deg=[round(r.moved_deg, 2) for r in runs],
                reach_moved_deg=[round(r.reach_moved_deg, 2) for r in runs],
                sample_success=[r.sample_success for r in runs], wall_s=[round(r.wall_s, 2) for r in runs])


def bench_labels(task: str, robot: str, episodes: int, seed: int, workers: int = 1, out: str | None = None,
                 interact_s: float = CollectConfig.interact_s, reward: str = CollectConfig.reward) -> dict:
    """Collection episodes ``seed``, ``seed + 1``, ... run twice each, the second under other controller noise.

    Both runs share object, start and pose; the controller runs on every pose, and each pose's feasibility check
    (``ik_collision``, which also gives the ``ik`` verdict) is recorded. The result, per collection check (a key of
    :data:`~baselines.affordance.metrics.PRECHECK_REFUSALS`: the rewards a collection with that check would have),
    says how far a pose's reward is the pose's (:func:`~baselines.affordance.metrics.label_statistics`). ``out``: a
    JSON-lines file with each pose's pair (written at the end). ``interact_s``: the collection's interaction window
    (s); ``reward``: the label the figures are of (both are written to ``out``).
    """
    import json

    from baselines.affordance.metrics import PRECHECK_REFUSALS, label_statistics

    config = CollectConfig(task=task, robot=robot, episodes=episodes, seed=seed, precheck="ik_collision",
                           interact_s=interact_s)
    jobs = [(config, i) for i in range(episodes)]
    if workers > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            pairs = pool.map(_label_pair, jobs, chunksize=1)
    else:
        pairs = [_label_pair(job) for job in jobs]
    if out is not None:
        with open(out, "w") as file:
            file.writelines(json.dumps(pair) + "\n" for pair in pairs)
    print(f"labels, {task}, {robot}: {episodes} poses run twice (env seeds {seed}..{seed + episodes - 1}, "
          f"controller seeds +0 and +{REPEAT_SEED_OFFSET}; {interact_s:g} s of interaction; reward {reward})")
    results = {}
    checks = PRECHECK_REFUSALS if robot != "floating_finger" else {"none": set()}
    for check, refused in checks.items():
        result = results[check] = label_statistics(pairs, refused, reward)
        print(f"  collection check {check}: {result['refused']:.1%} of the poses refused; "
              f"successes {result['rate']:.1%}; "
              f"the two runs disagree on {result['split']:.1%} of the poses; run 1's reward as a score for run 2's: "
              f"ROC-AUC {result['run_as_score_auc']:.3f}")
        print(f"    ceiling on any predictor's ROC-AUC against one run: {result['ceiling_auc']:.3f} "
              f"(bootstrap 5-95%: {result['ceiling_low']:.3f} to {result['ceiling_high']:.3f}); the reach flag differs "
              f"on {result['reach_split']:.1%} of the poses; of the {result['reached_both']:.1%} reached in both runs, "
              f"the rewards differ on {result['split_reached_both']:.1%}")
    return results
