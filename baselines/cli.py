"""The ``aae`` commands that run agents: ``demo`` (the main job), ``run`` and the benches ``controller``, ``profile``.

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
    aae bench controller [--seed N] [--seconds S] [--window W] [--samples K ...]
        MPPI iterations/s of the kinematic and physx rollout models at K = 12 and K = 256 (or the Ks
        given), one core, at the start pose and with the finger at the handle, each counted over W wall
        seconds; and the real-time factor (simulated / wall time) of one full-open oven episode of the
        closed-loop oracle (seed N; capped at S simulated seconds).
    aae bench profile [--env ID] [--agent NAME] [--seed N] [--protocol P] [--seconds S]
        where one control step of an episode (default: the oracle fully opening the demo's oven) spends its
        wall time, one core: physics, the low-level controller, evaluation, observation, the agent, the
        scheduler and the MPPI controller's parts, in ms per step and as a share of the step.

Parsing imports no simulator and no torch; each command imports what it runs.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from agent_aware_envs.cli import positive_int
from agent_aware_envs.protocols import PROTOCOLS, TASKS
from agent_aware_envs.reports import joint_text, text_table
from agent_aware_envs.tasks.registration import ENV_IDS


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Add ``demo`` and ``run`` to the ``aae`` subcommands."""
    p_demo = commands.add_parser("demo", help="an agent opens, then closes, an oven (the main job)")
    p_demo.add_argument("--seed", type=int, default=1)
    p_demo.add_argument("--output", default="results/demo")
    p_demo.add_argument("--video", default=None, help="record both episodes to this MP4 file")
    p_demo.add_argument("--agent", default=None,
                        help="default, per task: agent_aware when its shipped checkpoint is present, else oracle")
    p_demo.add_argument("--max-time", type=float, default=None,
                        help="end each episode after this many simulated seconds")
    p_demo.set_defaults(func=lambda args: demo(args.seed, args.output, args.video, args.agent, args.max_time))
    p_run = commands.add_parser("run", help="run an agent with the MPPI controller for some episodes")
    p_run.add_argument("--agent", required=True)
    p_run.add_argument("--env", required=True, choices=list(ENV_IDS))
    p_run.add_argument("--episodes", type=positive_int, default=1)
    p_run.add_argument("--seed", type=int, default=0)
    p_run.add_argument("--protocol", choices=list(PROTOCOLS), default="sample")
    p_run.add_argument("--fixed-pose", action="store_true", help="never re-query the agent (open loop)")
    p_run.add_argument("--output", default=None, help="append one JSON line per episode to this file")
    p_run.set_defaults(func=lambda args: run(args.agent, args.env, args.episodes, args.seed, args.protocol,
                                             args.fixed_pose, args.output))


def add_benches(benches: argparse._SubParsersAction) -> None:
    """Add the benches ``controller`` and ``profile`` to ``aae bench``."""
    p_controller = benches.add_parser("controller", help="MPPI iteration rates and one episode's real-time factor")
    p_controller.add_argument("--seed", type=int, default=1, help="the oven's seed (default: the demo's)")
    p_controller.add_argument("--seconds", type=float, default=None,
                              help="cap on the episode's simulated seconds (default: the whole episode)")
    p_controller.add_argument("--window", type=float, default=1.0,
                              help="wall seconds over which each iteration rate is counted")
    p_controller.add_argument("--samples", type=positive_int, nargs="+", default=[12, 256],
                              help="the sample counts K whose iteration rates are measured")
    p_controller.set_defaults(func=lambda args: bench_controller(args.seconds, args.seed, args.window,
                                                                 tuple(args.samples)))
    p_profile = benches.add_parser("profile", help="where one control step of an episode spends its time")
    p_profile.add_argument("--env", default="AgentAware/OpenOven-v0", choices=list(ENV_IDS))
    p_profile.add_argument("--agent", default="oracle")
    p_profile.add_argument("--seed", type=int, default=1, help="the episode's seed (default: the demo's oven)")
    p_profile.add_argument("--protocol", choices=list(PROTOCOLS), default="full")
    p_profile.add_argument("--seconds", type=float, default=None,
                           help="cap on the episode's simulated seconds (default: the whole episode)")
    p_profile.set_defaults(func=lambda args: bench_profile(args.env, args.agent, args.seed, args.protocol,
                                                           args.seconds))


def _episode_line(result) -> str:
    def text(value):
        return joint_text(value, result.joint_type)

    return (f"{result.env_id} seed {result.seed}: success={result.success} "
            f"start {text(result.start)} -> target {text(result.target)}, final {text(result.final)}; "
            f"interactions {result.interactions}, motions {result.motions}, "
            f"reached {sum(result.reached)}/{len(result.reached)}; "
            f"{result.time_s:.1f} s simulated in {result.wall_s:.1f} s ({result.reason})")


def run(agent: str, env_id: str, episodes: int, seed: int, protocol: str, fixed_pose: bool = False,
        output: str | None = None) -> list:
    """Run ``agent`` with the MPPI controller for ``episodes`` episodes; print each and a summary."""
    import json

    import gymnasium as gym
    import torch

    from baselines.registry import make_agent
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    torch.set_num_threads(1)
    env = gym.make(env_id, protocol=protocol)
    results = []
    for index in range(episodes):
        policy = MPPIPolicy(make_agent(agent), env, closed_loop=not fixed_pose, seed=seed + index)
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
    print(f"\n{agent} on {env_id} ({protocol}, {'fixed pose' if fixed_pose else 'closed loop'}), "
          f"seeds {seed}..{seed + episodes - 1}: "
          f"success {successes}/{episodes} = {successes / episodes:.1%}, reach rate {reached}/{proposals} = "
          f"{reached / max(proposals, 1):.1%}, mean interactions {np.mean([r.interactions for r in results]):.2f}, "
          f"mean motions {np.mean([r.motions for r in results]):.2f}, "
          f"mean time {np.mean([r.time_s for r in results]):.1f} s")
    return results


DEMO_VIDEO_FPS = 10


def default_demo_agent(task: str) -> tuple[str, dict]:
    """The demo's agent for ``task`` ("open" or "close") and its :func:`baselines.make_agent` options.

    It is the agent-aware one where its checkpoint for the task is shipped (given as ``checkpoint=`` until the whole
    pair is), else the oracle.
    """
    from baselines.affordance.inference import shipped_checkpoint

    path = shipped_checkpoint("agent_aware", task)
    if path is None:
        return "oracle", {}
    pair = all(shipped_checkpoint("agent_aware", other) for other in TASKS)
    return "agent_aware", {} if pair else {"checkpoint": str(path)}


def demo(seed: int, output: str, video: str | None = None, agent: str | None = None,
         max_time_s: float | None = None) -> list:
    """The closed-loop ``agent`` fully opens, then closes, the procedural oven of ``seed``.

    The agent defaults to :func:`default_demo_agent` for each task. The demo prints and plots it (and records it to
    the MP4 file ``video``). An agent with a pose module (agent_aware, ee_aware) also has the actionability map of
    its first cloud drawn.
    """
    import os

    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    from baselines.affordance.inference import AffordanceAgent
    from baselines.registry import make_agent
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy
    from policies.task_view import task_views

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
        views = task_views(env)
        _, info = env.reset(seed=seed)  # the start the episode below resets to: the cloud the robot sees first
        view = views()
        cloud = view.observe_cloud(np.random.default_rng(seed))

        def record(env=env, view=view):
            if writer is not None and view.elapsed_steps() % (view.control_freq // DEMO_VIDEO_FPS) == 0:
                writer.append_data(env.render()[0].cpu().numpy())

        proposer = make_agent(agent_name, **options)
        if isinstance(proposer, AffordanceAgent):
            task = float((info["target_qpos"][0] - info["object_qpos"][0]) / view.object_model.spec.joint.range)
            print("  actionability of the first cloud: "
                  f"{_plot_actionability(cloud, proposer.model_for(task), task, output, env_id, seed)}")
        policy = MPPIPolicy(proposer, env, closed_loop=True, seed=seed)
        result = run_episode(env, policy, seed, agent_name, max_time_s=max_time_s, on_step=record)
        results.append(result)
        env.close()
        print(_episode_line(result), flush=True)
        phases: dict[str, float] = {}
        for step in result.history:
            phases[step["phase"]] = phases.get(step["phase"], 0.0) + 1.0 / view.control_freq
        print("  time per phase: " + ", ".join(f"{name} {seconds:.1f} s" for name, seconds in phases.items()))
        if policy.tried and agent_name == "oracle":
            print("  observed cloud, oracle's first pose: "
                  f"{_plot_cloud(cloud, policy.tried[0].point, output, env_id, seed)}")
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
    print(f"\nopen: {'success' if results[0].success else 'failure'}, "
          f"close: {'success' if results[1].success else 'failure'}; "
          f"plot: {path}")
    return results


def _plot_cloud(cloud: dict, point: np.ndarray, output: str, env_id: str, seed: int) -> str:
    """PNG of the object's points of ``cloud``: the movable part coloured by closeness to ``point``.

    ``point`` is the oracle's chosen tip position; an agent with an affordance model would plot its actionability.
    """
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
    """PNG of the pose module's actionability over the movable points of ``cloud``, the most actionable one crossed.

    The points are those it fed the encoder; the object's base is in grey. The colours span this cloud's scores,
    not 0 to 1: a network's actionability varies little across one object, and a fixed scale hid it.
    """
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


def bench_controller(seconds: float | None, seed: int, window_s: float = 1.0, sample_counts=(12, 256)) -> dict:
    """MPPI iteration rates on one core, and the real-time factor of one full-open episode of the oracle.

    The rates are of both rollout models at each of ``sample_counts``, reaching and interacting, each counted over
    ``window_s`` wall seconds; the episode is capped at ``seconds`` of simulated time if given.
    """
    import gymnasium as gym
    import torch

    from baselines.registry import make_agent
    from policies.costs import INTERACTING, REACHING, Reference
    from policies.dynamics import State
    from policies.episode import run_episode
    from policies.ik_prior import ResolvedRatePrior
    from policies.mppi import MPPI, MPPIConfig
    from policies.policy import DYNAMICS, MPPIPolicy, make_dynamics, mode_rollout_cost

    torch.set_num_threads(1)
    env = gym.make("AgentAware/OpenOven-v0", protocol="full")
    obs, info = env.reset(seed=seed)
    policy = MPPIPolicy(make_agent("oracle"), env, seed=seed)
    policy.reset(obs, info)
    obs, *_ = env.step(policy.act(obs))  # the first step asks the oracle for its pose
    start_state = policy.observed_state(obs)
    pose = torch.tensor(policy.pose.matrix, dtype=torch.float32)
    reference = Reference(float(policy.scheduler.target), pose)
    # the second state: the finger at the oracle's pose (the IK law run on the model), where contacts cost most
    at_handle = ResolvedRatePrior(policy.robot).solve(start_state.q, pose[None], duration_s=8.0)[0, -1]
    states = {"start pose": start_state, "at the handle": State(at_handle, start_state.object_q)}
    step_s = MPPIConfig().step_s
    model = policy.view.object_model
    rates = {}
    for name in DYNAMICS:
        for samples in sample_counts:
            dynamics = make_dynamics(name, policy.robot, model, samples)
            mppi = MPPI(MPPIConfig(num_samples=samples), policy.robot.velocity_lower, policy.robot.velocity_upper)
            for where, state in states.items():
                for mode in (REACHING, INTERACTING):

                    rollout_cost = mode_rollout_cost(dynamics, policy.costs[mode], state, step_s, mode == INTERACTING,
                                                     reference, policy.part)
                    # each cell from a fresh optimizer: carried over, the sequences (and so where the samples go, and
                    # what their clearance costs) would depend on how many iterations the cells before ran
                    mppi.reset()
                    mppi.optimize(rollout_cost)
                    start, count = time.perf_counter(), 0
                    while time.perf_counter() - start < window_s:
                        mppi.optimize(rollout_cost)
                        count += 1
                    rates[(name, samples, where, mode)] = count / (time.perf_counter() - start)
            print(f"{name:9s} rollout model, K = {samples:3d}, one core, 1 s horizon at 0.015 s (67 steps), it/s "
                  "reaching / interacting: " + ", ".join(
                      f"{where} {rates[(name, samples, where, REACHING)]:6.1f} / "
                      f"{rates[(name, samples, where, INTERACTING)]:6.1f}"
                      for where in states) + "   (paper's loop: 66.7 Hz)", flush=True)
    result = run_episode(env, policy, seed, "oracle", max_time_s=seconds)
    factor = result.time_s / result.wall_s
    print(f"one full-open episode, oracle MPPI policy (kinematic, K = 12), OpenOven seed {seed}: "
          f"success={result.success}, "
          f"{result.time_s:.1f} s simulated in {result.wall_s:.1f} s = real-time factor {factor:.2f}")
    env.close()
    return dict(rates=rates, real_time_factor=factor)


PROFILE_GROUPS = {
    "env.step": ("physics (scene.step)", "low-level controller (PI, inverse dynamics)", "object joint damping",
                 "evaluation", "observation", "reward", "env.step, rest"),
    "policy": ("agent (propose)", "camera cloud for the agent", "scheduler", "IK candidate", "MPPI sampling",
               "rollout and costs (one native call)", "rollout: integration", "forward kinematics",
               "rollout: clearance", "rollout: push model", "rollout, rest", "costs", "MPPI weights and update",
               "policy, rest"),
}
"""The profile's sections, by the part of a control step they belong to."""


def _install_profile(timer, env, policy) -> None:
    """Wrap the env's and the policy's parts in ``timer``'s sections.

    Call it after ``policy.reset``, which builds the rollout model and the costs anew.
    """
    from agent_aware_envs.profiling import env_sections

    for owner, name, section in env_sections(env):
        timer.wrap(owner, name, section)
    for owner, name, section in (
        (policy.proposer, "propose", "agent (propose)"),
        (policy.scheduler, "update", "scheduler"),
        (policy.mppi, "sample", "MPPI sampling"),
        (policy.mppi, "optimize", "MPPI weights and update"),
        (policy.robot, "integrate", "rollout: integration"),
        (policy.robot.chain, "frames", "forward kinematics"),
        (policy.dynamics, "rollout", "rollout, rest"),
        (policy, "act", "policy, rest"),
    ):
        timer.wrap(owner, name, section)
    if policy.guide is not None:
        timer.wrap(policy.guide, "sequence", "IK candidate")
    for name, section in (("fused_cost", "rollout and costs (one native call)"),
                          ("frame_clearance", "rollout: clearance"),
                          ("_native_push", "rollout: push model"), ("push", "rollout: push model")):
        if hasattr(policy.dynamics, name):
            timer.wrap(policy.dynamics, name, section)
    for cost in policy.costs.values():  # the terms; the fused native call (where it applies) leaves them out
        timer.wrap(cost, "stage", "costs")


def bench_profile(env_id: str, agent: str, seed: int, protocol: str, seconds: float | None) -> dict:
    """Where one control step of an episode spends its wall time, one core: exclusive ms per step and share.

    The episode (``agent`` closed loop with the MPPI controller, default the oracle fully opening the demo's
    oven) runs once with the env's and the controller's parts wrapped in timed sections
    (:class:`~agent_aware_envs.profiling.SectionTimer`). The steps are timed, not the reset; the episode loop's
    own time is the rest.
    """
    import gymnasium as gym
    import torch

    from agent_aware_envs.profiling import SectionTimer, SpeedLine
    from baselines.registry import make_agent
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    torch.set_num_threads(1)
    env = gym.make(env_id, protocol=protocol)
    policy = MPPIPolicy(make_agent(agent), env, seed=seed)
    timer = SectionTimer()
    start = None

    def install_once():  # run_episode calls it after the reset, then after every step: time the steps only
        nonlocal start
        if start is None:
            _install_profile(timer, env, policy)
            start = time.perf_counter()

    result = run_episode(env, policy, seed, agent, max_time_s=seconds, on_step=install_once)
    wall = time.perf_counter() - start
    timer.uninstall()
    env.close()
    steps = len(result.history)
    loop_rest = max(wall - timer.total, 0.0)
    print(f"{env_id} seed {seed}, {agent} closed loop ({protocol}): {steps} control steps, {result.time_s:.1f} s "
          f"simulated in {wall:.1f} s = real-time factor {result.time_s / wall:.2f} (one core, sections timed); "
          f"{result.reason}")
    rows = []
    for group, sections in PROFILE_GROUPS.items():
        group_s = sum(timer.seconds[name] for name in sections)
        rows.append([group, f"{1e3 * group_s / steps:.2f}", f"{group_s / wall:.1%}", ""])
        rows += [[f"  {name}", f"{1e3 * timer.seconds[name] / steps:.2f}", f"{timer.seconds[name] / wall:.1%}",
                  f"{timer.calls[name] / steps:.1f}"] for name in sections]
    rows.append(["episode loop, rest", f"{1e3 * loop_rest / steps:.2f}", f"{loop_rest / wall:.1%}", ""])
    rows.append(["one control step", f"{1e3 * wall / steps:.2f}", "100.0%", ""])
    print(text_table(["section", "ms per control step", "share", "calls per step"], rows))
    line = SpeedLine("control step / its physics", wall / steps, timer.seconds["physics (scene.step)"] / steps)
    print(line.text())
    return dict(steps=steps, wall_s=wall, sim_s=result.time_s, seconds=dict(timer.seconds), loop_rest_s=loop_rest,
                calls=dict(timer.calls), ratio=line.ratio)
