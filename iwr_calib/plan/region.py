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


def parse_region(text: str | None, ranges: dict, home: dict | None = None) -> dict:
    """``--exclude`` as ``{name: (lo, hi)}`` (SI) inside ``ranges``; :class:`UserError` names a bad item."""
    out: dict = {}
    if text is None or not text.strip():
        return out
    for item in text.split(","):
        item = item.strip()
        name, _, value = item.partition("=")
        name = name.strip()
        if name not in ranges:
            raise UserError(f"--exclude {item!r}: unknown reading {name!r} ({REGION_HELP})")
        try:
            if not value:
                if name not in CARRIAGE:
                    raise ValueError
                v = float((home or {}).get(name, 0.5 * sum(ranges[name])))
                lo = hi = v
            elif ":" in value:
                lo, hi = (float(x) for x in value.split(":"))
            else:
                if name not in CARRIAGE:
                    raise ValueError
                lo = hi = float(value)
        except ValueError:
            raise UserError(f"--exclude {item!r}: {REGION_HELP}") from None
        r_lo, r_hi = ranges[name]
        if not (np.isfinite(lo) and np.isfinite(hi) and r_lo <= lo <= hi <= r_hi):
            raise UserError(f"--exclude {item!r}: [{lo:g}, {hi:g}] is not inside the range of {name} "
                            f"[{r_lo:g}, {r_hi:g}] (SI: m, rad)")
        if name in out:
            raise UserError(f"--exclude: {name} given twice")
        out[name] = (lo, hi)
    return out
