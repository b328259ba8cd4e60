"""The ``aae`` command line: the top of the stack, above the env suite, the controller, the agents and the
leaderboard (:mod:`aae.cli`)."""
