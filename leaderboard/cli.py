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

Parsing imports no simulator; each command imports what it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Add ``leaderboard`` and its subcommands to the ``aae`` subcommands."""
    p_board = commands.add_parser("leaderboard", help="run agents on frozen suites; tables, pages, validation")
    board = p_board.add_subparsers(dest="board_command", required=True)
    p_run = board.add_parser("run", help="run an agent on a suite (resumes; one JSON line per episode)")
    p_run.add_argument("--agent", required=True)
    p_run.add_argument("--suite", required=True)
    p_run.add_argument("--limit", type=int, default=None, help="only the suite's first N episodes")
    p_run.add_argument("--workers", type=int, default=1)
    p_run.add_argument("--backend", default="local", choices=["local", "ray"])
    p_run.add_argument("--out", default="results/leaderboard")
    p_run.set_defaults(func=run)
    p_table = board.add_parser("table", help="a suite's table: measured numbers beside the paper's")
    p_table.add_argument("--suite", required=True)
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
    p_orderings.set_defaults(func=orderings)
    p_readme = board.add_parser("readme", help="regenerate a README's leaderboard tables from leaderboard/results")
    p_readme.add_argument("--readme", default="README.md", help="the file to update (default: README.md here)")
    p_readme.set_defaults(func=readme)


def _folders(args: argparse.Namespace) -> list[tuple[str, Path]] | None:
    """The ``--results`` folders as (label, folder) pairs, or None for the defaults."""
    return None if args.results is None else [(Path(r).name, Path(r)) for r in args.results]


def run(args: argparse.Namespace) -> Path:
    """``aae leaderboard run``: run (or resume) the agent on the suite; prints the file's counts."""
    from leaderboard.runner import read_result_file, run_suite

    path = run_suite(args.agent, args.suite, args.limit, args.workers, args.backend, args.out)
    _, episodes = read_result_file(path)
    successes = sum(bool(e["success"]) for e in episodes)
    errors = sum(e.get("error") is not None for e in episodes)
    print(f"{path}: {len(episodes)} episodes, {successes} successes, {errors} errors")
    return path


def table(args: argparse.Namespace) -> None:
    """``aae leaderboard table``: print the suite's table."""
    from leaderboard.tables import suite_table

    try:
        print(suite_table(args.suite, _folders(args)).text())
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
    wanted = len(load_suite(header["suite"]).limited(header["limit"]))
    done = f" of {wanted} so far" if len(episodes) < wanted else ""
    print(f"{args.file}: valid ({header['agent']} {header['agent_version']} on {header['suite']}, {limit}: "
          f"{len(episodes)}{done})")


def orderings(args: argparse.Namespace) -> None:
    """``aae leaderboard orderings``: print each ordering's links and verdicts."""
    from leaderboard.orderings import ORDERINGS, link_text, suite_orderings

    for suite in args.suite or list(ORDERINGS):
        try:
            checked = suite_orderings(suite, _folders(args))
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
