"""``--exclude`` of the IWR's plans: readings held fixed or limited to a sub-range (SI: m, rad).

Light on purpose (numpy only): the command line's help text imports :data:`REGION_HELP` when it
builds its parser, before any command runs.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.errors import UserError
from iwr_calib.model.config import CARRIAGE_JOINTS as CARRIAGE

REGION_HELP = ("comma-separated NAME=VALUE (hold a carriage reading q1..q4 at VALUE), NAME=LO:HI (limit a "
               "reading q1..q4 or l1..l6 to [LO, HI]) or NAME (hold q1..q4 at its home reading); SI units "
               "(m, rad), e.g. q1=0.1,q3=0 or q2=-0.2:0.2")


def parse_limits(text: str | None, ranges: dict, *, hold, unknown, help_text: str, units: str) -> dict:
    """``--exclude`` (both families) as ``{name: (lo, hi)}`` inside ``ranges`` (SI).

    Items ``NAME=LO:HI`` (limit), ``NAME=VALUE`` and ``NAME`` (hold). ``hold(name)`` gives the value a
    bare ``NAME`` holds, or None when ``name`` cannot be held at one value; ``unknown(item, name)`` the
    message for a name not in ``ranges``; ``units`` names them in messages. :class:`UserError` names a bad item.
    """
    out: dict = {}
    if text is None or not text.strip():
        return out
    for item in text.split(","):
        item = item.strip()
        name, _, value = (x.strip() for x in item.partition("="))
        if name not in ranges:
            raise UserError(unknown(item, name))
        try:
            held = hold(name)
            if ":" in value:
                lo, hi = (float(x) for x in value.split(":"))
            elif held is None:
                raise ValueError
            else:
                lo = hi = float(value) if value else float(held)
        except ValueError:
            raise UserError(f"--exclude {item!r}: {help_text}") from None
        r_lo, r_hi = ranges[name]
        if not (np.isfinite(lo) and np.isfinite(hi) and r_lo <= lo <= hi <= r_hi):
            raise UserError(f"--exclude {item!r}: [{lo:g}, {hi:g}] is not inside the range of {name} "
                            f"[{r_lo:g}, {r_hi:g}] (SI: {units})")
        if name in out:
            raise UserError(f"--exclude: {name} given twice")
        out[name] = (lo, hi)
    return out


def parse_region(text: str | None, ranges: dict, home: dict | None = None) -> dict:
    """``--exclude`` of the IWR as ``{name: (lo, hi)}`` (SI) inside ``ranges``: a carriage reading
    q1..q4 may be held (bare: at its ``home`` reading, else mid-range), any reading limited."""
    def hold(name):
        return (home or {}).get(name, 0.5 * sum(ranges[name])) if name in CARRIAGE else None

    return parse_limits(text, ranges, hold=hold, help_text=REGION_HELP, units="m, rad",
                        unknown=lambda item, name: f"--exclude {item!r}: unknown reading {name!r} ({REGION_HELP})")
