"""The one palette of the 3-D views (and the report's legends): each colour means one thing.

==================  ===========  ==========================================================
name                colour       meaning
==================  ===========  ==========================================================
``AXIS_COLORS``     red, green,  x, y, z axes of every frame triad (M, S, tool T, measured
                    blue         tool poses); nothing else is drawn in these three colours
``ROBOT``           orange       the robot drawn solid (the calibrated one in a before/after
                                 view)
``GHOST``           grey, 30 %   the nominal robot, drawn as a translucent ghost
``TARGET``          magenta      measured target points (the tool position, or each target)
``ERROR_BEFORE``    teal         error vectors of the nominal robot (before calibration)
``ERROR_AFTER``     black        error vectors of the solid (calibrated) robot (after)
==================  ===========  ==========================================================

Colours are ``0xRRGGBB`` integers (what meshcat materials take); :func:`css` gives ``#rrggbb``
and :func:`rgb` the (r, g, b) floats in 0..1 that Pinocchio's mesh colours take.
"""

from __future__ import annotations

from numbers import Integral
from typing import Sequence

AXIS_COLORS = (0xE02020, 0x20A020, 0x2040E0)
ROBOT = 0xF08C1A
GHOST = 0x8C96A0
GHOST_OPACITY = 0.3
TARGET = 0xD020D0
ERROR_BEFORE = 0x00A5B5
ERROR_AFTER = 0x111111

#: every colour of the palette by name (the test checks that no two are equal)
PALETTE = {"axis x": AXIS_COLORS[0], "axis y": AXIS_COLORS[1], "axis z": AXIS_COLORS[2], "robot": ROBOT,
           "ghost": GHOST, "target": TARGET, "error before": ERROR_BEFORE, "error after": ERROR_AFTER}


def rgb(color: int | Sequence[float]) -> tuple[float, float, float]:
    """(r, g, b) in 0..1 of a ``0xRRGGBB`` colour (a sequence is passed through)."""
    if isinstance(color, (int, Integral)):   # (int listed for the type checker: it is an Integral)
        c = int(color)
        return ((c >> 16) & 255) / 255.0, ((c >> 8) & 255) / 255.0, (c & 255) / 255.0
    r, g, b = (float(c) for c in color[:3])
    return r, g, b


def hex_int(color: int | Sequence[float]) -> int:
    """``0xRRGGBB`` of a colour given as an integer or (r, g, b) in 0..1."""
    if isinstance(color, (int, Integral)):   # (int listed for the type checker: it is an Integral)
        return int(color)
    r, g, b = (int(round(255 * c)) for c in rgb(color))
    return (r << 16) | (g << 8) | b


def css(color: int | Sequence[float]) -> str:
    """``#rrggbb`` of a colour given as an integer or (r, g, b) in 0..1."""
    return f"#{hex_int(color):06x}"


__all__ = ["AXIS_COLORS", "ROBOT", "GHOST", "GHOST_OPACITY", "TARGET", "ERROR_BEFORE", "ERROR_AFTER", "PALETTE",
           "rgb", "hex_int", "css"]
