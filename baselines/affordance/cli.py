"""The pose module's ``aae`` commands: ``collect``, ``train``, ``release`` and the benches ``affordance``, ``labels``.

    aae collect --task open|close --robot R --episodes N [--workers W] [--seed S] [--shard-size K] --out DIR
        training data for the pose module: random poses on the observed movable part, tried by the full
        robot (mobile_panda_finger) or the bare finger (floating_finger); resumable (see
        baselines.affordance.collect).
    aae train --data DIR [DIR ...] --out DIR [--epochs N] [--points N] [--learning-rate X] [--batch-size N] ...
        train the pose module on collected data (resumes from DIR/last.pt; see baselines.affordance.train).
        The defaults are the paper's recipe; each TrainConfig setting has a flag (aae train --help), and a
        model card lists where its run differed from the recipe.
    aae release --run DIR --name AGENT-TASK [--dir DIR]
        ship a run's best epoch without optimizer state, with a model card built from the run and
        its data (default into baselines/affordance/checkpoints, where the agents look).
    aae bench affordance [--episodes N]
        collection throughput (episodes per hour per core, both robots) beside the paper's, and the
        inference latency of one cloud.
    aae bench labels [--task T] [--robot R] [--episodes N] [--seed S]
        N collection poses each run twice under other controller noise: how often the rewards
        agree, and the ROC-AUC ceiling that sets for any pose module trained on such data.

Parsing imports no simulator and no torch; each command imports what it runs.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from agent_aware_envs.protocols import TASKS
from agent_aware_envs.robots import ROBOT_UIDS
from baselines.affordance.config import BALANCING, VALIDATION_LOSSES, CollectConfig, TrainConfig


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Add ``collect``, ``train`` and ``release`` to the ``aae`` subcommands."""
    defaults = CollectConfig()
    p_collect = commands.add_parser("collect", help="collect pose-module training data (resumable)")
    p_collect.add_argument("--task", required=True, choices=list(TASKS))
    p_collect.add_argument("--robot", default=defaults.robot, choices=list(ROBOT_UIDS))
    p_collect.add_argument("--episodes", type=int, required=True)
    p_collect.add_argument("--workers", type=int, default=1)
    p_collect.add_argument("--seed", type=int, default=defaults.seed)
    p_collect.add_argument("--shard-size", type=int, default=defaults.shard_size)
    p_collect.add_argument("--out", required=True)
    p_collect.set_defaults(func=lambda args: collect(args.task, args.robot, args.episodes, args.workers, args.seed,
                                                     args.shard_size, args.out))
    p_train = commands.add_parser("train", help="train the pose module on collected data (resumable)")
    p_train.add_argument("--data", nargs="+", required=True)
    p_train.add_argument("--out", required=True)
    p_train.add_argument("--epochs", type=int, default=TrainConfig.max_epochs,
                         help="at most this many (early stopping may end sooner)")
    p_train.add_argument("--points", type=int, default=TrainConfig.points)
    choices = dict(balance_by=sorted(BALANCING), validation_loss=sorted(VALIDATION_LOSSES))
    for key, text in RECIPE_FLAGS.items():
        default = TrainConfig.__dataclass_fields__[key].default
        # None: only the flags given are recorded and passed, the rest keep TrainConfig's (the paper's) values
        shown = default if isinstance(default, str) else f"{default:g}"
        p_train.add_argument(_recipe_flag(key), type=type(default), default=None, help=f"{text} (default {shown})",
                             choices=choices.get(key))
    p_train.set_defaults(func=_train_command)
    p_release = commands.add_parser("release", help="ship a training run's best epoch with its model card")
    p_release.add_argument("--run", required=True, help="an aae train --out folder")
    p_release.add_argument("--name", required=True, help="e.g. agent_aware-open (the agents look for AGENT-TASK)")
    p_release.add_argument("--dir", default=None, help="default: baselines/affordance/checkpoints")
    p_release.set_defaults(func=lambda args: release_checkpoint(args.run, args.name, args.dir))


def add_benches(benches: argparse._SubParsersAction) -> None:
    """Add the benches ``affordance`` and ``labels`` to ``aae bench``."""
    p_affordance = benches.add_parser("affordance", help="collection throughput per core and one cloud's inference")
    p_affordance.add_argument("--episodes", type=int, default=6, help="episodes per robot")
    p_affordance.set_defaults(func=lambda args: bench_affordance(args.episodes))
    p_labels = benches.add_parser("labels", help="collection poses run twice: how far their rewards agree")
    p_labels.add_argument("--task", default="close", choices=list(TASKS))
    p_labels.add_argument("--robot", default=CollectConfig.robot, choices=list(ROBOT_UIDS))
    p_labels.add_argument("--episodes", type=int, default=6, help="poses, each run twice")
    p_labels.add_argument("--seed", type=int, default=LABEL_BENCH_SEED)
    p_labels.set_defaults(func=lambda args: bench_labels(args.task, args.robot, args.episodes, args.seed))


def _train_command(args: argparse.Namespace) -> None:
    recipe = {key: getattr(args, key) for key in RECIPE_FLAGS if getattr(args, key) is not None}
    try:
        train_pose_module(args.data, args.out, args.epochs, args.points, recipe)
    except ValueError as error:
        raise SystemExit(f"error: {error}") from error


def collect(task: str, robot: str, episodes: int, workers: int, seed: int, shard_size: int, out: str) -> dict:
    """Collect (or finish collecting) a pose-module dataset; prints progress and a summary."""
    from baselines.affordance.collect import collect as run_collection

    config = CollectConfig(task=task, robot=robot, episodes=episodes, seed=seed, shard_size=shard_size)
    result = run_collection(config, out, workers=workers)
    rate = result["collected"] / result["seconds"] * 3600 if result["collected"] else 0.0
    print(f"{out}: {result['total']}/{episodes} episodes ({result['collected']} collected now, {rate:.0f}/h with "
          f"{workers} worker(s)); successes {result['successes']} = {result['successes'] / max(result['total'], 1):.1%}")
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
}
"""TrainConfig fields with an ``aae train`` flag (``--learning-rate`` and so on); unset ones keep the paper's value."""


def _recipe_flag(key: str) -> str:
    """The ``aae train`` flag of TrainConfig field ``key``."""
    return f"--{key.replace('_', '-')}"


def train_pose_module(data: list[str], out: str, epochs: int, points: int, recipe: dict | None = None) -> dict:
    """Train (or resume training) the pose module; prints one line per epoch.

    ``recipe`` overrides :class:`~baselines.affordance.train.TrainConfig` fields named in :data:`RECIPE_FLAGS`.
    """
    from baselines.affordance.release import record_command
    from baselines.affordance.train import resumable_state, train

    recipe = recipe or {}
    unknown = set(recipe) - set(RECIPE_FLAGS)
    if unknown:
        raise ValueError(f"no training setting {sorted(unknown)}; the settings are {sorted(RECIPE_FLAGS)}")
    config = TrainConfig(max_epochs=epochs, points=points, **recipe)
    resumable_state(out, config)  # a run resumed with other settings fails here, before its command is recorded
    flags = [word for key, value in recipe.items() for word in (_recipe_flag(key), str(value))]
    record_command(out, ["train", "--data", *data, "--out", out, "--epochs", str(epochs), "--points", str(points),
                         *flags])
    result = train(data, out, config)
    print(f"{out}: {result['epochs']} epochs, best validation loss {result['best']:.4f}")
    return result


def release_checkpoint(run: str, name: str, directory: str | None) -> tuple:
    """Ship a training run's best epoch as NAME.pt with its model card NAME.md; prints both paths."""
    from baselines.affordance.release import release

    checkpoint, card = release(run, name, directory)
    print(f"{checkpoint} ({checkpoint.stat().st_size / 1e6:.1f} MB), model card {card}")
    return checkpoint, card


PAPER_COLLECTION_RATE = 12000 / 15.0 / 4
"""Paper: 12 000 episodes in about 15 h on a 4-core laptop CPU (episodes per hour per core)."""


def bench_affordance(episodes: int) -> dict:
    """Collection throughput per core for both robots, and one cloud's inference latency, side by side.

    Each robot's rate is timed after one untimed episode per category (the process's first env builds its files).
    """
    import tempfile

    import gymnasium as gym
    import torch

    from baselines.affordance.collect import collect as run_collection
    from baselines.affordance.inference import AffordanceModel
    from baselines.affordance.network import AffordanceNetwork

    result = {}
    for robot in ROBOT_UIDS:
        # a collection's rate per hour is its steady state: the process's first env (the robot's files, the render
        # device, the kernels' builds) takes seconds once, so one untimed episode per category comes first
        warm_up = CollectConfig(robot=robot, episodes=len(CollectConfig.categories))
        with tempfile.TemporaryDirectory() as scratch:
            run_collection(warm_up, scratch, quiet=True)
        with tempfile.TemporaryDirectory() as scratch:
            done = run_collection(CollectConfig(robot=robot, episodes=episodes, shard_size=episodes), scratch, quiet=True)
        result[robot] = done["collected"] / done["seconds"] * 3600
        print(f"collection, {robot:19s}: {result[robot]:6.0f} episodes/h on one core "
              f"= {result[robot] / PAPER_COLLECTION_RATE:.1f}x the paper's {PAPER_COLLECTION_RATE:.0f}/h per core")
    torch.set_num_threads(1)
    model = AffordanceModel(AffordanceNetwork())
    env = gym.make("AgentAware/OpenOven-v0", obs_mode="pointcloud")
    obs, _ = env.reset(seed=0)
    cloud = {key: obs[key][0].numpy() for key in ("xyz", "normal", "movable_mask")}
    model.best_poses(cloud, 0.5)
    start = time.perf_counter()
    for _ in range(3):
        model.best_poses(cloud, 0.5)
    result["inference_ms"] = (time.perf_counter() - start) / 3 * 1e3
    print(f"inference, one cloud ({model.points} points, {model.orientations} orientations), one core: "
          f"{result['inference_ms']:.0f} ms")
    return result


LABEL_BENCH_SEED = 2_000_000
"""First env seed of ``aae bench labels``: clear of the collections (from 0) and the evaluations (from 1 000 000)."""


REPEAT_SEED_OFFSET = 7919
"""What ``aae bench labels`` adds to each episode's controller seed for its second run."""


def bench_labels(task: str, robot: str, episodes: int, seed: int) -> dict:
    """Collection episodes ``seed``, ``seed + 1``, ... run twice each, the second under other controller noise.

    Both runs share object, start and pose. The result says how far a pose's reward is the pose's, and the ROC-AUC
    ceiling that sets (:func:`~baselines.affordance.metrics.label_repeatability`), and where the runs part: how often
    the reach flag differs (``reach_split``), the share of poses reached in both (``reached_both``) and how often
    their rewards differ (``split_reached_both``).
    """
    from baselines.affordance.collect import run_collection_episode
    from baselines.affordance.metrics import label_repeatability

    config = CollectConfig(task=task, robot=robot, episodes=episodes, seed=seed)
    envs: dict = {}
    records = [[run_collection_episode(config, i, envs, offset) for offset in (0, REPEAT_SEED_OFFSET)]
               for i in range(episodes)]
    for env in envs.values():
        env.close()
    rewards = np.array([[int(r["reward"]) for r in pair] for pair in records])
    reached = np.array([[bool(r["reached"]) for r in pair] for pair in records])
    result = label_repeatability(rewards)
    # where the noise enters: the reach (the full robot reaching the pose within its time) or the interaction
    both = reached.all(axis=1)
    result.update(reach_split=float((reached[:, 0] != reached[:, 1]).mean()), reached_both=float(both.mean()),
                  split_reached_both=float((rewards[both, 0] != rewards[both, 1]).mean()) if both.any() else math.nan)
    print(f"labels, {task}, {robot}: {episodes} poses run twice (env seeds {seed}..{seed + episodes - 1}, "
          f"controller seeds +0 and +{REPEAT_SEED_OFFSET})")
    print(f"  successes {result['rate']:.1%}; the two runs disagree on {result['split']:.1%} of the poses; "
          f"run 1's reward as a score for run 2's: ROC-AUC {result['run_as_score_auc']:.3f}")
    print(f"  ceiling on any predictor's ROC-AUC against one run: {result['ceiling_auc']:.3f} "
          f"(bootstrap 5-95%: {result['ceiling_low']:.3f} to {result['ceiling_high']:.3f})")
    print(f"  the reach flag differs on {result['reach_split']:.1%} of the poses; of the {both.sum()} reached in both "
          f"runs, the rewards differ on {result['split_reached_both']:.1%}")
    return result
