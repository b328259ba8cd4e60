"""Part-by-part digests of the numerics: which parts of an episode give other bits on another CPU or code path.

Each part runs a fixed, seeded piece of work alone and returns its arrays; its digest is the SHA-256 of their
bytes. Two machines (or two code paths on one, forced by environment variables) whose digests of a part agree
computed that part to the bit; the first part whose digests differ is where an episode starts to drift.

=================  ===================================================================================
part               what runs
=================  ===================================================================================
``physics``        PhysX alone: 100 steps of fixed joint-position targets (``pd_joint_delta_pos``)
``pi_controller``  the PI velocity controller and PhysX: 100 steps of fixed velocity references
``raycast``        the ray-cast camera after a seeded reset: depth, hits, normals, and the drawn cloud
``sapien_camera``  SAPIEN's camera (a render device only): its depth image
``rollouts``       the kinematic rollout model on fixed inputs: 12 input sequences, reaching and interacting
``pose_network``   the shipped agent-aware close network's forward pass on a fixed cloud
``controller``     20 control steps of the oracle under MPPI (all of the above but the cameras)
``episode``        one whole leaderboard episode (``smoke/00000``, oracle)
=================  ===================================================================================

:func:`sweep` runs every part in a new process under each setting of :data:`FORCED_PATHS` and reports which
parts changed, and by how much, against the first.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agent_aware_envs.numerics import NATIVE, PINNED_PATHS, Numerics, numerics

PINNED_KEYS = (*PINNED_PATHS, "ONEDNN_MAX_CPU_ISA", NATIVE)
"""The variables a forced setting starts from unset."""

DIGESTS_FORMAT = 1
"""The schema version of a digests file."""
DIGESTS_DIR = Path(__file__).with_name("digests")
"""Committed digests, one file per machine and setting, for the next machine to compare against."""
ENV_ID = "AgentAware/OpenOven-v0"
"""The task every part runs in (reset with seed 0)."""
STEPS = 100
"""Control steps of the stepped parts."""


def _env(**kwargs):
    import gymnasium as gym

    return gym.make(ENV_ID, **kwargs)  # importing agent_aware_envs (above) registered the ids


def _stepped(control_mode: str, scale: float) -> dict[str, np.ndarray]:
    env = _env(control_mode=control_mode)
    base = env.unwrapped
    env.reset(seed=0)
    space = base.single_action_space
    actions = np.random.default_rng(0).uniform(space.low, space.high, (STEPS, *space.shape)) * scale
    qpos = []
    for action in actions.astype(np.float32):
        env.step(action)
        qpos.append(np.concatenate([base.agent.robot.get_qpos()[0].numpy(), base.object.get_qpos()[0].numpy()]))
    env.close()
    return dict(qpos=np.stack(qpos))


def physics() -> dict[str, np.ndarray]:
    """Robot and object joint values (STEPS, 11) under fixed joint-position targets."""
    return _stepped("pd_joint_delta_pos", 0.5)


def pi_controller() -> dict[str, np.ndarray]:
    """Robot and object joint values (STEPS, 11) under fixed velocity references."""
    return _stepped("pi_joint_vel", 0.3)


def _capture(camera_backend: str) -> dict[str, np.ndarray]:
    from baselines.affordance.collect import object_cloud

    env = _env(camera_backend=camera_backend)
    base = env.unwrapped
    env.reset(seed=0)
    hits = base.sensor.camera.capture(base.sensor.camera_pose())
    cloud = object_cloud(base, np.random.default_rng([0, 3]), 6000)
    env.close()
    return dict(depth=hits.depth, valid=hits.valid, segmentation=hits.segmentation, xyz=cloud["xyz"],
                normal=cloud["normal"], movable=cloud["movable"])


def raycast() -> dict[str, np.ndarray]:
    """The ray-cast camera's returns and the drawn cloud after a seeded reset."""
    return _capture("raycast")


def sapien_camera() -> dict[str, np.ndarray] | str:
    """SAPIEN's camera's returns and cloud; where no render device exists, why it is skipped."""
    from agent_aware_envs.tasks.articulated import render_device_available

    if not render_device_available():
        return "no render device"
    return _capture("sapien")


def rollouts() -> dict[str, np.ndarray]:
    """The kinematic model's predictions of 12 fixed input sequences from the reset state, both modes."""
    import torch

    from policies.dynamics import KinematicDynamics, State
    from policies.robot_model import RobotModel

    env = _env()
    base = env.unwrapped
    env.reset(seed=0)
    dynamics = KinematicDynamics(RobotModel.from_agent(base.agent), base.object_model)
    state = State(q=base.agent.robot.get_qpos()[0].clone(), object_q=float(base.object.get_qpos()[0, 0]))
    inputs = 0.3 * torch.randn(12, 67, 10, generator=torch.Generator().manual_seed(0))
    out = {}
    for interacting in (False, True):
        rollout = dynamics.rollout(state, inputs, 0.015, interacting)
        for name in ("q", "ee_pose", "object_q", "clearance", "reach"):
            value = getattr(rollout, name)
            if value is not None:
                out[f"{name}_{int(interacting)}"] = value.numpy()
    env.close()
    return out


def pose_network() -> dict[str, np.ndarray]:
    """Actionability scores and point context of the shipped close network on a fixed cloud of 6000 points."""
    from baselines.affordance.inference import AffordanceModel, shipped_checkpoint

    rng = np.random.default_rng(0)
    xyz = rng.uniform(-0.3, 0.3, (6000, 3)).astype(np.float16).astype(np.float32)  # exact in every format
    normal = np.tile(np.array([[1.0, 0.0, 0.0]], np.float32), (6000, 1))
    cloud = dict(xyz=xyz, normal=normal, movable_mask=xyz[:, 0] > 0.0)
    model = AffordanceModel.load(shipped_checkpoint("agent_aware", "close"))
    index, scores, context = model.score(cloud, -0.5, np.random.default_rng(1))
    return dict(index=index, scores=scores, context=context.numpy())


def controller() -> dict[str, np.ndarray]:
    """The commands of the oracle's first 20 control steps and the joint values after them."""
    import baselines
    from policies.policy import MPPIPolicy

    env = _env(protocol="full")
    base = env.unwrapped
    obs, info = env.reset(seed=0)
    policy = MPPIPolicy(baselines.make_agent("oracle"), env, seed=0)
    policy.reset(obs, info)
    commands = []
    for _ in range(20):
        commands.append(np.asarray(policy.act(obs), np.float32))
        obs, *_ = env.step(commands[-1])
    qpos = base.agent.robot.get_qpos()[0].numpy()
    env.close()
    return dict(commands=np.stack(commands), qpos=qpos)


def episode() -> dict[str, np.ndarray]:
    """One whole leaderboard episode: its outcome's numbers."""
    from leaderboard.runner import run_episode_spec
    from leaderboard.suites import load_suite

    spec = dataclasses.asdict(load_suite("smoke").episodes[0])
    line = run_episode_spec(spec, "oracle", {})
    if line.error:
        raise RuntimeError(line.error)
    return dict(outcome=np.array([line.success, line.start, line.target, line.final, line.interactions, line.motions,
                                  line.sim_s], np.float64))


PARTS: dict[str, Callable[[], dict[str, np.ndarray] | str]] = dict(
    physics=physics, pi_controller=pi_controller, raycast=raycast, sapien_camera=sapien_camera, rollouts=rollouts,
    pose_network=pose_network, controller=controller, episode=episode)
"""Every part, in the order an episode stacks them."""


def digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 (first 16 hex digits) of the arrays' names, dtypes, shapes and bytes, in name order."""
    sha = hashlib.sha256()
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        sha.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        sha.update(array.tobytes())
    return sha.hexdigest()[:16]


@dataclass(frozen=True)
class PartDigests:
    """One run of the parts: what decided its numerics, and each part's digest (or why it was skipped).

    Attributes:
        format: :data:`DIGESTS_FORMAT`.
        numerics: the process's :class:`~agent_aware_envs.numerics.Numerics`, as JSON.
        digests: part -> digest; skipped: part -> why.
    """

    format: int
    numerics: dict
    digests: dict[str, str]
    skipped: dict[str, str]

    @classmethod
    def read(cls, path: str | Path) -> PartDigests:
        """A digests file; another format is an error."""
        found = json.loads(Path(path).read_text())
        if found.get("format") != DIGESTS_FORMAT:
            raise ValueError(f"{path}: digests format {found.get('format')!r}, this version reads {DIGESTS_FORMAT}")
        return cls(**found)

    def write(self, path: str | Path) -> None:
        """As indented JSON."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(dataclasses.asdict(self), indent=1) + "\n")


def run_parts(names=None, arrays_dir: str | Path | None = None) -> PartDigests:
    """Run the parts ``names`` (default: all) in this process; with ``arrays_dir``, keep each part's arrays there."""
    import torch

    torch.set_num_threads(1)  # as the leaderboard's episodes run
    digests, skipped = {}, {}
    for name in PARTS if names is None else names:
        out = PARTS[name]()
        if isinstance(out, str):
            skipped[name] = out
            continue
        digests[name] = digest(out)
        if arrays_dir is not None:
            np.savez(Path(arrays_dir) / f"{name}.npz", **out)
    return PartDigests(DIGESTS_FORMAT, numerics().as_json(), digests, skipped)


OWN_PATHS = {NATIVE: "native"}
"""Every library on the path it picks for this CPU."""
FORCED_PATHS = {
    "as chosen for this CPU": OWN_PATHS,
    "torch default": {**OWN_PATHS, "ATEN_CPU_CAPABILITY": "default"},
    "numpy baseline": {**OWN_PATHS, "NPY_DISABLE_CPU_FEATURES": PINNED_PATHS["NPY_DISABLE_CPU_FEATURES"]},
    "OpenBLAS Sandybridge": {**OWN_PATHS, "OPENBLAS_CORETYPE": "Sandybridge"},
    "OpenBLAS Nehalem": {**OWN_PATHS, "OPENBLAS_CORETYPE": "Nehalem"},
    "MKL compatible": {**OWN_PATHS, "MKL_CBWR": "COMPATIBLE"},
    "oneDNN SSE4.1": {**OWN_PATHS, "ONEDNN_MAX_CPU_ISA": "SSE41"},
    "pinned": {},
}
"""Settings a sweep runs the parts under: each forces one library's path; ``pinned`` is the package's own."""


def _environment(setting: dict[str, str]) -> dict[str, str]:
    """This process's environment without any path-choosing variable (as a user's shell has it), then ``setting``."""
    return {**{k: v for k, v in os.environ.items() if k not in PINNED_KEYS}, **setting}


def time_parts(names, repeat: int) -> dict[str, float]:
    """Part -> the median of ``repeat`` timed runs in this process (s), after one untimed run of each."""
    import time

    import torch

    torch.set_num_threads(1)
    found = {}
    for name in names:
        PARTS[name]()
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            PARTS[name]()
            times.append(time.perf_counter() - start)
        found[name] = float(np.median(times))
    return found


TIMED_SETTINGS = {"native": OWN_PATHS, "pinned": {},
                  **{f"{key} alone": {**OWN_PATHS, key: value} for key, value in PINNED_PATHS.items()}}
"""What ``aae bench numerics`` times: each library on its own path, the pinned set, and each pin alone."""


def bench(names, rounds: int, repeat: int) -> dict[str, dict[str, list[float]]]:
    """Setting -> part -> its ratio to ``native`` in each round, each setting timed in a new process.

    Within a round the settings run one after the other, starting one later each round, so that a drift of the
    machine's speed falls on every setting alike.
    """
    settings = list(TIMED_SETTINGS)
    ratios = {setting: {name: [] for name in names} for setting in settings}
    for round_ in range(rounds):
        times = {}
        for setting in settings[round_ % len(settings):] + settings[:round_ % len(settings)]:
            with tempfile.TemporaryDirectory() as scratch:
                out = Path(scratch) / "times.json"
                subprocess.run([sys.executable, "-m", "aae", "numerics", "time", "--parts", *names, "--repeat",
                                str(repeat), "--out", str(out)], check=True, env=_environment(TIMED_SETTINGS[setting]))
                times[setting] = json.loads(out.read_text())
        for setting in settings:
            for name in names:
                ratios[setting][name].append(times[setting][name] / times["native"][name])
    return ratios


def sweep(names=None, settings=None) -> list[tuple[str, PartDigests, dict[str, float]]]:
    """Run the parts under each setting (default: all of :data:`FORCED_PATHS`), each in a new process.

    Returns (setting, its digests, part -> largest difference from the first setting's arrays) per setting.
    """
    rows, first = [], None
    with tempfile.TemporaryDirectory() as scratch:
        for setting in FORCED_PATHS if settings is None else settings:
            folder = Path(scratch) / str(len(rows))
            folder.mkdir()
            command = [sys.executable, "-m", "aae", "numerics", "digests", "--arrays", str(folder),
                       "--out", str(folder / "digests.json"), *(["--parts", *names] if names else [])]
            subprocess.run(command, check=True, env=_environment(FORCED_PATHS[setting]), stdout=subprocess.DEVNULL)
            found = PartDigests.read(folder / "digests.json")
            first = folder if first is None else first
            rows.append((setting, found, {name: _largest_difference(first / f"{name}.npz", folder / f"{name}.npz")
                                          for name in found.digests}))
    return rows


def _largest_difference(a: Path, b: Path) -> float:
    """The largest absolute difference between the same-named arrays of two part outputs (inf: other shapes)."""
    with np.load(a) as first, np.load(b) as second:
        worst = 0.0
        for name in first.files:
            x, y = first[name].astype(np.float64), second[name].astype(np.float64)
            if x.shape != y.shape:
                return float("inf")
            both = np.isfinite(x) & np.isfinite(y)
            if not np.array_equal(np.isfinite(x), np.isfinite(y)):
                return float("inf")
            worst = max(worst, float(np.max(np.abs(x[both] - y[both]), initial=0.0)))
    return worst


def compare(mine: PartDigests, others: list[tuple[str, PartDigests]]) -> list[str]:
    """Lines that set this run's digests against each committed file's: part by part, same or different."""
    lines = [f"this machine: {Numerics.from_json(mine.numerics).summary()}"]
    for label, other in others:
        same = [name for name in mine.digests if other.digests.get(name) == mine.digests[name]]
        different = [name for name in mine.digests if name in other.digests and name not in same]
        lines.append(f"{label} ({Numerics.from_json(other.numerics).summary()}): same {same or 'none'}; "
                     f"different {different or 'none'}")
    return lines

