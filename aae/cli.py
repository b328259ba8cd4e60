"""The ``aae`` command line.

Each package adds the commands that drive it, with the code that runs them:

* :mod:`agent_aware_envs.cli`: ``tasks``, ``assets``, ``bench env|joints|perception``;
* :mod:`baselines.cli`: ``demo`` (the main job), ``run``, ``bench controller|profile``;
* :mod:`baselines.affordance.cli`: ``collect``, ``train``, ``release``, ``bench affordance|labels``;
* :mod:`leaderboard.cli`: ``leaderboard run|table|html|validate|readme|orderings|replay``, ``numerics``,
  ``bench numerics``.

Building the parser imports neither the simulator nor torch, so ``aae --help`` is quick;
``aae COMMAND --help`` describes each command.
"""

from __future__ import annotations

import argparse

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
    return parser


def main(argv: list[str] | None = None) -> None:
    """Parse ``argv`` (default: the process's arguments) and run the command."""
    args = build_parser().parse_args(argv)
    args.func(args)
