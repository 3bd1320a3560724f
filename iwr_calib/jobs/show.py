"""The ``iwr-calib show`` job, for every robot family: the nominal robot at given readings, as an offline page.

The family draws its robot (the IWR: its meshes at ``q1..q4, l1..l6``, the loops closed; a
serial robot: its skeleton at one reading per moving joint); a family without a view of readings
(the optional ``show_readings`` capability) is refused in one line.
"""

from __future__ import annotations

from pathlib import Path

from iwr_calib.errors import ConfigError
from iwr_calib.family.protocol import supports
from iwr_calib.family.registry import family_of


def show_robot_file(robot: str | None, readings: str | None, out: str | Path, *, force: bool = False,
                    tip: str | None = None, family=None):
    """Write ``out`` (HTML): ``robot`` (default ``iwr``) at ``readings`` (comma-separated, SI; default
    the family's home).  Returns what was shown (its ``lines()`` are the console report)."""
    fam = family_of(family, robot)
    if not supports(fam, "show_readings"):
        raise ConfigError(f"show --robot {robot}: the {fam.name} robot family has no view of readings; "
                          "its calibrations are drawn by 'iwr-calib report'")
    return fam.show_readings(robot, readings, out, force=force, tip=tip)
