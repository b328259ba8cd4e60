"""The ``aae`` command line.

    aae demo [--seed N] [--output DIR] [--video FILE.mp4] [--agent NAME] [--max-time S]
        the main job: a closed-loop agent with the MPPI controller fully opens, then closes,
        a procedural oven; prints per-phase time, interactions, motions and success, and
        writes a PNG plot of object angle, target and cost over time. On each task the agent is
        agent_aware when its shipped checkpoint for the task is present (with a PNG of its
        actionability map over the first cloud), else the oracle (with a PNG of the cloud
        coloured by closeness to its chosen point); --video records both episodes (10 fps).
    aae run --agent NAME --env ID [--episodes N] [--seed S] [--protocol P] [--fixed-pose] [--output FILE]
        run a registered agent for N episodes (seeds S, S+1, ...): one line per episode
        and a summary; --output appends one JSON line per episode.
    aae tasks [--seconds S] [--seed N] [--protocol P]
        build every task, roll each for a few simulated seconds, print a table.
    aae assets export --category C [--n N] [--seed S] --out DIR
        write N procedural objects of category C (seeds S, S+1, ...) as PartNet-Mobility model
        directories DIR/<category>_<seed> (load them with asset_source="partnet").
    aae assets list
        the model directories found under $AAE_ASSET_DIR and $MS_ASSET_DIR, and their categories.
    aae collect --task open|close --robot R --episodes N [--workers W] [--seed S] [--shard-size K] --out DIR
        training data for the pose module: random poses on the observed movable part, tried by the full
        robot (mobile_panda_finger) or the bare finger (floating_finger); resumable (see baselines.collect).
    aae train --data DIR [DIR ...] --out DIR [--epochs N] [--points N] [--learning-rate X] [--batch-size N] ...
        train the pose module on collected data (resumes from DIR/last.pt; see baselines.affordance.train).
        The defaults are the paper's recipe; each TrainConfig setting has a flag (aae train --help), and a
        model card lists where its run differed from the recipe.
    aae release --run DIR --name AGENT-TASK [--dir DIR]
        ship a run's best epoch without optimizer state, with a model card built from the run and
        its data (default into baselines/affordance/checkpoints, where the agents look).
    aae leaderboard run --agent NAME --suite NAME [--limit N] [--workers N] [--backend local|ray] [--out DIR]
        run an agent on a frozen suite (leaderboard/suites): one JSON line per finished episode in
        DIR/SUITE/AGENT.jsonl (default DIR results/leaderboard); rerun to resume.
    aae leaderboard table --suite NAME [--results DIR ...]
        the paper's table for the suite: measured rates with 95% Wilson intervals, the paper's beside.
    aae leaderboard html --out DIR [--results DIR ...]
        a static page of every table with bar plots.
    aae leaderboard validate FILE
        check a result file: suite hash, episode set, no duplicates or missing episodes.
    aae leaderboard readme
        regenerate README.md's leaderboard tables from the committed results (leaderboard/results).
    aae bench affordance [--episodes N]
        collection throughput (episodes per hour per core, both robots) beside the paper's, and the
        inference latency of one cloud.
    aae bench labels [--task T] [--robot R] [--episodes N] [--seed S]
        N collection poses each run twice under other controller noise: how often the rewards
        agree, and the ROC-AUC ceiling that sets for any pose module trained on such data.
    aae bench env [--steps N] [--env ID]
        raw SAPIEN scene.step() rate beside env.step() rate for the same scene.
    aae bench joints
        the object-joint calibration: speed of a door / drawer under constant pushes.
    aae bench perception [--env ID] [--steps N]
        the cost of one point-cloud observation (per available backend) beside one env.step
        in state mode.
    aae bench controller [--seed N] [--seconds S] [--window W] [--samples K ...]
        MPPI iterations/s of the kinematic and physx rollout models at K = 12 and K = 256 (or the Ks given)
        (one core; at the start pose and with the finger at the handle; each rate counted over
        W wall seconds, default 1), and the real-time
        factor (simulated / wall time) of one full-open oven episode of the closed-loop
        oracle (seed N, default 1; capped at S simulated seconds).
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np

import agent_aware_envs
from agent_aware_envs.objects.calibration import LEVER_ARM_M, calibration_table
from agent_aware_envs.protocols import PROTOCOLS


def _table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths])] + [line(r) for r in rows])


def _joint_text(value: float, joint_type: str) -> str:
    return f"{math.degrees(value):.1f}deg" if joint_type == "revolute" else f"{value * 100:.1f}cm"


def tasks(seconds: float, seed: int, protocol: str) -> list[dict]:
    """Roll every task for ``seconds`` of simulated time with the zero (hold) command."""
    results = []
    rows = []
    for index, env_id in enumerate(agent_aware_envs.ENV_IDS):
        env = gym.make(env_id, protocol=protocol)
        base = env.unwrapped
        env.reset(seed=seed + index)  # one seed per row, so the table shows different variants
        spec = base.object_spec
        steps = int(round(seconds * base.control_freq))
        action = np.zeros(base.single_action_space.shape, dtype=np.float32)
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, info = env.step(action)
        wall = time.perf_counter() - start
        sim_rate = steps * base.sim_freq / base.control_freq / wall
        joint = spec.joint
        result = dict(
            env_id=env_id, size=spec.size.tolist(), joint_type=joint.type, range=joint.range,
            start=float(info["start_qpos"][0]), target=float(info["target_qpos"][0]),
            final=float(info["object_qpos"][0]), success=bool(info["success"][0]),
            physics_ok=bool(info["physics_ok"][0]), sim_steps_per_s=sim_rate,
        )
        results.append(result)
        rows.append([
            env_id, "x".join(f"{s:.2f}" for s in spec.size), f"{joint.type} {_joint_text(joint.range, joint.type)}",
            f"{_joint_text(result['start'], joint.type)} -> {_joint_text(result['target'], joint.type)}",
            _joint_text(result["final"], joint.type), str(result["success"]), str(result["physics_ok"]),
            f"{sim_rate:,.0f}",
        ])
        env.close()
    header = ["id", "size dxwxh (m)", "joint, range", "start -> target", "after", "success", "physics_ok",
              "sim steps/s"]
    print(f"protocol={protocol}, seeds {seed}..{seed + len(rows) - 1}: {seconds:.1f} s simulated per task, "
          "zero velocity command (the robot holds still)\n")
    print(_table(rows, header))
    return results


def _episode_line(result) -> str:
    def text(value):
        return _joint_text(value, result.joint_type)

    return (f"{result.env_id} seed {result.seed}: success={result.success} "
            f"start {text(result.start)} -> target {text(result.target)}, final {text(result.final)}; "
            f"interactions {result.interactions}, motions {result.motions}, reached {sum(result.reached)}/{len(result.reached)}; "
            f"{result.time_s:.1f} s simulated in {result.wall_s:.1f} s ({result.reason})")


def _make_policy(agent: str, env, seed: int, closed_loop: bool = True):
    import baselines
    from policies.policy import MPPIPolicy

    return MPPIPolicy(baselines.make_agent(agent, env), env, closed_loop=closed_loop, seed=seed)


def run(agent: str, env_id: str, episodes: int, seed: int, protocol: str, fixed_pose: bool = False,
        output: str | None = None) -> list:
    """Run ``agent`` with the MPPI controller for ``episodes`` episodes; print each and a summary."""
    import json

    import torch

    from policies.episode import run_episode

    torch.set_num_threads(1)
    env = gym.make(env_id, protocol=protocol)
    results = []
    for index in range(episodes):
        policy = _make_policy(agent, env, seed + index, closed_loop=not fixed_pose)
        result = run_episode(env, policy, seed + index, agent)
        results.append(result)
        print(_episode_line(result), flush=True)
        if output:
            with open(output, "a") as handle:
                handle.write(json.dumps(result.summary()) + "\n")
    env.close()
    successes = sum(r.success for r in results)
    proposals = sum(len(r.reached) for r in results)
    reached = sum(sum(r.reached) for r in results)
    print(f"\n{agent} on {env_id} ({protocol}, {'fixed pose' if fixed_pose else 'closed loop'}), seeds {seed}..{seed + episodes - 1}: "
          f"success {successes}/{episodes} = {successes / episodes:.1%}, reach rate {reached}/{proposals} = "
          f"{reached / max(proposals, 1):.1%}, mean interactions {np.mean([r.interactions for r in results]):.2f}, "
          f"mean motions {np.mean([r.motions for r in results]):.2f}, mean time {np.mean([r.time_s for r in results]):.1f} s")
    return results


DEMO_VIDEO_FPS = 10


def default_demo_agent(task: str) -> tuple[str, dict]:
    """The demo's agent for ``task`` ("open" or "close") and its :func:`baselines.make_agent` options: the
    agent-aware one where its checkpoint for the task is shipped (given as ``checkpoint=`` until the whole pair
    is), else the oracle."""
    from baselines.affordance.release import TASKS, shipped_checkpoint

    path = shipped_checkpoint("agent_aware", task)
    if path is None:
        return "oracle", {}
    pair = all(shipped_checkpoint("agent_aware", other) for other in TASKS)
    return "agent_aware", {} if pair else {"checkpoint": str(path)}


def demo(seed: int, output: str, video: str | None = None, agent: str | None = None,
         max_time_s: float | None = None) -> list:
    """The closed-loop ``agent`` (default: :func:`default_demo_agent` for each task) fully opens, then closes,
    the procedural oven of ``seed``; prints and plots it (and records it to the MP4 file ``video``). An agent
    with a pose module (agent_aware, ee_aware) also has the actionability map of its first cloud drawn."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    import baselines
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    torch.set_num_threads(1)
    os.makedirs(output, exist_ok=True)
    writer = None
    if video is not None:
        import imageio.v2 as imageio

        os.makedirs(os.path.dirname(os.path.abspath(video)), exist_ok=True)
        writer = imageio.get_writer(video, fps=DEMO_VIDEO_FPS, codec="libx264")
    results = []
    for env_id, task_name in (("AgentAware/OpenOven-v0", "open"), ("AgentAware/CloseOven-v0", "close")):
        agent_name, options = default_demo_agent(task_name) if agent is None else (agent, {})
        print(f"{env_id}: agent {agent_name} (closed loop)")
        env = gym.make(env_id, protocol="full", render_mode=None if writer is None else "rgb_array")
        base = env.unwrapped
        _, info = env.reset(seed=seed)  # the start the episode below resets to: the cloud the robot sees first
        cloud = base.sensor.observe(np.random.default_rng(seed))

        def record(env=env, base=base):
            if writer is not None and int(base.elapsed_steps[0]) % (base.control_freq // DEMO_VIDEO_FPS) == 0:
                writer.append_data(env.render()[0].cpu().numpy())

        proposer = baselines.make_agent(agent_name, env, **options)
        if hasattr(proposer, "model_for"):
            task = float((info["target_qpos"][0] - info["object_qpos"][0]) / base.object_spec.joint.range)
            print(f"  actionability of the first cloud: {_plot_actionability(cloud, proposer.model_for(task), task, output, env_id, seed)}")
        policy = MPPIPolicy(proposer, env, closed_loop=True, seed=seed)
        result = run_episode(env, policy, seed, agent_name, max_time_s=max_time_s, on_step=record)
        results.append(result)
        env.close()
        print(_episode_line(result), flush=True)
        phases: dict[str, float] = {}
        for step in result.history:
            phases[step["phase"]] = phases.get(step["phase"], 0.0) + 1.0 / env.unwrapped.control_freq
        print("  time per phase: " + ", ".join(f"{name} {seconds:.1f} s" for name, seconds in phases.items()))
        if policy.tried and agent_name == "oracle":
            print(f"  observed cloud, oracle's first pose: {_plot_cloud(cloud, policy.tried[0].point, output, env_id, seed)}")
    if writer is not None:
        writer.close()
        print(f"  video: {video}")
    os.makedirs(output, exist_ok=True)
    path = os.path.join(output, f"demo_oven_seed{seed}.png")
    figure, (angle_axis, cost_axis) = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
    offset = 0.0
    for result in results:
        times = [offset + step["time"] for step in result.history]
        angle_axis.plot(times, [math.degrees(step["object_q"]) for step in result.history],
                        label=f"{result.env_id.split('/')[1]} angle")
        angle_axis.hlines(math.degrees(result.target), offset, times[-1], linestyles="dashed", colors="gray")
        cost_axis.semilogy(times, [step["cost"] for step in result.history], label=result.env_id.split("/")[1])
        offset = times[-1]
    angle_axis.set_ylabel("door angle (deg); dashed: target")
    cost_axis.set_ylabel("best rollout cost")
    cost_axis.set_xlabel("simulated time (s)")
    angle_axis.legend()
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
    print(f"\nopen: {'success' if results[0].success else 'failure'}, close: {'success' if results[1].success else 'failure'}; "
          f"plot: {path}")
    return results


def assets_export(category: str, n: int, seed: int, out: str) -> list:
    """Export ``n`` procedural objects of ``category`` in the PartNet-Mobility layout; prints one line each."""
    from agent_aware_envs.objects.partnet import export_object
    from agent_aware_envs.objects.procedural import sample_object

    paths = []
    for s in range(seed, seed + n):
        spec = sample_object(category, np.random.default_rng(s))
        paths.append(export_object(spec, out, f"{category}_{s}"))
        size = " x ".join(f"{v:.2f}" for v in spec.size)
        print(f"{paths[-1]}  {spec.joint.type} joint, {size} m, "
              f"{len(spec.base_parts) + len(spec.movable_parts) + len(spec.handle_parts)} meshes")
    return paths


def assets_list() -> list:
    """Print the model directories found where the suite looks, and their categories."""
    from agent_aware_envs.objects.partnet import asset_roots, list_models

    print("looking in: " + ", ".join(str(root) + ("" if root.is_dir() else " (absent)") for root in asset_roots()))
    models = list_models()
    print(_table([[asset_id, category, str(path)] for asset_id, category, path in models], ["asset id", "category", "directory"])
          if models else "no model directories found")
    return models


def collect(task: str, robot: str, episodes: int, workers: int, seed: int, shard_size: int, out: str) -> dict:
    """Collect (or finish collecting) a pose-module dataset; prints progress and a summary."""
    from baselines.collect import CollectConfig
    from baselines.collect import collect as run_collection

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
    from baselines.affordance.train import TrainConfig, resumable_state, train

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


def leaderboard(args) -> None:
    """The ``aae leaderboard`` subcommands (see the module docstring)."""
    from pathlib import Path

    from leaderboard import tables
    from leaderboard.results import validate
    from leaderboard.runner import read_result_file, run_suite

    folders = None if getattr(args, "results", None) is None else [(Path(r).name, Path(r)) for r in args.results]
    if args.board_command == "run":
        path = run_suite(args.agent, args.suite, args.limit, args.workers, args.backend, args.out)
        _, episodes = read_result_file(path)
        successes = sum(bool(e["success"]) for e in episodes)
        errors = sum(e.get("error") is not None for e in episodes)
        print(f"{path}: {len(episodes)} episodes, {successes} successes, {errors} errors")
    elif args.board_command == "table":
        try:
            print(tables.suite_table(args.suite, folders).text())
        except ValueError as error:
            raise SystemExit(f"error: {error}") from error
    elif args.board_command == "html":
        print(tables.write_html(args.out, folders))
    elif args.board_command == "validate":
        try:
            header, episodes = validate(args.file)
        except ValueError as error:
            raise SystemExit(f"invalid: {error}") from error
        limit = f"first {header['limit']} episodes" if header["limit"] else "all episodes"
        print(f"{args.file}: valid ({header['agent']} {header['agent_version']} on {header['suite']}, {limit}: "
              f"{len(episodes)})")
    else:
        changed = tables.update_readme(Path(__file__).resolve().parent.parent / "README.md")
        print("README.md " + ("updated" if changed else "already up to date"))


def release_checkpoint(run: str, name: str, directory: str | None) -> tuple:
    """Ship a training run's best epoch as NAME.pt with its model card NAME.md; prints both paths."""
    from baselines.affordance.release import release

    checkpoint, card = release(run, name, directory)
    print(f"{checkpoint} ({checkpoint.stat().st_size / 1e6:.1f} MB), model card {card}")
    return checkpoint, card


PAPER_COLLECTION_RATE = 12000 / 15.0 / 4
"""Paper: 12 000 episodes in about 15 h on a 4-core laptop CPU (episodes per hour per core)."""


def bench_affordance(episodes: int) -> dict:
    """Collection throughput per core for both robots, and one cloud's inference latency, side by side."""
    import tempfile

    import torch

    from baselines.affordance.inference import AffordanceModel
    from baselines.affordance.network import AffordanceNetwork
    from baselines.collect import CollectConfig
    from baselines.collect import collect as run_collection

    result = {}
    for robot in ("mobile_panda_finger", "floating_finger"):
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
    model.propose(cloud, 0.5)
    start = time.perf_counter()
    for _ in range(3):
        model.propose(cloud, 0.5)
    result["inference_ms"] = (time.perf_counter() - start) / 3 * 1e3
    print(f"inference, one cloud ({model.points} points, {model.orientations} orientations), one core: "
          f"{result['inference_ms']:.0f} ms")
    return result


LABEL_BENCH_SEED = 2_000_000
"""First env seed of ``aae bench labels``: clear of the collections (from 0) and the evaluations (from 1 000 000)."""
REPEAT_SEED_OFFSET = 7919
"""What ``aae bench labels`` adds to each episode's controller seed for its second run."""


def bench_labels(task: str, robot: str, episodes: int, seed: int) -> dict:
    """Collection episodes ``seed``, ``seed + 1``, ... run twice each, the second under other controller noise
    (same object, start and pose): how far a pose's reward is the pose's, and the ROC-AUC ceiling that sets
    (:func:`baselines.collect.label_repeatability`), and where the runs part: how often the reach flag differs
    (``reach_split``), the share of poses reached in both (``reached_both``) and how often their rewards differ
    (``split_reached_both``)."""
    from baselines.collect import CollectConfig, label_repeatability, run_collection_episode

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


def _plot_cloud(cloud: dict, point: np.ndarray, output: str, env_id: str, seed: int) -> str:
    """PNG of the object's points of ``cloud``: the movable part coloured by closeness to ``point`` (the
    oracle's chosen tip position; an agent with an affordance model would plot its actionability)."""
    import os

    from agent_aware_envs.sensors import SEGMENTATION_IDS
    from agent_aware_envs.sensors.plots import plot_point_scores

    movable = cloud["movable_mask"]
    base_points = cloud["xyz"][cloud["segmentation"] == SEGMENTATION_IDS["object_base"]]
    closeness = np.exp(-np.linalg.norm(cloud["xyz"][movable] - point, axis=1) / 0.1)
    name = env_id.split("/")[1].split("-")[0]
    return plot_point_scores(cloud["xyz"][movable], closeness, os.path.join(output, f"cloud_{name}_seed{seed}.png"),
                             title=f"{name} seed {seed}: observed cloud (base grey), oracle's point (x)",
                             marker=point, context=base_points, score_label="closeness to the oracle's point")


def _plot_actionability(cloud: dict, model, task: float, output: str, env_id: str, seed: int) -> str:
    """PNG of the pose module's actionability over the movable points of ``cloud`` (the points it fed the
    encoder), the most actionable one crossed; the object's base in grey. The colours span this cloud's scores,
    not 0 to 1: a network's actionability varies little across one object, and a fixed scale hid it."""
    import os

    from agent_aware_envs.sensors import SEGMENTATION_IDS
    from agent_aware_envs.sensors.plots import plot_point_scores

    index, scores, _ = model.score(cloud, task, np.random.default_rng(seed))
    base_points = cloud["xyz"][cloud["segmentation"] == SEGMENTATION_IDS["object_base"]]
    name = env_id.split("/")[1].split("-")[0]
    return plot_point_scores(cloud["xyz"][index], scores, os.path.join(output, f"actionability_{name}_seed{seed}.png"),
                             title=f"{name}: actionability (task {task:+.2f} of the joint range)",
                             marker=cloud["xyz"][index[np.argmax(scores)]], context=base_points,
                             score_label="actionability (this cloud's lowest to highest)", score_range=None)


def bench_perception(env_id: str, steps: int, seed: int) -> dict:
    """Time one point-cloud observation with each camera backend (SAPIEN camera where a render device exists,
    ray cast) beside one env.step in state mode, side by side on the same scene."""
    from agent_aware_envs.tasks.articulated import render_device_available

    backends = ["sapien", "raycast"] if render_device_available() else ["raycast"]
    env = gym.make(env_id)
    base = env.unwrapped
    env.reset(seed=seed)
    sensors = {backend: base.make_sensor(backend) for backend in backends}  # both over the same scene
    for sensor in sensors.values():
        sensor.observe(np.random.default_rng(seed))  # the first capture builds meshes or compiles shaders
    action = np.zeros(base.single_action_space.shape, dtype=np.float32)
    rng = np.random.default_rng(seed)
    step_s, observe_s = 0.0, dict.fromkeys(backends, 0.0)
    for _ in range(steps):
        start = time.perf_counter()
        env.step(action)
        step_s += time.perf_counter() - start
        for backend, sensor in sensors.items():
            start = time.perf_counter()
            cloud = sensor.observe(rng)
            observe_s[backend] += time.perf_counter() - start
    env.close()
    config = base.camera_config
    result = dict(step_ms=1e3 * step_s / steps)
    for backend in backends:
        result[f"{backend}_ms"] = 1e3 * observe_s[backend] / steps
        result[f"{backend}_steps"] = observe_s[backend] / step_s
    print(f"{env_id}, {steps} steps; camera {config.width} x {config.height} px, {config.num_points} points "
          f"({int(cloud['movable_mask'].sum())} on the movable part in the last)")
    print(f"  env.step, state mode:                   {result['step_ms']:7.2f} ms")
    for backend, label in (("sapien", "SAPIEN camera"), ("raycast", "ray cast")):
        if backend in backends:
            print(f"  point-cloud observation, {label + ':':15} {result[f'{backend}_ms']:7.2f} ms  "
                  f"= {result[f'{backend}_steps']:.1f} env.steps")
        else:
            print(f"  point-cloud observation, {label + ':':15} no render device here")
    return result


def bench_env(env_id: str, steps: int, seed: int) -> dict:
    """Time raw ``sapien.Scene.step()`` and ``env.step()`` on the same scene, side by side."""
    env = gym.make(env_id)
    base = env.unwrapped
    env.reset(seed=seed)
    action = np.zeros(base.single_action_space.shape, dtype=np.float32)
    sapien_scene = base.scene.sub_scenes[0]
    substeps = base.sim_freq // base.control_freq
    for _ in range(20):
        env.step(action)
    # replay the controller's last joint torques so the robot stays awake and held, as under env.step
    roots = [link for link in sapien_scene.physx_system.get_articulation_link_components() if link.is_root]
    articulations = [(link.articulation, link.articulation.qf.copy()) for link in roots]
    start = time.perf_counter()
    for _ in range(steps * substeps):
        for art, qf in articulations:
            art.set_qf(qf)
        sapien_scene.step()
    raw = steps * substeps / (time.perf_counter() - start)
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    stepped = steps / (time.perf_counter() - start)
    env.close()
    result = dict(scene_steps_per_s=raw, env_steps_per_s=stepped, substeps=substeps,
                  env_sim_steps_per_s=stepped * substeps, ratio=raw / (stepped * substeps))
    print(f"{env_id}, {steps} env steps ({substeps} physics sub-steps of {1e3 / base.sim_freq:.1f} ms each)")
    print(f"  raw sapien scene.step():  {raw:10,.0f} steps/s")
    print(f"  env.step():               {stepped:10,.0f} steps/s  = {stepped * substeps:,.0f} physics steps/s")
    print(f"  real-time factor env.step: {stepped / base.control_freq:8.1f}x")
    print(f"  ratio raw / env physics-step rate: {result['ratio']:.2f} "
          "(cost of one env sub-step, controller + observation included, in raw scene steps)")
    return result


JOINT_CASES = [
    # (env id, seed, applied torque N m or force N, seconds); seed 0 is a table door, seed 3 a drawer
    *[("AgentAware/OpenTable-v0", 0, torque, 0.6) for torque in (0.5, 1.5, 2.0, 3.0, 5.0)],
    *[("AgentAware/OpenTable-v0", 3, force, 1.2) for force in (1.5, 3.5, 4.5, 5.0)],
]


def bench_joints() -> list[dict]:
    """Measure and print the joint calibration table (README.md reproduces it)."""
    rows = calibration_table(JOINT_CASES)
    table = []
    for row in rows:
        revolute = row["seed"] == 0
        unit, speed_unit = ("N m", "deg/s") if revolute else ("N", "cm/s")
        speed = math.degrees(row["speed"]) if revolute else row["speed"] * 100
        finger = f"{row['applied'] / LEVER_ARM_M:.1f} N at {LEVER_ARM_M} m" if revolute else f"{row['applied']:.1f} N"
        table.append([("door" if revolute else "drawer"), f"{row['applied']:.1f} {unit}", finger,
                      f"{speed:.1f} {speed_unit}"])
    print(_table(table, ["part", "applied", "finger force", "speed after push"]))
    return rows


def bench_controller(seconds: float | None, seed: int, window_s: float = 1.0, sample_counts=(12, 256)) -> dict:
    """MPPI iteration rates (both rollout models at each of ``sample_counts``, reaching and interacting; each
    counted over ``window_s`` wall seconds), one core, and the real-time factor of one full-open episode of the oracle (capped at ``seconds``
    of simulated time if given)."""
    import torch

    import baselines
    from policies.costs import INTERACTING, REACHING, Reference
    from policies.dynamics import State
    from policies.episode import run_episode
    from policies.ik_prior import ResolvedRatePrior
    from policies.mppi import MPPI, MPPIConfig
    from policies.policy import DYNAMICS, MPPIPolicy, make_dynamics

    torch.set_num_threads(1)
    env = gym.make("AgentAware/OpenOven-v0", protocol="full")
    obs, info = env.reset(seed=seed)
    policy = MPPIPolicy(baselines.make_agent("oracle", env), env, seed=seed)
    policy.reset(obs, info)
    obs, *_ = env.step(policy.act(obs))  # the first step asks the oracle for its pose
    start_state = policy.observed_state(obs)
    pose = torch.tensor(policy.pose.matrix, dtype=torch.float32)
    reference = Reference(float(policy.scheduler.target), pose)
    # the second state: the finger at the oracle's pose (the IK law run on the model), where contacts cost most
    at_handle = ResolvedRatePrior(policy.robot).solve(start_state.q, pose[None], duration_s=8.0)[0, -1]
    states = {"start pose": start_state, "at the handle": State(at_handle, start_state.object_q)}
    step_s = MPPIConfig().step_s
    model = env.unwrapped.object_model
    rates = {}
    for name in DYNAMICS:
        for samples in sample_counts:
            dynamics = make_dynamics(name, policy.robot, model, samples)
            mppi = MPPI(MPPIConfig(num_samples=samples), policy.robot.velocity_lower, policy.robot.velocity_upper)
            for where, state in states.items():
                for mode in (REACHING, INTERACTING):

                    def rollout_cost(u, mode=mode, dynamics=dynamics, state=state):
                        return policy.costs[mode](dynamics.rollout(state, u, step_s, mode == INTERACTING), reference)

                    mppi.optimize(rollout_cost)
                    start, count = time.perf_counter(), 0
                    while time.perf_counter() - start < window_s:
                        mppi.optimize(rollout_cost)
                        count += 1
                    rates[(name, samples, where, mode)] = count / (time.perf_counter() - start)
            print(f"{name:9s} rollout model, K = {samples:3d}, one core, 1 s horizon at 0.015 s (67 steps), it/s "
                  "reaching / interacting: " + ", ".join(
                      f"{where} {rates[(name, samples, where, REACHING)]:6.1f} / {rates[(name, samples, where, INTERACTING)]:6.1f}"
                      for where in states) + "   (paper's loop: 66.7 Hz)", flush=True)
    result = run_episode(env, policy, seed, "oracle", max_time_s=seconds)
    factor = result.time_s / result.wall_s
    print(f"one full-open episode, oracle MPPI policy (kinematic, K = 12), OpenOven seed {seed}: success={result.success}, "
          f"{result.time_s:.1f} s simulated in {result.wall_s:.1f} s = real-time factor {factor:.2f}")
    env.close()
    return dict(rates=rates, real_time_factor=factor)


def main(argv: list[str] | None = None) -> None:
    from baselines.affordance.dataset import BALANCING
    from baselines.affordance.train import VALIDATION_LOSSES, TrainConfig

    parser = argparse.ArgumentParser(prog="aae", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    p_demo = commands.add_parser("demo", help="an agent opens, then closes, an oven (the main job)")
    p_demo.add_argument("--seed", type=int, default=1)
    p_demo.add_argument("--output", default="results/demo")
    p_demo.add_argument("--video", default=None, help="record both episodes to this MP4 file")
    p_demo.add_argument("--agent", default=None,
                        help="default, per task: agent_aware when its shipped checkpoint is present, else oracle")
    p_demo.add_argument("--max-time", type=float, default=None, help="end each episode after this many simulated seconds")
    p_run = commands.add_parser("run", help="run an agent with the MPPI controller for some episodes")
    p_run.add_argument("--agent", required=True)
    p_run.add_argument("--env", required=True, choices=list(agent_aware_envs.ENV_IDS))
    p_run.add_argument("--episodes", type=int, default=1)
    p_run.add_argument("--seed", type=int, default=0)
    p_run.add_argument("--protocol", choices=list(PROTOCOLS), default="sample")
    p_run.add_argument("--fixed-pose", action="store_true", help="never re-query the agent (open loop)")
    p_run.add_argument("--output", default=None, help="append one JSON line per episode to this file")
    p_tasks = commands.add_parser("tasks", help="build and roll every task, print a table")
    p_tasks.add_argument("--seconds", type=float, default=3.0)
    p_tasks.add_argument("--seed", type=int, default=0)
    p_tasks.add_argument("--protocol", choices=list(PROTOCOLS), default="sample")
    p_assets = commands.add_parser("assets", help="objects as PartNet-Mobility model directories")
    assets = p_assets.add_subparsers(dest="assets_command", required=True)
    p_export = assets.add_parser("export", help="write procedural objects in the PartNet-Mobility layout")
    p_export.add_argument("--category", required=True, choices=list(agent_aware_envs.CATEGORIES))
    p_export.add_argument("--n", type=int, default=5)
    p_export.add_argument("--seed", type=int, default=0)
    p_export.add_argument("--out", required=True)
    assets.add_parser("list", help="the model directories found, and their categories")
    p_collect = commands.add_parser("collect", help="collect pose-module training data (resumable)")
    p_collect.add_argument("--task", required=True, choices=["open", "close"])
    p_collect.add_argument("--robot", default="mobile_panda_finger", choices=["mobile_panda_finger", "floating_finger"])
    p_collect.add_argument("--episodes", type=int, required=True)
    p_collect.add_argument("--workers", type=int, default=1)
    p_collect.add_argument("--seed", type=int, default=0)
    p_collect.add_argument("--shard-size", type=int, default=50)
    p_collect.add_argument("--out", required=True)
    p_train = commands.add_parser("train", help="train the pose module on collected data (resumable)")
    p_train.add_argument("--data", nargs="+", required=True)
    p_train.add_argument("--out", required=True)
    p_train.add_argument("--epochs", type=int, default=200, help="at most this many (early stopping may end sooner)")
    p_train.add_argument("--points", type=int, default=4096)
    choices = dict(balance_by=sorted(BALANCING), validation_loss=sorted(VALIDATION_LOSSES))
    for key, text in RECIPE_FLAGS.items():
        default = TrainConfig.__dataclass_fields__[key].default
        # None: only the flags given are recorded and passed, the rest keep TrainConfig's (the paper's) values
        shown = default if isinstance(default, str) else f"{default:g}"
        p_train.add_argument(_recipe_flag(key), type=type(default), default=None, help=f"{text} (default {shown})",
                             choices=choices.get(key))
    p_release = commands.add_parser("release", help="ship a training run's best epoch with its model card")
    p_release.add_argument("--run", required=True, help="an aae train --out folder")
    p_release.add_argument("--name", required=True, help="e.g. agent_aware-open (the agents look for AGENT-TASK)")
    p_release.add_argument("--dir", default=None, help="default: baselines/affordance/checkpoints")
    p_board = commands.add_parser("leaderboard", help="run agents on frozen suites; tables, pages, validation")
    board = p_board.add_subparsers(dest="board_command", required=True)
    p_board_run = board.add_parser("run", help="run an agent on a suite (resumes; one JSON line per episode)")
    p_board_run.add_argument("--agent", required=True)
    p_board_run.add_argument("--suite", required=True)
    p_board_run.add_argument("--limit", type=int, default=None, help="only the suite's first N episodes")
    p_board_run.add_argument("--workers", type=int, default=1)
    p_board_run.add_argument("--backend", default="local", choices=["local", "ray"])
    p_board_run.add_argument("--out", default="results/leaderboard")
    p_board_table = board.add_parser("table", help="a suite's table: measured numbers beside the paper's")
    p_board_table.add_argument("--suite", required=True)
    p_board_table.add_argument("--results", nargs="+", default=None,
                               help="result folders (default: leaderboard/results and results/leaderboard)")
    p_board_html = board.add_parser("html", help="a static page with every table and bar plots")
    p_board_html.add_argument("--out", required=True)
    p_board_html.add_argument("--results", nargs="+", default=None)
    p_board_check = board.add_parser("validate", help="check a result file against its suite")
    p_board_check.add_argument("file")
    board.add_parser("readme", help="regenerate README.md's leaderboard tables from leaderboard/results")
    p_bench = commands.add_parser("bench", help="benchmarks")
    p_bench.add_argument("target", choices=["env", "joints", "controller", "perception", "affordance", "labels"])
    p_bench.add_argument("--episodes", type=int, default=6,
                         help="affordance bench: episodes per robot; labels bench: poses (each run twice)")
    p_bench.add_argument("--task", default="close", choices=["open", "close"], help="labels bench: the task")
    p_bench.add_argument("--robot", default="mobile_panda_finger", choices=["mobile_panda_finger", "floating_finger"],
                         help="labels bench: the robot")
    p_bench.add_argument("--env", default="AgentAware/OpenOven-v0", choices=list(agent_aware_envs.ENV_IDS))
    p_bench.add_argument("--steps", type=int, default=None, help="default: 500 (env bench), 100 (perception)")
    p_bench.add_argument("--seed", type=int, default=None,
                         help="default: 0 (env bench), 1 (controller: the demo oven), 2000000 (labels)")
    p_bench.add_argument("--seconds", type=float, default=None,
                         help="controller bench: cap on the episode's simulated seconds (default: the whole episode)")
    p_bench.add_argument("--samples", type=int, nargs="+", default=[12, 256],
                         help="controller bench: the sample counts K whose iteration rates are measured")
    p_bench.add_argument("--window", type=float, default=1.0,
                         help="controller bench: wall seconds over which each iteration rate is counted")
    args = parser.parse_args(argv)
    if args.command == "demo":
        demo(args.seed, args.output, args.video, args.agent, args.max_time)
    elif args.command == "run":
        run(args.agent, args.env, args.episodes, args.seed, args.protocol, args.fixed_pose, args.output)
    elif args.command == "tasks":
        tasks(args.seconds, args.seed, args.protocol)
    elif args.command == "leaderboard":
        leaderboard(args)
    elif args.command == "release":
        release_checkpoint(args.run, args.name, args.dir)
    elif args.command == "train":
        recipe = {key: getattr(args, key) for key in RECIPE_FLAGS if getattr(args, key) is not None}
        try:
            train_pose_module(args.data, args.out, args.epochs, args.points, recipe)
        except ValueError as error:
            raise SystemExit(f"error: {error}") from error
    elif args.command == "collect":
        collect(args.task, args.robot, args.episodes, args.workers, args.seed, args.shard_size, args.out)
    elif args.command == "assets":
        if args.assets_command == "export":
            assets_export(args.category, args.n, args.seed, args.out)
        else:
            assets_list()
    elif args.target == "env":
        bench_env(args.env, 500 if args.steps is None else args.steps, 0 if args.seed is None else args.seed)
    elif args.target == "joints":
        bench_joints()
    elif args.target == "affordance":
        bench_affordance(args.episodes)
    elif args.target == "labels":
        bench_labels(args.task, args.robot, args.episodes, LABEL_BENCH_SEED if args.seed is None else args.seed)
    elif args.target == "perception":
        bench_perception(args.env, 100 if args.steps is None else args.steps, 0 if args.seed is None else args.seed)
    else:
        bench_controller(args.seconds, 1 if args.seed is None else args.seed, args.window, tuple(args.samples))


if __name__ == "__main__":
    main()
