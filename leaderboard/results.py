"""Result files: validation, and rates with 95% Wilson intervals.

A result file (see :mod:`leaderboard.runner`) is valid when its header names a suite
whose committed hash it carries, and its episodes are exactly the suite's first
``limit`` episodes (all, without a limit), each once and well formed.
"""

from __future__ import annotations

import math
from pathlib import Path

from leaderboard.outcome import EpisodeOutcome
from leaderboard.runner import READABLE_FORMATS, read_result_file
from leaderboard.suites import SUITE_VERSION, load_suite

COMMITTED_DIR = Path(__file__).with_name("results")
"""The committed results: ``leaderboard/results/SUITE/AGENT.jsonl``, whole runs of the suites' current version (an
older version's in ``vN/SUITE/``, :func:`results_dir`)."""
UNDER_WAY_DIR = Path(__file__).with_name("under_way")
"""Committed runs still going (``aae leaderboard run --out leaderboard/under_way``): committed as they grow, so that
a run ended on one machine resumes on another; a finished file moves to :data:`COMMITTED_DIR`."""

def results_dir(version: int | None = None, base: Path = COMMITTED_DIR) -> Path:
    """Where the committed results of suite version ``version`` (default: the current) live under ``base``."""
    return base if version in (None, SUITE_VERSION) else base / f"v{version}"


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval (low, high) of a binomial rate (95% for the default z).

    Without trials it is (nan, nan). It always holds the rate itself: at no or all successes, rounding would
    otherwise leave a bound a hair inside the rate, and a plot of it a negative error bar.
    """
    if trials == 0:
        return math.nan, math.nan
    rate = successes / trials
    centre = (rate + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return max(0.0, min(rate, centre - half)), min(1.0, max(rate, centre + half))


def validate(path: str | Path, complete: bool = True) -> tuple[dict, list[EpisodeOutcome]]:
    """Check the result file at ``path`` (see the module docstring); returns (header, episodes).

    Otherwise it raises ValueError naming every problem found. ``complete=False`` accepts a run still under way
    (episodes missing, nothing else wrong).
    """
    header, episodes = read_result_file(path)
    problems = []
    if header.get("format") not in READABLE_FORMATS:
        problems.append(f"format {header.get('format')!r}, expected one of {list(READABLE_FORMATS)}")
    if header.get("env_overrides"):
        problems.append(f"run with env overrides {header['env_overrides']}: "
                        "a variant of the suite, not one of its results")
    suite = load_suite(header["suite"], version=header.get("suite_version", 1))
    if header.get("suite_hash") != suite.hash:
        problems.append(f"suite hash {header.get('suite_hash')!r} differs from the committed {header['suite']} "
                        f"suite's {suite.hash!r}")
    expected = [e.id for e in suite.limited(header.get("limit"))]
    seen: dict[str, int] = {}
    for episode in episodes:  # each well formed, or read_result_file said which is not
        seen[episode.id] = seen.get(episode.id, 0) + 1
    duplicates = sorted(i for i, n in seen.items() if n > 1)
    missing = [i for i in expected if i not in seen]
    foreign = sorted(i for i in seen if i not in set(expected))
    if duplicates:
        problems.append(f"{len(duplicates)} duplicate episodes: {duplicates[:5]}")
    if missing and complete:
        problems.append(f"{len(missing)} missing episodes: {missing[:5]}")
    if foreign:
        problems.append(f"{len(foreign)} episodes not in the suite's first {len(expected)}: {foreign[:5]}")
    if problems:
        raise ValueError(f"{path}: " + "; ".join(problems))
    return header, episodes
