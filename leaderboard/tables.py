"""The paper's tables, filled from result files, with 95% Wilson intervals and the paper's numbers beside.

Every number here is computed from result lines; the paper's reported numbers are the
constants below. A table is built per suite (:func:`suite_table`) and printed as text,
Markdown (the README) or HTML (``aae leaderboard html``, with bar plots).
"""

from __future__ import annotations

import dataclasses
import html
import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agent_aware_envs.protocols import TASKS
from agent_aware_envs.reports import text_table
from leaderboard.outcome import EpisodeOutcome
from leaderboard.results import COMMITTED_DIR, UNDER_WAY_DIR, results_dir, validate, wilson_interval
from leaderboard.runner import RUN_DIR
from leaderboard.suites import SUITE_VERSION, load_suite, suite_versions

PAPER_NAMES = {"random": "Random", "ee_aware": "EE-aware", "ee_aware_ik": "EE-aware + IK check",
               "ee_aware_ik_collision": "EE-aware + IK + collision check", "agent_aware": "Agent-aware",
               "vat_mart": "VAT-Mart"}
"""Our agent names -> the paper's row names."""

PAPER_TABLE1 = {  # task -> paper row -> (sample success rate, sample reach rate), %
    "open": {"Random": (15.5, 68.5), "EE-aware": (91.9, 99.8), "Agent-aware": (92.1, 99.9)},
    "close": {"Random": (21.0, 61.5), "EE-aware": (38.5, 54.2), "EE-aware + IK check": (51.7, 65.0),
              "EE-aware + IK + collision check": (59.5, 76.6), "Agent-aware": (76.1, 92.0)},
}
PAPER_TABLE2 = {  # (paper row, closed loop) -> (open, close) task success rate, %
    ("Agent-aware", True): (88.6, 88.6), ("EE-aware", True): (76.6, 64.3),
    ("Agent-aware", False): (83.6, 69.2), ("EE-aware", False): (64.7, 44.1),
}
TABLE3_COLUMNS = (("close", "revolute", "close door"), ("open", "revolute", "open door"),
                  ("close", "prismatic", "close drawer"), ("open", "prismatic", "open drawer"))
PAPER_TABLE3 = {  # (paper row, closed loop) -> the four columns, %
    ("VAT-Mart", False): (36.5, 14.3, 38.3, 31.1),  # one trajectory, never re-planned: this suite's fixed pose
    ("Agent-aware", False): (44.0, 49.0, 68.0, 46.5),
    ("Agent-aware", True): (65.8, 66.7, 80.5, 59.1),
}
PAPER_TABLE4 = {  # task -> (task success %, time s mean, std, interactions mean, std, motions mean, std); sim rows
    "open": (100.0, 50.0, 52.0, 2.0, 1.6, 1.0, 0.2),
    "close": (93.0, 39.0, 29.0, 1.9, 1.2, 1.2, 0.5),
}


@dataclass
class Bar:
    """One measured rate for the plots, with the paper's number for the same cell.

    It holds its group (e.g. the task), series (the row), rate and interval, and the paper's number (nan when it has
    none).
    """

    group: str
    series: str
    rate: float
    low: float
    high: float
    paper: float = math.nan


@dataclass
class Table:
    """A filled table: title, header, rows of text cells, and the rates behind them."""

    title: str
    header: list[str]
    rows: list[list[str]]
    bars: list[Bar] = field(default_factory=list)

    def text(self) -> str:
        """The table as aligned plain text under its title."""
        return text_table(self.header, self.rows, self.title)

    def markdown(self) -> str:
        """The table in Markdown, under its title in bold."""
        lines = [f"**{self.title}**", "", "| " + " | ".join(self.header) + " |", "|" + "---|" * len(self.header)]
        lines += ["| " + " | ".join(r) + " |" for r in self.rows]
        return "\n".join(lines)

    def html(self) -> str:
        """The table as an HTML ``<table>`` under an ``<h2>`` title, text escaped."""
        head = "".join(f"<th>{html.escape(h)}</th>" for h in self.header)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in self.rows)
        return f"<h2>{html.escape(self.title)}</h2>\n<table><tr>{head}</tr>{body}</table>"


@dataclass
class ResultSet:
    """One validated result file joined with its suite: ``label`` names it in tables."""

    label: str
    header: dict
    episodes: list[EpisodeOutcome]
    specs: dict

    @property
    def agent(self) -> str:
        """The agent named in the result file's header."""
        return self.header["agent"]

    def select(self, **where) -> list[EpisodeOutcome]:
        """Episodes whose spec matches every ``where`` field (task, closed_loop, joint_type, ...)."""
        return [e for e in self.episodes if all(getattr(self.specs[e.id], k) == v for k, v in where.items())]


def _rate(k: int, trials: int) -> str:
    if trials == 0:
        return "-"
    low, high = wilson_interval(k, trials)
    return f"{100 * k / trials:.1f}% [{100 * low:.1f}, {100 * high:.1f}]"


def successes(episodes: list[EpisodeOutcome]) -> tuple[int, int]:
    """(task successes, episodes)."""
    return sum(bool(e.success) for e in episodes), len(episodes)


def table_one_successes(episodes: list[EpisodeOutcome]) -> tuple[int, int]:
    """(Table I's sample successes, episodes): the pose was reached and the object moved >= 5 deg toward the target.

    The env's ``sample`` success alone also counts a door the robot knocked while still reaching.
    """
    return sum(bool(e.success) and any(e.reached or []) for e in episodes), len(episodes)


def _reaches(episodes: list[EpisodeOutcome]) -> tuple[int, int]:
    reached = [r for e in episodes for r in e.reached or []]
    return sum(reached), len(reached)


def _bar(group: str, series: str, counts: tuple[int, int], paper: float = math.nan) -> Bar:
    k, n = counts
    low, high = wilson_interval(k, n)
    return Bar(group, series, k / n if n else math.nan, low, high, paper / 100 if not math.isnan(paper) else paper)


def _paper(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}%"


def _mean_std(values: list[float]) -> str:
    return f"{np.mean(values):.1f} ± {np.std(values):.1f}" if values else "-"


def _overall(title: str):
    """A builder of one row per agent over all of a suite's episodes: success, reach rate, errors, simulated time."""

    def build(sets: list[ResultSet]) -> Table:
        rows, bars = [], []
        for s in sets:
            k, n = successes(s.episodes)
            reached = _reaches(s.episodes)
            errors = sum(e.error is not None for e in s.episodes)
            rows.append([s.label, _rate(k, n), _rate(*reached), str(errors), str(n),
                         _mean_std([e.sim_s for e in s.episodes if e.sim_s is not None])])
            bars.append(_bar("all", s.label, (k, n)))
        return Table(title, ["agent", "success", "reach rate", "errors", "episodes", "sim time (s)"], rows, bars)

    return build


def _table1(sets: list[ResultSet]) -> Table:
    """One row per agent: per task, its sample success and reach rates, each beside the paper's.

    The paper's rows that no result matches come at the end.
    """
    header = ["agent"] + [h for task in TASKS for label in ("s. success r.", "s. reach r.")
                          for h in (f"{task} {label}", f"paper {task} {label}")]
    rows, bars, shown = [], [], set()
    for s in sets:
        name = PAPER_NAMES.get(s.agent)
        shown.add(name)
        cells = []
        for task in TASKS:
            episodes, reported = s.select(task=task), PAPER_TABLE1[task].get(name)
            counts = table_one_successes(episodes)
            cells += [f"{_rate(*counts)} (n={counts[1]})", _paper(reported and reported[0]),
                      _rate(*_reaches(episodes)), _paper(reported and reported[1])]
            bars.append(_bar(task, s.label, counts, reported[0] if reported else math.nan))
        rows.append([s.label, *cells])
    for name in dict.fromkeys(name for task in TASKS for name in PAPER_TABLE1[task]):
        if name not in shown:
            reported = [PAPER_TABLE1[task].get(name) for task in TASKS]
            rows.append([f"(paper) {name}",
                         *[c for r in reported for c in ("-", _paper(r and r[0]), "-", _paper(r and r[1]))]])
    return Table("Table I: sample success rate (pose reached, object moved >= 5 deg toward the target) and sample "
                 "reach rate (full robot, one interaction per episode)", header, rows, bars)


def _mode(closed: bool) -> str:
    return "closed loop" if closed else "fixed pose"


def _by_mode(title: str, sets: list[ResultSet], columns: list[tuple[str, dict]], paper: dict) -> Table:
    """Task success per (mode, agent) row, one column per cell (label, spec fields it selects).

    The paper's ``paper[(row name, closed loop)]`` stands beside each; the paper's rows that no result
    matches come at the end.
    """
    header = ["mode", "agent"] + [h for label, _ in columns for h in (label, f"paper {label}")]
    rows, bars, shown = [], [], set()
    for closed in (True, False):
        for s in sets:
            name = PAPER_NAMES.get(s.agent)
            key = (name, closed)
            reported = paper.get(key)
            shown.add(key)
            cells = []
            for i, (label, where) in enumerate(columns):
                counts = successes(s.select(closed_loop=closed, **where))
                cells += [f"{_rate(*counts)} (n={counts[1]})", _paper(reported and reported[i])]
                bars.append(_bar(f"{label}, {_mode(closed)}", s.label, counts, reported[i] if reported else math.nan))
            rows.append([_mode(closed), s.label, *cells])
    rows += [[_mode(closed), f"(paper) {name}", *[c for v in values for c in ("-", _paper(v))]]
             for (name, closed), values in paper.items() if (name, closed) not in shown]
    return Table(title, header, rows, bars)


def _table2(sets: list[ResultSet]) -> Table:
    return _by_mode("Table II: task success rate, fully open and fully close (ovens and dishwashers)", sets,
                    [("OPEN", dict(task="open")), ("CLOSE", dict(task="close"))], PAPER_TABLE2)


def _table3(sets: list[ResultSet]) -> Table:
    return _by_mode("Table III: task success rate on unseen categories (VAT-Mart protocol: within 15% of the task)",
                    sets, [(label, dict(task=task, joint_type=joint)) for task, joint, label in TABLE3_COLUMNS],
                    PAPER_TABLE3)


def _table4(sets: list[ResultSet]) -> Table:
    """One row per agent: per task, the task success rate, then time, interactions and motions over its successes.

    The paper reports the interactions and motions "needed to complete a task", so the means (± standard deviation)
    are taken over the successful episodes. The paper's simulation row comes last.
    """
    header, rows, bars = ["agent"], [], []
    for task in TASKS:
        header += [f"{task.upper()} task s. r.", "time (s)", "n. int.", "n. mot."]
    for s in sets:
        row = [s.label]
        for task in TASKS:
            episodes = s.select(task=task)
            counts = successes(episodes)
            done = [e for e in episodes if e.success]
            row += [f"{_rate(*counts)} (n={counts[1]})",
                    *(_mean_std([getattr(e, key) for e in done if getattr(e, key) is not None])
                      for key in ("sim_s", "interactions", "motions"))]
            reported = PAPER_TABLE4[task][0] if PAPER_NAMES.get(s.agent) == "Agent-aware" else math.nan
            bars.append(_bar(task, s.label, counts, reported))
        rows.append(row)
    paper = ["(paper) Agent-aware, sim"]
    for task in TASKS:
        rate, time_mean, time_std, int_mean, int_std, mot_mean, mot_std = PAPER_TABLE4[task]
        paper += [f"{rate:.0f}%", f"{time_mean:.0f} ± {time_std:.0f}", f"{int_mean:.1f} ± {int_std:.1f}",
                  f"{mot_mean:.1f} ± {mot_std:.1f}"]
    rows.append(paper)
    return Table("Table IV: fully open and fully close an oven (closed loop): task success rate; over the successes, "
                 "time, interactions, motions", header, rows, bars)


BUILDERS = {"smoke": _overall("smoke: every task id once (sample protocol, 12 s cap)"), "paper-table1": _table1,
            "paper-table2": _table2, "paper-table3": _table3, "paper-table4": _table4,
            "behaviour": _overall("behaviour: four objects of every category and task (full protocol, closed loop)")}


def load_results(suite_name: str, directories: list[tuple[str, Path]] | None = None,
                 complete: bool = False, version: int | None = None) -> list[ResultSet]:
    """Every result file of ``suite_name`` (its current version, or ``version``) under ``directories``, as result sets.

    ``directories`` are (label, folder) pairs; default: the committed results, the committed runs under way, then
    this checkout's runs (an older version's in their ``vN/`` folders). A run under way is labelled with its progress
    (refused with ``complete``), an invalid file raises.
    """
    if directories is None:
        directories = [("committed", COMMITTED_DIR), ("under way", UNDER_WAY_DIR), ("yours", RUN_DIR)]
    suite = load_suite(suite_name, version=version)
    specs = {e.id: e for e in suite.episodes}
    sets = []
    for label, directory in directories:
        for path in sorted((results_dir(suite.version, Path(directory)) / suite.name).glob("*.jsonl")):
            header, episodes = validate(path, complete)
            wanted = len(suite.limited(header["limit"]))
            limit = f", first {header['limit']}" if header["limit"] else ""
            done = "" if len(episodes) == wanted else f", {len(episodes)} of {wanted} done"
            version = header["agent_version"]
            version = f"v{version}" if version.isdigit() else version  # an entry-point agent's is its distribution's
            sets.append(ResultSet(f"{header['agent']} {version} ({label}{limit}{done})", header, episodes, specs))
    return sets


def suite_table(suite_name: str, directories: list[tuple[str, Path]] | None = None,
                version: int | None = None) -> Table:
    """The filled table of ``suite_name`` (its current version, or ``version``; see :func:`load_results`)."""
    if suite_name not in BUILDERS:
        raise ValueError(f"unknown suite {suite_name!r}; valid suites: {sorted(BUILDERS)}")
    return _versioned(BUILDERS[suite_name](load_results(suite_name, directories, version=version)),
                      load_suite(suite_name, version=version))


def _versioned(table: Table, suite) -> Table:
    """``table`` titled with its suite's version and joint physics."""
    return dataclasses.replace(table,
                               title=f"{table.title} (suite v{suite.version}: joint physics {suite.joint_physics})")


def _plot(table: Table, path: Path) -> Path:
    """Grouped bars of the table's measured rates with their intervals; the paper's numbers as black ticks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = list(dict.fromkeys(b.group for b in table.bars))
    series = list(dict.fromkeys(b.series for b in table.bars))
    width = 0.8 / max(len(series), 1)
    figure, axes = plt.subplots(figsize=(max(6.0, 1.6 * len(groups) * max(len(series), 1) * 0.6), 4))
    for j, name in enumerate(series):
        for bar in (b for b in table.bars if b.series == name):
            x = groups.index(bar.group) + (j - (len(series) - 1) / 2) * width
            if not math.isnan(bar.rate):
                axes.bar(x, bar.rate, width * 0.9, color=f"C{j}", label=name if groups.index(bar.group) == 0 else None,
                         yerr=[[bar.rate - bar.low], [bar.high - bar.rate]], capsize=3)
            if not math.isnan(bar.paper):
                axes.plot([x - width * 0.45, x + width * 0.45], [bar.paper] * 2, color="black", linewidth=2)
    axes.set_xticks(range(len(groups)), groups, rotation=15)
    axes.set_ylim(0, 1.05)
    axes.set_ylabel("success rate (95% Wilson interval); black: paper")
    axes.set_title(textwrap.fill(table.title, 110), fontsize=9)  # a long title is wrapped, not cut at the edges
    handles, labels = axes.get_legend_handles_labels()
    if handles:
        axes.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def plot_name(suite_name: str, version: int) -> str:
    """The page's file name of a suite version's plot."""
    return f"{suite_name}.png" if version == SUITE_VERSION else f"{suite_name}-v{version}.png"


def write_html(out: str | Path, directories: list[tuple[str, Path]] | None = None) -> Path:
    """A static page ``out/index.html``: every suite's table and a bar plot (PNG) of its rates.

    Each suite's current version comes first, then each older version that has results.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>agent-aware-envs leaderboard</title>",
             "<style>body{font-family:sans-serif}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
             "padding:2px 6px}</style></head><body><h1>agent-aware-envs leaderboard</h1>"]
    for name in BUILDERS:
        for version in reversed(suite_versions()):
            table, suite = suite_table(name, directories, version), load_suite(name, version=version)
            if version != SUITE_VERSION and not table.bars:
                continue
            parts.append(table.html())
            parts.append(f"<p>suite <code>{name}</code> v{version}: {html.escape(suite.description)}; hash "
                         f"<code>{suite.hash[:12]}</code></p>")
            if table.bars:
                image = _plot(table, out / plot_name(name, version))
                parts.append(f"<img src='{image.name}' alt='{name} v{version} rates'>")
    parts.append("</body></html>")
    page = out / "index.html"
    page.write_text("\n".join(parts))
    return page


README_START, README_END = "<!-- leaderboard-table:start -->", "<!-- leaderboard-table:end -->"


def readme_section() -> str:
    """The README's leaderboard tables, the paper's, from the committed results only.

    Each table is of the newest suite version that has any.
    """
    blocks = ["Generated by `aae leaderboard readme` from `leaderboard/results/` (numbers measured here; 95% Wilson "
              "intervals in brackets; the paper's numbers beside). The other suites: `aae leaderboard table --suite "
              "smoke` (or `behaviour`); an older version's: `--version N`."]
    for name in (name for name in BUILDERS if name.startswith("paper-")):  # the paper's tables
        for version in reversed(suite_versions()):
            sets = load_results(name, [("committed", COMMITTED_DIR)], complete=True, version=version)  # whole runs
            if sets:
                blocks.append(_versioned(BUILDERS[name](sets), load_suite(name, version=version)).markdown())
                break
    return "\n\n".join(blocks)


def update_readme(path: str | Path) -> bool:
    """Rewrite the README's section between the leaderboard markers; returns whether it changed."""
    path = Path(path)
    text = path.read_text()
    if README_START not in text or README_END not in text:
        raise ValueError(f"{path} lacks the markers {README_START} ... {README_END}")
    head, rest = text.split(README_START, 1)
    _, tail = rest.split(README_END, 1)
    new = f"{head}{README_START}\n{readme_section()}\n{README_END}{tail}"
    path.write_text(new)
    return new != text
