"""One row of ``iwr-calib thesis``: thesis value, ours, difference, reason (shared by the row builders)."""

from __future__ import annotations

import math
import re

__all__ = ["row", "UNIT", "MM", "DEG", "sort_key"]

MM, DEG = 1e3, 180.0 / math.pi
#: SI unit -> (printed unit, factor)
UNIT = {"m": ("mm", MM), "rad": ("deg", DEG)}


def row(table: str, item: str, thesis, ours, unit: str, reason: str, **extra) -> dict:
    """A row; ``difference`` is ours - thesis when both are numbers."""
    diff = None if thesis is None or ours is None or isinstance(ours, list) else ours - thesis
    return dict(table=table, item=item, unit=unit, thesis=thesis, ours=ours, difference=diff, reason=reason, **extra)


def sort_key(label: str) -> tuple:
    """Thesis tables by number first ("3/8" under 3), then chapters and figures, then the publications."""
    head = label.split("/")[0]
    if head.isdigit():
        return (0, int(head), "")
    m = re.match(r"P(\d)", label)
    if m:
        return (2, int(m.group(1)), label)
    return (1, 0, label)
