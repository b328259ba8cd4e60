"""The ``aae`` commands of the env suite: ``tasks``, ``assets`` and the benches ``env``, ``joints``, ``perception``.

    aae tasks [--seconds S] [--seed N] [--protocol P]
        build every task, roll each for a few simulated seconds with the zero command, print a table.
    aae assets export --category C [--n N] [--seed S] --out DIR
        write N procedural objects of category C (seeds S, S+1, ...) as PartNet-Mobility model
        directories DIR/<category>_<seed> (load them with asset_source="partnet").
    aae assets list
        the model directories found under $AAE_ASSET_DIR and $MS_ASSET_DIR, and their categories.
    aae assets check PATH [--category C] [--joint J] [--front F] [--threshold T] [--seconds S] [--joint-physics P]
        load a model directory or URDF and print what was understood (joint, front, scale, handle,
        convex pieces and the decomposition's time, joint physics) and whether it stands still.
    aae bench env [--env ID] [--steps N] [--seed S]
        raw SAPIEN scene.step() rate beside env.step() rate for the same scene.
    aae bench joints
        the object-joint calibration: speed of a door / drawer under constant pushes.
    aae bench perception [--env ID] [--steps N] [--seed S]
        the cost of one point-cloud observation (per available backend) beside one env.step in state mode.

Parsing imports no simulator; each command imports what it runs.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from agent_aware_envs.objects.procedural import CATEGORIES
from agent_aware_envs.protocols import PROTOCOLS
from agent_aware_envs.reports import joint_text, text_table
from agent_aware_envs.tasks.registration import ENV_IDS


def positive_int(text: str) -> int:
    """An argparse type: a count of one or more (episodes, steps, workers)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not 1 or more")
    return value


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Add ``tasks`` and ``assets`` to the ``aae`` subcommands."""
    p_tasks = commands.add_parser("tasks", help="build and roll every task, print a table")
    p_tasks.add_argument("--seconds", type=float, default=3.0)
    p_tasks.add_argument("--seed", type=int, default=0)
    p_tasks.add_argument("--protocol", choices=list(PROTOCOLS), default="sample")
    p_tasks.set_defaults(func=lambda args: tasks(args.seconds, args.seed, args.protocol))
    p_assets = commands.add_parser("assets", help="objects as PartNet-Mobility model directories")
    assets = p_assets.add_subparsers(dest="assets_command", required=True)
    p_export = assets.add_parser("export", help="write procedural objects in the PartNet-Mobility layout")
    p_export.add_argument("--category", required=True, choices=list(CATEGORIES))
    p_export.add_argument("--n", type=positive_int, default=5)
    p_export.add_argument("--seed", type=int, default=0)
    p_export.add_argument("--out", required=True)
    p_export.set_defaults(func=lambda args: assets_export(args.category, args.n, args.seed, args.out))
    p_list = assets.add_parser("list", help="the model directories found, and their categories")
    p_list.set_defaults(func=lambda args: assets_list())
    p_check = assets.add_parser("check", help="load a model and print what was understood, and whether it stands still")
    p_check.add_argument("path", help="a model directory or a URDF file")
    p_check.add_argument("--category", default=None, choices=list(CATEGORIES),
                         help="default: the directory's meta.json (required for a bare URDF)")
    p_check.add_argument("--joint", default=None, help="the joint to move (default: the category's door or drawer)")
    p_check.add_argument("--front", default=None, help="the side facing the robot: +x, -x, +y or -y (default: found)")
    p_check.add_argument("--threshold", type=float, default=None, help="CoACD's concavity threshold")
    p_check.add_argument("--seconds", type=float, default=10.0, help="how long the untouched part is watched")
    p_check.add_argument("--joint-physics", default=None,
                         help="a joint physics preset to load the model under (default: the model's own)")
    p_check.set_defaults(func=lambda args: assets_check(args.path, args.category, args.joint, args.front,
                                                        args.threshold, args.seconds, args.joint_physics))


def add_benches(benches: argparse._SubParsersAction) -> None:
    """Add the benches ``env``, ``joints`` and ``perception`` to ``aae bench``."""
    p_env = benches.add_parser("env", help="raw SAPIEN scene.step() rate beside env.step() on the same scene")
    p_env.add_argument("--env", default="AgentAware/OpenOven-v0", choices=list(ENV_IDS))
    p_env.add_argument("--steps", type=positive_int, default=500)
    p_env.add_argument("--seed", type=int, default=0)
    p_env.set_defaults(func=lambda args: bench_env(args.env, args.steps, args.seed))
    p_joints = benches.add_parser("joints", help="the object-joint calibration (the calibrated preset): "
                                                 "door and drawer speeds under pushes")
    p_joints.set_defaults(func=lambda args: bench_joints())
    p_perception = benches.add_parser("perception", help="one point-cloud observation per camera backend beside "
                                                         "one env.step")
    p_perception.add_argument("--env", default="AgentAware/OpenOven-v0", choices=list(ENV_IDS))
    p_perception.add_argument("--steps", type=positive_int, default=100)
    p_perception.add_argument("--seed", type=int, default=0)
    p_perception.set_defaults(func=lambda args: bench_perception(args.env, args.steps, args.seed))


def tasks(seconds: float, seed: int, protocol: str) -> list[dict]:
    """Roll every task for ``seconds`` of simulated time with the zero (hold) command."""
    import gymnasium as gym

    results = []
    rows = []
    for index, env_id in enumerate(ENV_IDS):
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
            env_id, "x".join(f"{s:.2f}" for s in spec.size), f"{joint.type} {joint_text(joint.range, joint.type)}",
            f"{joint_text(result['start'], joint.type)} -> {joint_text(result['target'], joint.type)}",
            joint_text(result["final"], joint.type), str(result["success"]), str(result["physics_ok"]),
            f"{sim_rate:,.0f}",
        ])
        env.close()
    header = ["id", "size dxwxh (m)", "joint, range", "start -> target", "after", "success", "physics_ok",
              "sim steps/s"]
    print(f"protocol={protocol}, seeds {seed}..{seed + len(rows) - 1}: {seconds:.1f} s simulated per task, "
          "zero velocity command (the robot holds still)\n")
    print(text_table(header, rows))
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
    print(text_table(["asset id", "category", "directory"],
                     [[asset_id, category, str(path)] for asset_id, category, path in models])
          if models else "no model directories found")
    return models


STILL_DEG = 0.5
"""An untouched part that moves less than this (deg, or the same share of a drawer's range) stands still."""


def assets_check(path: str, category: str | None, joint: str | None, front: str | None, threshold: float | None,
                 seconds: float = 10.0, joint_physics: str | None = None) -> dict:
    """Load a model, print what the loader understood, and watch the untouched part from closed and from open.

    ``joint_physics`` is the env's kwarg (None: the model's own). Returns the spec's ``params["asset"]`` plus
    ``still``: {"closed": motion, "open": motion} (rad or m) and ``joint_physics`` (the spec's record).
    """
    import gymnasium as gym

    from agent_aware_envs.objects.convex import COACD_THRESHOLD, SMALL_PART, SMALL_PART_THRESHOLD, THIN_PANEL
    from agent_aware_envs.objects.partnet import load_object, read_category
    from agent_aware_envs.protocols import per_degree
    from agent_aware_envs.tasks.registration import env_id

    threshold = COACD_THRESHOLD if threshold is None else threshold
    category = category or read_category(path)
    spec = load_object(path, category, joint=joint, front=front, threshold=threshold)
    asset, joint_spec = dict(spec.params["asset"]), spec.joint
    lo, hi = joint_spec.limits
    print(f"{path}: {category}, scaled x{spec.params['scale']:.3f} ({asset['scale_from']}), "
          f"{' x '.join(f'{v:.2f}' for v in spec.size)} m")
    print(f"  joint: {asset['joint']}, {joint_spec.type}, {joint_text(lo, joint_spec.type)} to "
          f"{joint_text(hi, joint_spec.type)} ({asset['joint_choice']}); "
          f"frozen: {', '.join(asset['frozen']) or 'none'}")
    print(f"  front: {asset['front']} ({'given' if asset['front_given'] else 'the side the part opens toward'}), "
          "turned to face the robot (+x)")
    hook = ", ".join(f"{v:g}" for v in spec.hook_direction)
    scale = spec.params["scale"]
    own = f" ({asset['handle_gap'] / scale * 100:.1f} cm at the model's own scale)" if abs(scale - 1) > 1e-6 else ""
    print(f"  handle: {asset['handle']}" + (f"; {asset['handle_gap'] * 100:.1f} cm of room behind its bar{own}, the "
                                            f"hook point entered along ({hook})" if asset["handle"] != "none" else
                                            "; the oracle pushes the part's front"))
    finer = (f", parts under {SMALL_PART:g} across at {SMALL_PART_THRESHOLD:g}" if threshold > SMALL_PART_THRESHOLD
             else "")
    cut = (f"{asset['convex_decomposed']} cut by CoACD (threshold {threshold:g}{finer}) "
           f"in {asset['convex_seconds']:.1f} s"
           + (" when first cut, cached since" if asset["convex_cached"] else "") if asset["convex_decomposed"]
           else "none needed cutting")
    print(f"  collision: {asset['convex_meshes']} shapes, {asset['convex_components']} connected pieces; {cut}; "
          f"{asset['convex_flat']} flat made {THIN_PANEL * 1000:g} mm boxes")
    pieces = asset["pieces"]
    print(f"  convex pieces: {pieces['base']} fixed, {pieces['movable']} moving, {pieces['handle']} handle")
    env = gym.make(env_id("open", category), asset_path=str(path), asset_joint=joint, asset_front=front,
                   asset_convex_threshold=threshold, joint_physics=joint_physics)
    base = env.unwrapped
    env.reset(seed=0)
    physics = base.object_spec.params["joint_physics"]
    source = asset["physics"] if physics["name"] == "model" else f"joint_physics={physics['name']}"
    unit = ("N m", "N m s/rad") if joint_spec.type == "revolute" else ("N", "N s/m")
    print(f"  joint physics ({source}): friction {physics['friction']:g} {unit[0]}, damping "
          f"{physics['damping']:g} {unit[1]}, {'counterbalanced' if physics['counterbalanced'] else 'its weight on'}")
    still = {}
    try:
        for name, value in (("closed", lo), ("open", hi)):
            env.reset(seed=0)
            base.place_object(value)
            action = np.zeros(base.single_action_space.shape, dtype=np.float32)
            for _ in range(int(round(seconds * base.control_freq))):
                env.step(action)
            still[name] = abs(float(base.object.get_qpos()[0, 0]) - value)
    finally:
        env.close()
    limit = STILL_DEG * per_degree(joint_spec.type, joint_spec.range)
    moved = ", ".join(f"from {name} {_motion(value, joint_spec.type)}" for name, value in still.items())
    verdict = "stands still" if max(still.values()) < limit else "MOVES on its own"
    print(f"  untouched for {seconds:g} s, it moved {moved}: {verdict} (limit {_motion(limit, joint_spec.type)})")
    return dict(asset, still=still, joint_physics=physics)


def _motion(value: float, joint_type: str) -> str:
    return f"{math.degrees(value):.2f} deg" if joint_type == "revolute" else f"{value * 1000:.1f} mm"


def bench_perception(env_id: str, steps: int, seed: int) -> dict:
    """Time one point-cloud observation with each camera backend beside one env.step in state mode.

    The backends are the SAPIEN camera (where a render device exists) and ray casting, side by side on the same scene.
    """
    import gymnasium as gym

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


BENCH_ENV_BLOCK = 25
"""Control steps per block of :func:`bench_env`: it alternates a block of ``env.step`` with the same number of raw
sub-steps, so that a machine's drift within the run falls on both alike."""


def bench_env(env_id: str, steps: int, seed: int) -> dict:
    """Time raw ``sapien.Scene.step()`` and ``env.step()`` on the same scene, side by side, in alternating blocks."""
    import gymnasium as gym

    from agent_aware_envs.profiling import SpeedLine

    env = gym.make(env_id)
    base = env.unwrapped
    env.reset(seed=seed)
    action = np.zeros(base.single_action_space.shape, dtype=np.float32)
    sapien_scene = base.scene.sub_scenes[0]
    substeps = base.sim_freq // base.control_freq
    for _ in range(20):
        env.step(action)
    roots = [link.articulation for link in sapien_scene.physx_system.get_articulation_link_components() if link.is_root]
    raw_s = env_s = 0.0
    for block in range(math.ceil(steps / BENCH_ENV_BLOCK)):
        n = min(BENCH_ENV_BLOCK, steps - block * BENCH_ENV_BLOCK)
        start = time.perf_counter()
        for _ in range(n):
            env.step(action)
        env_s += time.perf_counter() - start
        # the controller's last joint torques replayed, so the robot stays awake and held, as under env.step
        articulations = [(art, art.qf.copy()) for art in roots]
        start = time.perf_counter()
        for _ in range(n * substeps):
            for art, qf in articulations:
                art.set_qf(qf)
            sapien_scene.step()
        raw_s += time.perf_counter() - start
    env.close()
    raw, stepped = steps * substeps / raw_s, steps / env_s
    result = dict(scene_steps_per_s=raw, env_steps_per_s=stepped, substeps=substeps,
                  env_sim_steps_per_s=stepped * substeps, ratio=raw / (stepped * substeps))
    print(f"{env_id}, {steps} env steps ({substeps} physics sub-steps of {1e3 / base.sim_freq:.1f} ms each), "
          f"in blocks of {BENCH_ENV_BLOCK} beside as many raw steps")
    print(f"  raw sapien scene.step():  {raw:10,.0f} steps/s")
    print(f"  env.step():               {stepped:10,.0f} steps/s  = {stepped * substeps:,.0f} physics steps/s")
    print(f"  real-time factor env.step: {stepped / base.control_freq:8.1f}x")
    print(f"  ratio raw / env physics-step rate: {result['ratio']:.2f} "
          "(cost of one env sub-step, controller + observation included, in raw scene steps)")
    print(SpeedLine("env.step / its raw physics", 1 / stepped, substeps / raw).text())
    return result


JOINT_CASES = [
    # (env id, seed, applied torque N m or force N, seconds); seed 0 is a table door, seed 3 a drawer
    *[("AgentAware/OpenTable-v0", 0, torque, 0.6) for torque in (0.5, 1.5, 2.0, 3.0, 5.0)],
    *[("AgentAware/OpenTable-v0", 3, force, 1.2) for force in (1.5, 3.5, 4.5, 5.0)],
]


def bench_joints() -> list[dict]:
    """Measure and print the joint calibration table (docs/objects-and-assets.md reproduces it)."""
    from agent_aware_envs.objects.calibration import LEVER_ARM_M, calibration_table

    rows = calibration_table(JOINT_CASES, "calibrated")
    table = []
    for row in rows:
        revolute = row["seed"] == 0
        unit, speed_unit = ("N m", "deg/s") if revolute else ("N", "cm/s")
        speed = math.degrees(row["speed"]) if revolute else row["speed"] * 100
        finger = f"{row['applied'] / LEVER_ARM_M:.1f} N at {LEVER_ARM_M} m" if revolute else f"{row['applied']:.1f} N"
        table.append([("door" if revolute else "drawer"), f"{row['applied']:.1f} {unit}", finger,
                      f"{speed:.1f} {speed_unit}"])
    print(text_table(["part", "applied", "finger force", "speed after push"], table))
    return rows
