"""The ``aae`` command line.

Each package adds the commands that drive it, with the code that runs them:

* :mod:`agent_aware_envs.cli`: ``tasks``, ``assets``, ``bench env|joints|perception``;
* :mod:`baselines.cli`: ``demo`` (the main job), ``run``, ``bench controller|profile``;
* :mod:`baselines.affordance.cli`: ``collect``, ``train``, ``release``, ``bench affordance|labels``;
* :mod:`leaderboard.cli`: ``leaderboard run|table|html|validate|readme|orderings|replay``, ``numerics``,
  ``bench numerics``.

Building the parser imports neither the simulator nor torch, so ``aae --help`` is quick;
``aae COMMAND --help`` describes each command.

A bad input (an unknown name, a missing file, a model the loader cannot read: a ``ValueError`` or an
``OSError``) ends the command with one line, ``aae COMMAND: error: what to do``, and exit status 1 (argparse
ends a bad argument with its usage, one such line and status 2). ``AAE_TRACEBACK=1`` shows the whole traceback
instead.
"""

from __future__ import annotations

import argparse
import os

from agent_aware_envs import cli as env_commands
from baselines import cli as agent_commands
from baselines.affordance import cli as pose_module_commands
from leaderboard import cli as leaderboard_commands

COMMAND_MODULES = (agent_commands, env_commands, pose_module_commands, leaderboard_commands)
"""The modules whose ``add_commands`` fill the subcommands, in the order ``aae --help`` lists them."""
BENCH_MODULES = (env_commands, agent_commands, pose_module_commands, leaderboard_commands)
"""The modules whose ``add_benches`` fill ``aae bench``."""


def build_parser() -> argparse.ArgumentParser:
    """The ``aae`` argument parser; each parsed command carries the function that runs it as ``func``."""
    parser = argparse.ArgumentParser(prog="aae", description="The agent-aware-envs command line: the main job, agents, "
                                     "benches, the pose module and the leaderboard.",
                                     epilog="aae COMMAND --help describes each command.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMAND_MODULES:
        module.add_commands(commands)
    benches = commands.add_parser("bench", help="benchmarks, measured side by side in one run").add_subparsers(
        dest="bench", required=True, metavar="BENCH")
    for module in BENCH_MODULES:
        module.add_benches(benches)
    _name_commands(parser)
    return parser


def _name_commands(parser: argparse.ArgumentParser) -> None:
    """Give each subcommand's parsed arguments its full name (``aae leaderboard run``) as ``command_name``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command in action.choices.values():
                command.set_defaults(command_name=command.prog)
                _name_commands(command)


def main(argv: list[str] | None = None) -> None:
    """Parse ``argv`` (default: the process's arguments) and run the command; a bad input ends it in one line."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except (ValueError, OSError) as error:
        if os.environ.get("AAE_TRACEBACK"):
            raise
        # an OSError of the system ("[Errno 2] No such file or directory: 'x'") reads better as "x: No such ..."
        message = f"{error.filename}: {error.strerror}" if isinstance(error, OSError) and error.filename else error
        raise SystemExit(f"{args.command_name}: error: {message}") from None
