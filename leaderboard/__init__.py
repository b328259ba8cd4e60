"""The leaderboard: episode suites, the runner, result checks and the paper's tables.

Its modules are the frozen episode suites (``suites``), the resumable runner (``runner``), result validation and
intervals (``results``), and the paper's tables filled from results (``tables``).
"""
