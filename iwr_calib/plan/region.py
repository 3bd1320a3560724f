"""``--exclude`` of a plan, for every robot family: readings held fixed or limited to a sub-range (SI).

The family says which readings there are, the range of each, which may be held by a bare name and
at what value (:class:`RegionRules`, from :meth:`~iwr_calib.family.protocol.RobotFamily.plan_region`);
:func:`parse_region` reads the option with those rules.  Items, comma-separated: ``NAME=LO:HI``
(limit a reading to ``[LO, HI]``), ``NAME=VALUE`` and ``NAME`` (hold it at VALUE, or at the
family's value for a bare name).

Light on purpose (numpy only): the command line's help text imports :data:`REGION_HELP` when it
builds its parser, before any command runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from iwr_calib.errors import UserError

#: ``--exclude``'s help text (every family; the messages give the family's own wording).
REGION_HELP = ("comma-separated NAME=VALUE (hold a reading at VALUE), NAME=LO:HI (limit it to [LO, HI]) or NAME "
               "(hold it: an IWR carriage reading q1..q4 at its home reading, a serial robot's joint at 0); NAME a "
               "reading column (the IWR: q1..q4, l1..l6 (legs: ranges only); a serial robot: its moving joints as in "
               "the URDF); SI units (m, rad), e.g. q1=0.1,q3=0 or elbow_joint=-1.5:1.5")


@dataclass(frozen=True)
class RegionRules:
    """How a family reads ``--exclude`` (see the module docstring).

    ``ranges``: ``{reading name: (lo, hi)}`` (SI) a region must stay inside; ``hold(name)``: the
    value a bare ``NAME`` holds, or None when that reading cannot be held at one value;
    ``unknown(item, name)``: the message for a name that is not a reading; ``help_text``: the
    family's own help (in messages about a bad item); ``units``: the units named in messages.
    """

    ranges: dict
    hold: Callable[[str], float | None]
    unknown: Callable[[str, str], str]
    help_text: str
    units: str = "m, rad"


def parse_region(text: str | None, rules: RegionRules) -> dict:
    """``--exclude`` as ``{name: (lo, hi)}`` inside ``rules.ranges`` (SI); :class:`UserError` names a bad item."""
    out: dict = {}
    if text is None or not text.strip():
        return out
    for item in text.split(","):
        item = item.strip()
        name, _, value = (x.strip() for x in item.partition("="))
        if name not in rules.ranges:
            raise UserError(rules.unknown(item, name))
        try:
            held = rules.hold(name)
            if ":" in value:
                lo, hi = (float(x) for x in value.split(":"))
            elif held is None:
                raise ValueError
            else:
                lo = hi = float(value) if value else float(held)
        except ValueError:
            raise UserError(f"--exclude {item!r}: {rules.help_text}") from None
        r_lo, r_hi = rules.ranges[name]
        if not (np.isfinite(lo) and np.isfinite(hi) and r_lo <= lo <= hi <= r_hi):
            raise UserError(f"--exclude {item!r}: [{lo:g}, {hi:g}] is not inside the range of {name} "
                            f"[{r_lo:g}, {r_hi:g}] (SI: {rules.units})")
        if name in out:
            raise UserError(f"--exclude: {name} given twice")
        out[name] = (lo, hi)
    return out
