"""The leaderboard: frozen episode suites (``suites``), the resumable runner (``runner``), result
validation and intervals (``results``), and the paper's tables filled from results (``tables``)."""
