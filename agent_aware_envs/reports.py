"""Plain-text tables and joint values, as the command line and the leaderboard print them."""

from __future__ import annotations

import math


def text_table(header: list[str], rows: list[list[str]], title: str | None = None) -> str:
    """``rows`` under ``header`` in left-aligned columns two spaces apart, as one string.

    A rule goes under the header, and ``title`` above when given.
    """
    widths = [max(len(str(row[i])) for row in [header, *rows]) for i in range(len(header))]

    def line(row: list[str]) -> str:
        return "  ".join(str(cell).ljust(width) for cell, width in zip(row, widths, strict=True))

    lines = [line(header), line(["-" * width for width in widths])] + [line(row) for row in rows]
    return "\n".join(([title] if title is not None else []) + lines)


def joint_text(value: float, joint_type: str) -> str:
    """A joint value as people read it: degrees for a revolute joint, centimetres for a prismatic one."""
    return f"{math.degrees(value):.1f}deg" if joint_type == "revolute" else f"{value * 100:.1f}cm"
