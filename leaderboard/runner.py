"""Run an agent on a suite: one JSON line per finished episode, resumable, locally or on Ray.

The result file ``OUT/SUITE/AGENT.jsonl`` opens with a header line (agent and version,
its kwargs, the suite and its hash, the episode limit, package versions, git commit,
machine, and from format 2 on the CPU and the numeric libraries' code paths the
episodes ran on, :mod:`agent_aware_envs.numerics`) and then holds one line per finished
episode, appended whole and flushed to disk as it finishes. Running again with the same
agent and suite skips the episodes already there, so an interrupted run loses at most the
episodes in flight and never holds one twice; a line cut off by a kill is dropped on the
next start. An episode that raises, or whose worker process dies, is recorded failed with
its error.

Backends: ``local`` runs the episodes in ``workers`` spawned processes; ``ray`` runs
each as a Ray task (``pip install ray``; a local Ray instance with ``workers`` CPUs,
or the cluster that ``RAY_ADDRESS`` names). Both give the same per-episode outcomes:
an episode depends on its spec alone (seeded env, seeded controller, one torch thread).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import platform
import subprocess
import time
from datetime import datetime, timezone
from multiprocessing.connection import wait
from pathlib import Path

from agent_aware_envs.numerics import package_versions
from leaderboard.outcome import EpisodeOutcome
from leaderboard.suites import load_suite

RUN_DIR = Path("results/leaderboard")
"""Default output folder of runs (the committed results are in ``leaderboard/results``)."""

RESULT_FORMAT = EpisodeOutcome.SCHEMA
"""The header's schema version: 2 adds ``numerics`` (and ``resumed_numerics``, below); 3 adds ``env_overrides`` and
``joint_physics``."""
READABLE_FORMATS = EpisodeOutcome.READABLE_SCHEMAS
"""Formats a result file may have: a format 1 file is valid without its numerics, 1 and 2 without joint physics (they
ran on the ``calibrated-balanced`` preset, then the only one)."""
PACKAGES = ("agent-aware-envs", "sapien", "mani-skill", "torch", "numpy", "gymnasium")

_ENVS: dict = {}  # per process: one env per (id, kwargs), reused across episodes


def run_episode_spec(spec: dict, agent: str, agent_kwargs: dict) -> EpisodeOutcome:
    """Run one episode (``spec``: an :class:`EpisodeSpec` as a dict) and return its outcome.

    An exception becomes a failed episode with its error.
    """
    start = time.perf_counter()
    try:
        import gymnasium as gym
        import torch

        import agent_aware_envs  # noqa: F401  (registers the ids)
        import baselines
        from policies.episode import run_episode
        from policies.policy import MPPIPolicy

        torch.set_num_threads(1)
        key = (spec["env_id"], json.dumps(spec["env_kwargs"], sort_keys=True))
        if key not in _ENVS:
            _ENVS[key] = gym.make(spec["env_id"], **spec["env_kwargs"])
        env = _ENVS[key]
        policy = MPPIPolicy(baselines.make_agent(agent, **agent_kwargs), env, closed_loop=spec["closed_loop"],
                            seed=spec["seed"])
        result = run_episode(env, policy, spec["seed"], agent, max_time_s=spec["max_time_s"])
        return EpisodeOutcome(spec["id"], result.success, time.perf_counter() - start, None, result.start,
                              result.target, result.final, result.interactions, result.motions, result.reached,
                              result.reason, result.time_s)
    except Exception as exception:  # the episode fails; the run goes on
        return EpisodeOutcome(spec["id"], False, time.perf_counter() - start,
                              f"{type(exception).__name__}: {exception}")


def _failed(spec: dict, error: str) -> EpisodeOutcome:
    return EpisodeOutcome(spec["id"], False, 0.0, error)


# ---------------------------------------------------------------------------- the result file


def _git_commit() -> str | None:
    """The commit (``-dirty`` with uncommitted changes) of the checkout this package runs from; None outside one."""
    root = Path(__file__).resolve().parent  # git finds the checkout from inside it
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit + ("-dirty" if dirty else "")


def _numerics_json() -> dict:
    from agent_aware_envs.numerics import numerics

    return numerics().as_json()


def worker_numerics() -> dict:
    """The numerics (as JSON) of a process started as the local workers are: spawned, with this one's settings.

    This process may have loaded numpy before its paths were pinned; its workers load it afresh.
    """
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(_numerics_json)


def episode_kwargs(spec: dict, env_overrides: dict) -> dict:
    """``spec`` (an :class:`EpisodeSpec` as a dict) with ``env_overrides`` over its env kwargs."""
    return {**spec, "env_kwargs": {**spec["env_kwargs"], **env_overrides}}


def joint_physics_record(episodes: list[dict]) -> dict:
    """The joint physics the episodes' envs are built with: preset name -> {joint type: its JointPhysics as JSON}.

    An episode whose env kwargs name none gets the envs' default preset.
    """
    from agent_aware_envs.objects.physics import DEFAULT_JOINT_PHYSICS, preset

    names = sorted({e["env_kwargs"].get("joint_physics", DEFAULT_JOINT_PHYSICS) for e in episodes})
    return {preset(n).name: {joint: preset(n).for_joint(joint).as_json() for joint in ("revolute", "prismatic")}
            for n in names}


def make_header(agent: str, agent_kwargs: dict, suite, limit: int | None, env_overrides: dict | None = None) -> dict:
    """The result file's first line: what ran, on what, where (a Ray cluster's numerics are this machine's).

    ``env_overrides`` are env kwargs set over every episode's (``aae leaderboard run --joint-physics``): such a file
    is a variant of the suite, not one of its results.
    """
    import baselines

    env_overrides = {} if env_overrides is None else env_overrides
    episodes = [episode_kwargs(e, env_overrides) for e in suite.run_specs(limit)]
    return dict(format=RESULT_FORMAT, agent=agent, agent_version=baselines.agent_version(agent),
                agent_kwargs=agent_kwargs, suite=suite.name, suite_version=suite.version, suite_hash=suite.hash,
                limit=limit, env_overrides=env_overrides,
                joint_physics=joint_physics_record(episodes), packages=package_versions(PACKAGES), commit=_git_commit(),
                machine=dict(node=platform.node(), system=platform.system(), machine=platform.machine(),
                             cpus=os.cpu_count(), python=platform.python_version()),
                numerics=worker_numerics(), started=datetime.now(timezone.utc).isoformat(timespec="seconds"))


def read_result_file(path: str | Path) -> tuple[dict, list[EpisodeOutcome]]:
    """(header, episode lines) of a result file; a last line cut off mid-write is ignored."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no such result file (aae leaderboard run writes them)")
    text = Path(path).read_text()
    lines = text.split("\n")
    complete = lines[:-1]  # after the last newline: empty, or a cut-off line
    if not complete:
        raise ValueError(f"{path}: no header line")
    try:
        header = json.loads(complete[0])["header"]
        lines = [json.loads(line)["episode"] for line in complete[1:]]
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"{path}: not a leaderboard result file ({error})") from error
    schema = header.get("format") if header.get("format") in READABLE_FORMATS else RESULT_FORMAT  # validate says which
    try:
        return header, [EpisodeOutcome.from_json(line, schema) for line in lines]
    except (ValueError, TypeError) as error:
        raise ValueError(f"{path}: {error}") from error


def _write_atomically(path: Path, text: str) -> None:
    scratch = path.with_name(path.name + ".tmp")
    scratch.write_text(text)
    os.replace(scratch, path)


HEADER_DEFAULTS = dict(suite_version=1, env_overrides={})
"""What a header written before a field existed meant by its absence."""


def _open_result_file(path: Path, header: dict) -> set[str]:
    """Create the file with ``header``, or check it belongs to the same run; returns the finished episode ids.

    For an existing file, a cut-off last line is dropped. A run resumed under other numerics than its header's
    (another CPU, other code paths) adds them to the header's ``resumed_numerics``.
    """
    if not path.exists() or path.stat().st_size == 0:
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_atomically(path, json.dumps(dict(header=header)) + "\n")
        return set()
    found, episodes = read_result_file(path)
    # another version of the agent is another agent: its episodes are not this run's
    for key in ("agent", "agent_version", "agent_kwargs", "suite", "suite_version", "suite_hash", "env_overrides"):
        if found.get(key, HEADER_DEFAULTS.get(key)) != header[key]:
            raise ValueError(f"{path} holds a run with {key}={found[key]!r}, not {header[key]!r}; use another --out")
    text = path.read_text()
    whole = text[: text.rfind("\n") + 1]  # without a line a kill cut off
    longer = found["limit"] is not None and (header["limit"] is None or header["limit"] > found["limit"])
    known = [found.get("numerics"), *found.get("resumed_numerics", [])]
    if longer or header["numerics"] not in known:
        # a longer run of the same suite widens the recorded limit; other numerics are added (rewritten whole)
        found["limit"] = header["limit"] if longer else found["limit"]
        if header["numerics"] not in known:
            found["resumed_numerics"] = [*found.get("resumed_numerics", []), header["numerics"]]
        _write_atomically(path, json.dumps(dict(header=found)) + "\n" + whole.split("\n", 1)[1])
    elif whole != text:
        with open(path, "r+") as handle:
            handle.truncate(len(whole.encode()))
    return {e.id for e in episodes}


def _append(path: Path, line: EpisodeOutcome) -> None:
    with open(path, "a") as handle:
        handle.write(json.dumps(dict(episode=line.to_json())) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


# ---------------------------------------------------------------------------- backends


def _worker(connection, episode, agent: str, agent_kwargs: dict) -> None:
    while (spec := connection.recv()) is not None:
        connection.send(episode(spec, agent, agent_kwargs))


def _run_local(todo: list[dict], agent: str, agent_kwargs: dict, workers: int, record,
               episode=run_episode_spec) -> None:
    """Episodes (``episode(spec, agent, agent_kwargs)``, a module-level function) in ``workers`` spawned processes.

    Each process is fed one spec at a time; a dead worker's episode is recorded failed and a new worker takes its
    place.
    """
    context = multiprocessing.get_context("spawn")
    queue, running = list(reversed(todo)), {}  # connection -> (process, spec or None)

    def start():
        parent, child = context.Pipe()
        process = context.Process(target=_worker, args=(child, episode, agent, agent_kwargs), daemon=True)
        process.start()
        child.close()
        running[parent] = (process, None)

    for _ in range(min(workers, len(todo))):
        start()
    try:
        while running:
            for connection, (process, spec) in list(running.items()):
                if spec is None:
                    if queue:
                        spec = queue.pop()
                        connection.send(spec)
                        running[connection] = (process, spec)
                    else:
                        connection.send(None)
                        process.join()
                        del running[connection]
            if not running:
                break
            ready = wait([c for c in running] + [p.sentinel for p, _ in running.values()])
            for connection, (process, spec) in list(running.items()):
                if connection in ready and connection.poll():
                    try:
                        line = connection.recv()
                    except EOFError:  # the worker died: its sentinel says so, on this pass or a later one
                        line = None
                    if line is not None:
                        record(line)
                        running[connection] = (process, None)
                        continue
                if process.sentinel in ready and not process.is_alive():
                    process.join()
                    if spec is not None:
                        record(_failed(spec, f"worker crashed (exit code {process.exitcode})"))
                    del running[connection]
                    if queue:
                        start()
    finally:
        for process, _ in running.values():
            process.kill()


def _ray_episode(spec: dict, agent: str, agent_kwargs: dict) -> EpisodeOutcome:
    return run_episode_spec(spec, agent, agent_kwargs)


def _run_ray(todo: list[dict], agent: str, agent_kwargs: dict, workers: int, record) -> None:
    """Episodes as Ray tasks, at most ``workers`` in flight.

    A task that errors or whose worker dies is recorded failed.
    """
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("--backend ray needs Ray: pip install 'agent-aware-envs[ray]'") from error
    started_here = not ray.is_initialized()
    if started_here:
        if os.environ.get("RAY_ADDRESS"):
            ray.init(address=os.environ["RAY_ADDRESS"])
        else:
            # Ray nices its workers (15) by default; here they are the work, at the priority local workers have
            os.environ.setdefault("RAY_worker_niceness", "0")
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1, max_retries=0)(_ray_episode)
    queue, pending = list(reversed(todo)), {}
    try:
        while queue or pending:
            while queue and len(pending) < workers:
                spec = queue.pop()
                pending[task.remote(spec, agent, agent_kwargs)] = spec
            done, _ = ray.wait(list(pending), num_returns=1)
            for reference in done:
                spec = pending.pop(reference)
                try:
                    record(ray.get(reference))
                except Exception as error:  # task or worker failure: this episode fails, the run goes on
                    record(_failed(spec, f"ray: {type(error).__name__}: {str(error).splitlines()[0]}"))
    finally:
        if started_here:
            ray.shutdown()


BACKENDS = {"local": _run_local, "ray": _run_ray}


def run_suite(agent: str, suite_name: str, limit: int | None = None, workers: int = 1, backend: str = "local",
              out: str | Path = RUN_DIR, agent_kwargs: dict | None = None, quiet: bool = False,
              env_overrides: dict | None = None, suite_version: int | None = None) -> Path:
    """Run ``agent`` on the first ``limit`` episodes of suite ``suite_name`` into ``out/SUITE/AGENT.jsonl``.

    ``env_overrides`` (e.g. ``{"joint_physics": "paper"}``) are set over every episode's env kwargs and recorded in
    the header; ``suite_version`` picks an older version of the suite (default: the current). The episodes that
    file already holds are skipped; returns its path.
    """
    import baselines

    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {sorted(BACKENDS)}")
    if workers < 1:
        raise ValueError(f"workers must be positive, got {workers}")
    if agent not in baselines.list_agents():
        raise ValueError(f"unknown agent {agent!r}; valid agents: {baselines.list_agents()}")
    agent_kwargs = {} if agent_kwargs is None else agent_kwargs
    env_overrides = {} if env_overrides is None else env_overrides
    if "joint_physics" in env_overrides:
        from agent_aware_envs.objects.physics import preset

        preset(env_overrides["joint_physics"])  # a bad name fails here, naming the valid ones
    suite = load_suite(suite_name, version=suite_version)
    path = Path(out) / suite.name / f"{agent}.jsonl"
    finished = _open_result_file(path, make_header(agent, agent_kwargs, suite, limit, env_overrides))
    todo = [episode_kwargs(spec, env_overrides) for spec in suite.run_specs(limit) if spec["id"] not in finished]
    from tqdm import tqdm

    with tqdm(total=len(suite.limited(limit)), initial=len(suite.limited(limit)) - len(todo), disable=quiet,
              desc=f"{agent} on {suite.name}", unit="episode") as progress:
        def record(line: EpisodeOutcome) -> None:
            _append(path, line)
            progress.update(1)

        BACKENDS[backend](todo, agent, agent_kwargs, workers, record)
    return path


def outcomes(episodes: list[EpisodeOutcome]) -> dict[str, dict]:
    """Episode id -> the fields that depend on the episode alone (for comparing runs)."""
    return {e.id: e.outcome for e in episodes}
