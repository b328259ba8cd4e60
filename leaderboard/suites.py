"""Frozen episode suites: what every agent on the leaderboard is run on.

A suite is a JSON file in ``leaderboard/suites/``: a name, a description, the
SHA-256 of its episodes (canonical JSON) and the episodes themselves. One episode
spec names the env id, its kwargs, the seed, whether the controller may ask for new
poses (closed loop) or keeps its first (fixed pose), an optional cap on simulated
time, and the cell of the paper's table it counts toward (task, category, joint type).

The files are written by :func:`write_suites` (``python -m leaderboard.suites``) from
the generators below, which are deterministic; a test holds the committed files to
them. Episodes are interleaved over a suite's table cells, so its first N episodes
(``--limit N``) are an even subset. Seeds start at 1 000 000: the training data
(``aae collect``, seeds from 0) never builds these objects.

Suites are versioned (:data:`SUITE_VERSION`): a change to what an episode simulates
makes a new version, and the older versions stay, with their results, under
``suites/vN/`` (and ``results/vN/``), so that no result file is read against
episodes it did not run. Every episode of the current version names its joint
physics in its env kwargs; a version-1 episode ran under
:data:`LEGACY_ENV_KWARGS` (the envs' default then), which running it again adds.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

from agent_aware_envs.objects.physics import DEFAULT_JOINT_PHYSICS
from agent_aware_envs.objects.procedural import CATEGORIES
from agent_aware_envs.protocols import TASKS
from agent_aware_envs.tasks.articulated import procedural_object
from agent_aware_envs.tasks.registration import env_id

SUITE_DIR = Path(__file__).with_name("suites")
"""Where the committed suite files live (the current version; older ones in ``vN/`` below it)."""
SUITE_VERSION = 2
"""The current version: 2 names the joint physics in every episode (:data:`SUITE_JOINT_PHYSICS`) and runs on the
holding friction and the robot's stiffer wrist; 1 ran on a creeping friction and the softer wrist."""
SUITE_JOINT_PHYSICS = DEFAULT_JOINT_PHYSICS
"""The joint physics preset of every current episode: the envs' default, named, so that a later default cannot change
what a suite's episodes simulate."""
LEGACY_ENV_KWARGS = {1: dict(joint_physics="calibrated-balanced")}
"""Per older version, the env kwargs its episodes ran with without naming them (the envs' defaults then)."""

FIRST_SEED = 1_000_000


@dataclass(frozen=True)
class EpisodeSpec:
    """One leaderboard episode.

    Attributes:
        id: unique within its suite, e.g. "paper-table1/00042".
        env_id: the task id; env_kwargs: passed to ``gym.make`` (the protocol among them).
        seed: the env's reset seed (object, start, target) and the controller's.
        closed_loop: the scheduler may ask the agent for new poses (else the first is kept).
        max_time_s: end the episode after this much simulated time (None: the protocol's limit).
        task, category, joint_type: the table cell the episode counts toward.
    """

    id: str
    env_id: str
    env_kwargs: dict
    seed: int
    closed_loop: bool
    max_time_s: float | None
    task: str
    category: str
    joint_type: str


@dataclass(frozen=True)
class Suite:
    """A named, versioned, hashed list of episodes (see the module docstring)."""

    name: str
    description: str
    episodes: tuple[EpisodeSpec, ...]
    version: int = SUITE_VERSION

    @property
    def hash(self) -> str:
        """SHA-256 of the suite's episodes (:func:`episodes_hash`)."""
        return episodes_hash(self.episodes)

    def limited(self, limit: int | None) -> tuple[EpisodeSpec, ...]:
        """The first ``limit`` episodes (all when None)."""
        if limit is not None and limit < 1:
            raise ValueError(f"limit must be positive, got {limit}")
        return self.episodes if limit is None else self.episodes[:limit]

    @property
    def joint_physics(self) -> str:
        """The joint physics preset(s) its episodes run under, comma-separated."""
        return ", ".join(sorted({e["env_kwargs"].get("joint_physics", "the envs' default") for e in self.run_specs()}))

    def run_specs(self, limit: int | None = None) -> list[dict]:
        """The first ``limit`` episodes as dicts, as they are run: an older version's unnamed env kwargs added."""
        legacy = LEGACY_ENV_KWARGS.get(self.version, {})
        return [{**asdict(e), "env_kwargs": {**legacy, **e.env_kwargs}} for e in self.limited(limit)]

    def to_json(self) -> dict:
        """The suite as a JSON-serialisable dict: name, version, description, hash and the episodes as dicts."""
        return dict(name=self.name, version=self.version, description=self.description, hash=self.hash,
                    episodes=[asdict(e) for e in self.episodes])


def episodes_hash(episodes) -> str:
    """SHA-256 of the episodes' canonical JSON (sorted keys, no spaces)."""
    text = json.dumps([asdict(e) for e in episodes], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _interleave(cells: list[list[dict]]) -> list[dict]:
    """Round robin over the cells' episode lists (so any prefix is spread over the cells)."""
    out = []
    for i in range(max(len(c) for c in cells)):
        out += [c[i] for c in cells if i < len(c)]
    return out


def _episodes(name: str, cells: list[list[dict]], protocol: str) -> tuple[EpisodeSpec, ...]:
    return tuple(EpisodeSpec(id=f"{name}/{i:05d}", env_id=env_id(e["task"], e["category"]),
                             env_kwargs=dict(protocol=protocol, joint_physics=SUITE_JOINT_PHYSICS), seed=e["seed"],
                             closed_loop=e["closed_loop"],
                             max_time_s=e.get("max_time_s"), task=e["task"], category=e["category"],
                             joint_type=procedural_object(e["category"], e["seed"]).joint.type)
                 for i, e in enumerate(_interleave(cells)))


class _Seeds:
    """Consecutive seeds from a suite's base, so no two episodes of a suite share an object."""

    def __init__(self, base: int):
        self.next = base

    def __call__(self) -> int:
        self.next += 1
        return self.next - 1


def _by_category(task: str, categories: tuple[str, ...], count: int, seeds: _Seeds, **fields) -> list[dict]:
    return [dict(task=task, category=categories[i % len(categories)], seed=seeds(), **fields) for i in range(count)]


def smoke() -> Suite:
    """The ``smoke`` suite: every task id once, sample protocol, 12 simulated seconds each."""
    seeds = _Seeds(FIRST_SEED)
    cells = [[dict(task=task, category=category, seed=seeds(), closed_loop=True, max_time_s=12.0)]
             for category in CATEGORIES for task in TASKS]
    return Suite("smoke", "every task id once, sample protocol, 12 simulated seconds each: a quick check that an agent "
                 "runs", _episodes("smoke", cells, "sample"))


def paper_table1() -> Suite:
    """The ``paper-table1`` suite: one interaction per episode, sample protocol, ovens and dishwashers."""
    seeds = _Seeds(FIRST_SEED + 100_000)
    cells = [_by_category(task, ("oven", "dishwasher"), 500, seeds, closed_loop=False) for task in TASKS]
    return Suite("paper-table1", "Table I: one interaction per episode (sample protocol), open and close, ovens and "
                 "dishwashers, 500 episodes per task; sample success and reach rate",
                 _episodes("paper-table1", cells, "sample"))


def paper_table2() -> Suite:
    """The ``paper-table2`` suite: fully open and fully close ovens and dishwashers, closed loop and fixed pose."""
    seeds = _Seeds(FIRST_SEED + 200_000)
    cells = [_by_category(task, ("oven", "dishwasher"), 250, seeds, closed_loop=closed) for closed in (True, False)
             for task in TASKS]
    return Suite("paper-table2", "Table II: fully open (0 -> 90 deg) and fully close, ovens and dishwashers, "
                 "closed loop and fixed pose, 250 episodes per cell (1000 in all); task success rate",
                 _episodes("paper-table2", cells, "full"))


def _vatmart_cell(task: str, joint_type: str, closed: bool, count: int, seeds: _Seeds) -> list[dict]:
    """``count`` episodes on safes, tables and washing machines in turn whose object has ``joint_type``.

    Drawers come from tables only; each episode takes the first seed that builds such an object.
    """
    categories = ("safe", "table", "washing_machine") if joint_type == "revolute" else ("table",)
    out = []
    while len(out) < count:
        category = categories[len(out) % len(categories)]
        seed = seeds()
        while procedural_object(category, seed).joint.type != joint_type:
            seed = seeds()
        out.append(dict(task=task, category=category, seed=seed, closed_loop=closed))
    return out


def paper_table3() -> Suite:
    """The ``paper-table3`` suite: VAT-Mart protocol on safes, tables and washing machines, doors and drawers."""
    seeds = _Seeds(FIRST_SEED + 300_000)
    cells = [_vatmart_cell(task, joint, closed, 100, seeds) for closed in (True, False)
             for joint in ("revolute", "prismatic") for task in ("close", "open")]
    return Suite("paper-table3", "Table III: VAT-Mart protocol on the unseen categories (safe, table, washing "
                 "machine), doors (revolute) and drawers (prismatic), closed loop and fixed pose, 100 episodes per "
                 "cell; task success within 15% of the task", _episodes("paper-table3", cells, "vatmart"))


def paper_table4() -> Suite:
    """The ``paper-table4`` suite: fully open and fully close an oven, closed loop."""
    seeds = _Seeds(FIRST_SEED + 400_000)
    cells = [_by_category(task, ("oven",), 100, seeds, closed_loop=True) for task in TASKS]
    return Suite("paper-table4", "Table IV (simulation rows): fully open and fully close an oven, closed loop, 100 "
                 "episodes per task; task success, time, interactions, motions",
                 _episodes("paper-table4", cells, "full"))


def behaviour() -> Suite:
    """The ``behaviour`` suite: four objects of every category and task, fully opened or closed, closed loop.

    A regression set rather than a table: run the oracle on it before and after a change to the simulator or the
    controller, and compare the episodes' outcomes (``leaderboard.results.compare_outcomes``).
    """
    seeds = _Seeds(FIRST_SEED + 500_000)
    cells = [[dict(task=task, category=category, seed=seeds(), closed_loop=True) for _ in range(4)]
             for category in CATEGORIES for task in TASKS]
    return Suite("behaviour", "a regression set: four objects of every category and task, full protocol, closed loop "
                 "(40 episodes); the oracle's outcomes on it are compared before and after a change to the simulator "
                 "or the controller", _episodes("behaviour", cells, "full"))


GENERATORS = {"smoke": smoke, "paper-table1": paper_table1, "paper-table2": paper_table2,
              "paper-table3": paper_table3, "paper-table4": paper_table4, "behaviour": behaviour}
"""Suite name -> its generator."""


def write_suites(directory: str | Path = SUITE_DIR) -> list[Path]:
    """Generate every suite into ``directory`` (one ``NAME.json`` each); returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, generate in GENERATORS.items():
        path = directory / f"{name}.json"
        suite = generate().to_json()
        # one episode per line: small files, readable diffs
        episodes = ",\n".join(json.dumps(e, sort_keys=True) for e in suite.pop("episodes"))
        head = json.dumps(suite, indent=1)[:-2]
        path.write_text(f'{head},\n "episodes": [\n{episodes}\n]}}\n')
        paths.append(path)
    return paths


def suite_versions(directory: str | Path = SUITE_DIR) -> list[int]:
    """The versions committed under ``directory``: the older ones in ``vN/`` folders, then the current."""
    older = sorted(int(p.name[1:]) for p in Path(directory).glob("v*") if p.is_dir() and p.name[1:].isdigit())
    return [*older, SUITE_VERSION]


def load_suite(name: str, directory: str | Path = SUITE_DIR, version: int | None = None) -> Suite:
    """The committed suite ``name`` (its current version, or ``version``); its recorded hash must match its episodes."""
    version = SUITE_VERSION if version is None else version
    if version not in suite_versions(directory):
        raise ValueError(f"suite {name!r} has no version {version}; versions: {suite_versions(directory)}")
    path = Path(directory) / ("" if version == SUITE_VERSION else f"v{version}") / f"{name}.json"
    if not path.is_file():
        raise ValueError(f"unknown suite {name!r}; valid suites: {sorted(GENERATORS)} (version {version})")
    data = json.loads(path.read_text())
    suite = Suite(data["name"], data["description"], tuple(EpisodeSpec(**e) for e in data["episodes"]),
                  data.get("version", 1))
    if suite.hash != data["hash"]:
        raise ValueError(f"{path}: its episodes do not match its recorded hash (edited by hand?); regenerate it with "
                         "python -m leaderboard.suites")
    return suite


if __name__ == "__main__":
    for written in write_suites():
        print(written)
