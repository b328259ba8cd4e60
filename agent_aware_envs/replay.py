"""ManiSkill's trajectory replay tool for these tasks: ``python -m agent_aware_envs.replay --traj-path F.h5 ...``.

ManiSkill's ``mani_skill.trajectory.replay_trajectory`` makes the recorded env by id; run here, the ids are
registered first. Every option is ManiSkill's (``--help`` lists them), e.g. ``--save-traj`` to write the
replayed trajectory beside the original, or ``--use-env-states`` to replay by state instead of by action.
"""

from __future__ import annotations

import sys

from mani_skill.trajectory import replay_trajectory

import agent_aware_envs  # noqa: F401  (registers the ids the trajectory names)


def main(argv: list[str] | None = None) -> None:
    """Replay with ManiSkill's tool, parsing ``argv`` (default: the command line) as it does."""
    replay_trajectory.main(replay_trajectory.parse_args(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
