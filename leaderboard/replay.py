"""Rerun episodes of a result file on this machine and compare each with its recorded line.

Per episode the verdict is ``identical`` (every field that depends on the episode alone,
:data:`~leaderboard.outcome.OUTCOME_KEYS`, is the same to the last digit), ``same outcome`` (success or failure as
recorded; the time, the final value or the reason for stopping may differ) or ``different``. The file's header says
what ran it: its commit, and from format 2 on the CPU and the code path each numeric library took
(:mod:`agent_aware_envs.numerics`); a replay runs the agent of this checkout, which must have the file's agent version.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from agent_aware_envs.numerics import Numerics, numerics
from leaderboard.outcome import EpisodeOutcome
from leaderboard.runner import _git_commit, _run_local, episode_kwargs, outcomes, read_result_file
from leaderboard.suites import load_suite

VERDICTS = ("identical", "same outcome", "different")


@dataclass(frozen=True)
class Replayed:
    """One episode run again: its id, the verdict (one of :data:`VERDICTS`), and the two outcomes."""

    id: str
    verdict: str
    recorded: dict
    replayed: dict


def verdict(recorded: dict, replayed: dict) -> str:
    """How a replayed outcome (:func:`~leaderboard.runner.outcomes` values) compares with the recorded one."""
    if recorded == replayed:
        return "identical"
    if recorded.get("success") == replayed.get("success"):
        return "same outcome"
    return "different"


def replay(path: str | Path, episodes: int, workers: int = 1, on_episode=None) -> tuple[dict, list[Replayed]]:
    """Rerun the first ``episodes`` episodes of the suite recorded in ``path`` with ``workers`` processes.

    Returns (the file's header, the episodes in the suite's order). ``on_episode`` is called with each
    :class:`Replayed` as it finishes.
    """
    import baselines

    header, lines = read_result_file(path)
    agent = header["agent"]
    if agent not in baselines.list_agents():
        raise ValueError(f"{path}: agent {agent!r} is not registered here; registered: {baselines.list_agents()}")
    if baselines.agent_version(agent) != header["agent_version"]:
        raise ValueError(f"{path} holds {agent} v{header['agent_version']}, this checkout has "
                         f"v{baselines.agent_version(agent)}: a replay would run another agent")
    if episodes < 1:
        raise ValueError(f"--episodes must be positive, got {episodes}")
    recorded = outcomes(lines)
    specs = {spec["id"]: spec
             for spec in load_suite(header["suite"], version=header.get("suite_version", 1)).run_specs()}
    chosen = [episode_id for episode_id in specs if episode_id in recorded][:episodes]
    done: dict[str, Replayed] = {}

    def record(line: EpisodeOutcome) -> None:
        again = line.outcome
        done[line.id] = Replayed(line.id, verdict(recorded[line.id], again), recorded[line.id], again)
        if on_episode is not None:
            on_episode(done[line.id])

    _run_local([episode_kwargs(specs[i], header.get("env_overrides", {})) for i in chosen], agent,
               header["agent_kwargs"], workers, record)
    return header, [done[i] for i in chosen]


def provenance_line(header: dict) -> str:
    """What ran a result file, from its header: commit, machine, and its numerics where recorded."""
    machine = header.get("machine", {})
    where = f"{machine.get('node', '?')}, {machine.get('cpus', '?')} CPUs"
    numerics = header.get("numerics")
    paths = Numerics.from_json(numerics).summary() if numerics else "CPU and code paths not recorded (a format 1 file)"
    return f"commit {str(header.get('commit'))[:12]} on {where}: {paths}"


def this_checkout_line() -> str:
    """The commit and numerics of this process."""
    return f"commit {str(_git_commit())[:12]} here: {numerics().summary()}"
