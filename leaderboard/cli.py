"""The ``aae leaderboard`` commands.

    aae leaderboard run --agent NAME --suite NAME [--limit N] [--workers N] [--backend local|ray] [--out DIR]
        run an agent on a frozen suite (leaderboard/suites): one JSON line per finished episode in
        DIR/SUITE/AGENT.jsonl (default DIR results/leaderboard); rerun to resume.
    aae leaderboard table --suite NAME [--results DIR ...]
        the paper's table for the suite: measured rates with 95% Wilson intervals, the paper's beside.
    aae leaderboard html --out DIR [--results DIR ...]
        a static page of every table with bar plots.
    aae leaderboard validate FILE [--under-way]
        check a result file: suite hash, episode set, no duplicates or missing episodes (--under-way: missing
        episodes allowed, for a run still going).
    aae leaderboard orderings [--suite NAME ...] [--results DIR ...]
        the paper's orderings (which agent or mode does better) checked link by link: both rates and the 95%
        interval of their difference; holds, fails or unresolved.
    aae leaderboard readme [--readme PATH]
        regenerate the leaderboard tables of PATH (default README.md in the current directory) from the
        committed results (leaderboard/results).
    aae leaderboard replay FILE [--episodes N] [--workers N]
        rerun the first N of the suite's episodes that a result file holds, here: per episode identical, same
        outcome or different, with this machine's CPU and code paths beside the file's.
    aae numerics show | digests [--parts P ...] [--out FILE] | sweep [--parts P ...] [--out FILE] | compare [FILE ...]
        what decides this process's floating-point results; each part's digest (leaderboard/parts.py); the parts
        under each forced code path; this machine's digests against committed ones (leaderboard/digests).

Parsing imports no simulator; each command imports what it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agent_aware_envs.cli import positive_int


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Add ``leaderboard`` and its subcommands to the ``aae`` subcommands."""
    p_board = commands.add_parser("leaderboard", help="run agents on frozen suites; tables, pages, validation")
    board = p_board.add_subparsers(dest="board_command", required=True)
    p_run = board.add_parser("run", help="run an agent on a suite (resumes; one JSON line per episode)")
    p_run.add_argument("--agent", required=True)
    p_run.add_argument("--suite", required=True)
    p_run.add_argument("--limit", type=positive_int, default=None, help="only the suite's first N episodes")
    p_run.add_argument("--workers", type=positive_int, default=1)
    p_run.add_argument("--backend", default="local", choices=["local", "ray"])
    p_run.add_argument("--out", default="results/leaderboard")
    p_run.add_argument("--joint-physics", default=None,
                       help="run every episode under this joint physics preset instead of the suite's (a variant of "
                            "the suite, recorded in the header; not a leaderboard result)")
    p_run.set_defaults(func=run)
    p_table = board.add_parser("table", help="a suite's table: measured numbers beside the paper's")
    p_table.add_argument("--suite", required=True)
    p_table.add_argument("--version", type=int, default=None,
                         help="an older version of the suite (default: the current), with its committed results")
    p_table.add_argument("--results", nargs="+", default=None,
                         help="result folders (default: leaderboard/results, leaderboard/under_way and "
                              "results/leaderboard)")
    p_table.set_defaults(func=table)
    p_html = board.add_parser("html", help="a static page with every table and bar plots")
    p_html.add_argument("--out", required=True)
    p_html.add_argument("--results", nargs="+", default=None)
    p_html.set_defaults(func=html)
    p_validate = board.add_parser("validate", help="check a result file against its suite")
    p_validate.add_argument("file")
    p_validate.add_argument("--under-way", action="store_true",
                            help="a run still going: its episodes so far must be valid, the rest may be missing")
    p_validate.set_defaults(func=validate)
    p_orderings = board.add_parser("orderings", help="the paper's orderings checked on the results, with intervals")
    p_orderings.add_argument("--suite", nargs="+", default=None,
                             help="suites (default: every suite the paper orders agents on)")
    p_orderings.add_argument("--results", nargs="+", default=None,
                             help="result folders (default: leaderboard/results and leaderboard/under_way)")
    p_orderings.add_argument("--version", type=int, default=None,
                             help="an older version of the suites (default: the current), on its results")
    p_orderings.set_defaults(func=orderings)
    p_readme = board.add_parser("readme", help="regenerate a README's leaderboard tables from leaderboard/results")
    p_readme.add_argument("--readme", default="README.md", help="the file to update (default: README.md here)")
    p_readme.set_defaults(func=readme)
    p_replay = board.add_parser("replay", help="rerun a result file's episodes here and compare each with its line")
    p_replay.add_argument("file")
    p_replay.add_argument("--episodes", type=positive_int, default=20,
                          help="the first N of the suite's episodes that the file holds (default 20)")
    p_replay.add_argument("--workers", type=positive_int, default=1)
    p_replay.set_defaults(func=replay)
    _add_numerics_commands(commands)


def _add_numerics_commands(commands: argparse._SubParsersAction) -> None:
    from leaderboard.parts import PARTS

    p_numerics = commands.add_parser("numerics", help="the CPU and code paths that decide the floating-point "
                                                      "results; part-by-part digests")
    numerics = p_numerics.add_subparsers(dest="numerics_command", required=True)
    numerics.add_parser("show", help="the CPU, each numeric library's code path, threads, versions").set_defaults(
        func=show_numerics)
    p_digests = numerics.add_parser("digests", help="run each part and print its digest")
    p_sweep = numerics.add_parser("sweep", help="the parts under each forced code path, each in a new process")
    for parser in (p_digests, p_sweep):
        parser.add_argument("--parts", nargs="+", choices=list(PARTS), default=None, help="default: every part")
        parser.add_argument("--out", default=None, help="write the digests (sweep: the table) to this file too")
    p_digests.add_argument("--arrays", default=None, help=argparse.SUPPRESS)  # the sweep's: each part's arrays
    p_digests.set_defaults(func=digests)
    p_sweep.set_defaults(func=sweep)
    p_time = numerics.add_parser("time", help="each part's median time in this process (aae bench numerics runs it)")
    p_time.add_argument("--parts", nargs="+", choices=list(PARTS), required=True)
    p_time.add_argument("--repeat", type=positive_int, default=3)
    p_time.add_argument("--out", required=True)
    p_time.set_defaults(func=time_parts)
    p_compare = numerics.add_parser("compare", help="this machine's digests against committed ones")
    p_compare.add_argument("files", nargs="*", help="digests files (default: every file in leaderboard/digests)")
    p_compare.set_defaults(func=compare)


def _folders(args: argparse.Namespace) -> list[tuple[str, Path]] | None:
    """The ``--results`` folders as (label, folder) pairs, or None for the defaults."""
    return None if args.results is None else [(Path(r).name, Path(r)) for r in args.results]


def run(args: argparse.Namespace) -> Path:
    """``aae leaderboard run``: run (or resume) the agent on the suite; prints the file's counts."""
    from leaderboard.runner import read_result_file, run_suite

    overrides = {} if args.joint_physics is None else dict(joint_physics=args.joint_physics)
    path = run_suite(args.agent, args.suite, args.limit, args.workers, args.backend, args.out, env_overrides=overrides)
    _, episodes = read_result_file(path)
    successes = sum(bool(e.success) for e in episodes)
    errors = sum(e.error is not None for e in episodes)
    print(f"{path}: {len(episodes)} episodes, {successes} successes, {errors} errors")
    return path


def table(args: argparse.Namespace) -> None:
    """``aae leaderboard table``: print the suite's table."""
    from leaderboard.tables import suite_table

    try:
        print(suite_table(args.suite, _folders(args), args.version).text())
    except ValueError as error:
        raise SystemExit(f"error: {error}") from error


def html(args: argparse.Namespace) -> None:
    """``aae leaderboard html``: write the page; prints its path."""
    from leaderboard.tables import write_html

    print(write_html(args.out, _folders(args)))


def validate(args: argparse.Namespace) -> None:
    """``aae leaderboard validate``: check the file; exits with the reason where it is invalid."""
    from leaderboard.results import validate as validate_file
    from leaderboard.suites import load_suite

    try:
        header, episodes = validate_file(args.file, complete=not args.under_way)
    except ValueError as error:
        raise SystemExit(f"invalid: {error}") from error
    limit = f"first {header['limit']} episodes" if header["limit"] else "all episodes"
    wanted = len(load_suite(header["suite"], version=header.get("suite_version", 1)).limited(header["limit"]))
    done = f" of {wanted} so far" if len(episodes) < wanted else ""
    print(f"{args.file}: valid ({header['agent']} {header['agent_version']} on {header['suite']} "
          f"v{header.get('suite_version', 1)}, {limit}: "
          f"{len(episodes)}{done})")


def orderings(args: argparse.Namespace) -> None:
    """``aae leaderboard orderings``: print each ordering's links and verdicts."""
    from leaderboard.orderings import ORDERINGS, link_text, suite_orderings

    for suite in args.suite or list(ORDERINGS):
        try:
            checked = suite_orderings(suite, _folders(args), args.version)
        except ValueError as error:
            raise SystemExit(f"error: {error}") from error
        for ordering, links in checked:
            print(ordering.claim)
            for link in links:
                print(f"  {link_text(link)}")


def readme(args: argparse.Namespace) -> None:
    """``aae leaderboard readme``: rewrite the file's section between the leaderboard markers."""
    from leaderboard.tables import update_readme

    changed = update_readme(args.readme)
    print(f"{args.readme} " + ("updated" if changed else "already up to date"))


def replay(args: argparse.Namespace) -> None:
    """``aae leaderboard replay``: rerun the episodes; prints a line each and the counts of each verdict."""
    from leaderboard.replay import VERDICTS, provenance_line, this_checkout_line
    from leaderboard.replay import replay as replay_file

    here = this_checkout_line()  # before the episodes: the code they run
    try:
        header, replayed = replay_file(args.file, args.episodes, args.workers, on_episode=_print_replayed)
    except (ValueError, FileNotFoundError) as error:
        raise SystemExit(f"error: {error}") from error
    counts = ", ".join(f"{sum(r.verdict == v for r in replayed)} {v}" for v in VERDICTS)
    print(f"{args.file}: {len(replayed)} episodes replayed: {counts}")
    print(f"  recorded: {provenance_line(header)}")
    print(f"  replayed: {here}")


def _print_replayed(replayed) -> None:
    shown = ("success", "reason", "interactions", "sim_s", "final")
    print(f"{replayed.id}: {replayed.verdict} (recorded {[replayed.recorded.get(k) for k in shown]}, replayed "
          f"{[replayed.replayed.get(k) for k in shown]})", flush=True)


def show_numerics(args: argparse.Namespace) -> None:
    """``aae numerics show``: the record, a field a line."""
    from agent_aware_envs.numerics import numerics

    for key, value in numerics().as_json().items():
        print(f"{key}: {value}")


def digests(args: argparse.Namespace) -> None:
    """``aae numerics digests``: run the parts; prints each digest."""
    from leaderboard.parts import run_parts

    found = run_parts(args.parts, args.arrays)
    for name, value in found.digests.items():
        print(f"{name}: {value}")
    for name, why in found.skipped.items():
        print(f"{name}: skipped ({why})")
    if args.out:
        found.write(args.out)


def sweep(args: argparse.Namespace) -> None:
    """``aae numerics sweep``: a row per forced setting, a column per part: the first row's digest, or how far off."""
    from leaderboard.parts import sweep as run_sweep

    rows = run_sweep(args.parts)
    parts = list(rows[0][1].digests)
    first = rows[0][1].digests
    lines = ["| setting | " + " | ".join(parts) + " |", "|---" * (len(parts) + 1) + "|"]
    for setting, found, worst in rows:
        cells = ["same" if found.digests[p] == first[p] else f"{worst[p]:.2g} off" for p in parts]
        lines.append(f"| {setting} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


def compare(args: argparse.Namespace) -> None:
    """``aae numerics compare``: run the parts here and set them against each digests file."""
    from leaderboard.parts import DIGESTS_DIR, PartDigests, run_parts
    from leaderboard.parts import compare as compare_digests

    files = [Path(f) for f in args.files] or sorted(DIGESTS_DIR.glob("*.json"))
    if not files:
        raise SystemExit(f"error: no digests files given and none in {DIGESTS_DIR}")
    others = [(file.stem, PartDigests.read(file)) for file in files]
    for line in compare_digests(run_parts(), others):
        print(line)


def time_parts(args: argparse.Namespace) -> None:
    """``aae numerics time``: write each part's median time (s) as JSON."""
    import json

    from leaderboard.parts import time_parts as timed

    Path(args.out).write_text(json.dumps(timed(args.parts, args.repeat)) + "\n")


BENCH_PARTS = ("physics", "pi_controller", "raycast", "rollouts", "pose_network", "controller", "episode")
"""The parts ``aae bench numerics`` times by default."""


def add_benches(benches: argparse._SubParsersAction) -> None:
    """Add the bench ``numerics`` to ``aae bench``."""
    p_numerics = benches.add_parser("numerics", help="the speed cost of the pinned code paths, paired in one run")
    p_numerics.add_argument("--rounds", type=positive_int, default=3)
    p_numerics.add_argument("--repeat", type=positive_int, default=3, help="timed runs of each part per process")
    p_numerics.add_argument("--parts", nargs="+", default=list(BENCH_PARTS))
    p_numerics.set_defaults(func=bench_numerics)


def bench_numerics(args: argparse.Namespace) -> None:
    """``aae bench numerics``: per setting and part, the median ratio of its time to the native paths' time."""
    import numpy as np

    from agent_aware_envs.numerics import numerics
    from leaderboard.parts import bench

    ratios = bench(args.parts, args.rounds, args.repeat)
    print(f"{numerics().cpu}: time / native time, median of {args.rounds} rounds (min-max)")
    print("| setting | " + " | ".join(args.parts) + " |")
    print("|---" * (len(args.parts) + 1) + "|")
    for setting, parts in ratios.items():
        cells = [f"{np.median(r):.2f} ({min(r):.2f}-{max(r):.2f})" for r in parts.values()]
        print(f"| {setting} | " + " | ".join(cells) + " |")
