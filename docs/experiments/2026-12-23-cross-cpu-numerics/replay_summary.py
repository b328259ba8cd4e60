"""Successes recorded and replayed per ``aae leaderboard replay`` output, with 95% Wilson intervals and their overlap.

Usage: python replay_summary.py replays/*.txt
"""

import re
import sys
from pathlib import Path

from leaderboard.results import wilson_interval

LINE = re.compile(r"^(\S+): (identical|same outcome|different) \(recorded \[(True|False),.*replayed \[(True|False),")


def interval(successes: int, trials: int) -> str:
    """``k/n [low, high]`` in percent."""
    low, high = wilson_interval(successes, trials)
    return f"{successes}/{trials} [{100 * low:.0f}, {100 * high:.0f}]"


for path in sys.argv[1:]:
    rows = [LINE.match(text).groups() for text in Path(path).read_text().splitlines() if LINE.match(text)]
    recorded = sum(row[2] == "True" for row in rows)
    replayed = sum(row[3] == "True" for row in rows)
    (low_a, high_a), (low_b, high_b) = wilson_interval(recorded, len(rows)), wilson_interval(replayed, len(rows))
    overlap = "overlap" if low_a <= high_b and low_b <= high_a else "do not overlap"
    changed = sum(row[2] != row[3] for row in rows)
    print(f"{Path(path).stem}: recorded {interval(recorded, len(rows))}, replayed {interval(replayed, len(rows))} "
          f"({overlap}); success changed in {changed} of {len(rows)}")
