"""Two ``aae leaderboard replay`` outputs of the same episodes set against each other: identical, success changed.

Usage: python compare_replays.py A.txt B.txt   (e.g. the same file replayed with and without a render device)
"""

import re
import sys
from pathlib import Path

LINE = re.compile(r"^(\S+): \S.*replayed (\[.*\])\)$")


def replayed(path: str) -> dict[str, str]:
    """Episode id -> its replayed fields as printed."""
    return {m.group(1): m.group(2) for text in Path(path).read_text().splitlines() if (m := LINE.match(text))}


first, second = replayed(sys.argv[1]), replayed(sys.argv[2])
common = sorted(set(first) & set(second))
changed = [i for i in common if first[i].split(",")[0] != second[i].split(",")[0]]
print(f"{len(common)} episodes: {sum(first[i] == second[i] for i in common)} identical, success changed in "
      f"{len(changed)} ({', '.join(changed) or 'none'})")
