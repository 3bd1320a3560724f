"""Plain-text tables for the console (millimetres and degrees, by the edge rule)."""

from __future__ import annotations

import numpy as np


def _mm(x) -> str:
    return "-" if x is None else f"{x * 1e3:.4f}"


def _deg(x) -> str:
    return "-" if x is None else f"{np.degrees(x):.5f}"


#: The rows of a before/after table: (label, statistics key, unit of the statistic: "m" or "rad").
BEFORE_AFTER_ROWS = (("RMS position (mm)", "pos_rms_m", "m"), ("Max. position (mm)", "pos_max_m", "m"),
                     ("RMS orientation (deg)", "rot_rms_rad", "rad"), ("Max. orientation (deg)", "rot_max_rad", "rad"),
                     ("RMS leg error (mm)", "legs_rms_m", "m"), ("Max. leg error (mm)", "legs_max_m", "m"))
#: Families whose table keeps every row of :data:`BEFORE_AFTER_ROWS` (a missing value prints as ``-``):
#: the IWR (``hybrid`` is its old name here).
ALL_ROWS = ("iwr", "hybrid")


def before_after_rows(ba: dict, family: str = "iwr") -> list[tuple[str, str, str]]:
    """The rows of :data:`BEFORE_AFTER_ROWS` that apply to ``family``.

    The IWR keeps every row (a missing value prints as ``-``); other families (serial robots) show
    the rows that have a value before or after (no leg rows; no orientation rows for points only).
    """
    if family in ALL_ROWS:
        return list(BEFORE_AFTER_ROWS)
    return [r for r in BEFORE_AFTER_ROWS if any((ba.get(s) or {}).get(r[1]) is not None for s in ("before", "after"))]


def format_before_after(ba: dict, thesis: dict | None = None, family: str = "iwr") -> str:
    """A Table 9-style text table (mm and degrees) of ``{"before": stats, "after": stats}``.

    ``stats`` are :func:`iwr_calib.calibrate.validate.summarize` dicts (SI); ``thesis`` maps the
    same keys to printed ``(before, after)`` strings; ``family`` selects the rows
    (:func:`before_after_rows`).
    """
    rows = [(label, key, _mm if unit == "m" else _deg) for label, key, unit in before_after_rows(ba, family)]
    head = f"{'':24s} {'before':>12s} {'after':>12s}"
    if thesis:
        head += f" {'thesis before':>14s} {'thesis after':>13s}"
    lines = [head]
    for label, key, fmt in rows:
        b = ba["before"].get(key) if ba.get("before") else None
        a = ba["after"].get(key) if ba.get("after") else None
        line = f"{label:24s} {fmt(b):>12s} {fmt(a):>12s}"
        if thesis:
            tb, ta = thesis.get(key, (None, None))
            line += f" {tb if tb is not None else '-':>14} {ta if ta is not None else '-':>13}"
        lines.append(line)
    return "\n".join(lines)


def format_targets(ba: dict) -> str:
    """Per-target position errors (mm) before/after, from :func:`iwr_calib.calibrate.validate.summarize_targets`."""
    names = list((ba["after"] or ba["before"])["targets"])
    lines = [f"{'per target':24s} {'before rms':>12s} {'after rms':>12s} {'after max':>12s} {'seen':>6s}"]
    for name in names:
        b = (ba["before"] or {}).get("targets", {}).get(name, {})
        a = (ba["after"] or {}).get("targets", {}).get(name, {})
        lines.append(f"{name + ' (mm)':24s} {_mm(b.get('pos_rms_m')):>12s} {_mm(a.get('pos_rms_m')):>12s} "
                     f"{_mm(a.get('pos_max_m')):>12s} {(a or b).get('n_seen', 0):>6d}")
    return "\n".join(lines)
