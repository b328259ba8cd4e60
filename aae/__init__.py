"""The ``aae`` command line (:mod:`aae.cli`): the top of the stack.

It sits above the env suite, the controller, the agents and the leaderboard.
"""
