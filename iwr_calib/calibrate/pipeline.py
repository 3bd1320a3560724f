"""Steps the IWR's remaining jobs share (robot of a command, its input files, the calibration file).

The jobs themselves are in :mod:`iwr_calib.jobs`, one per command for every robot family.
"""

from __future__ import annotations

from pathlib import Path

from iwr_calib import errors
from iwr_calib.errors import ConfigError

UNCLOSED = "loops could not be closed (outside the workspace or at a singularity?)"

#: A fitted error beyond these (m, rad) is a diverged fit, not a robot's manufacturing error.
MAX_ERROR = {"m": 0.1, "rad": 0.5}


# ----------------------------------------------------------------------------- shared steps
def robot_for(robot: str | Path | None = None, cal=None):
    """The robot of ``--robot`` (default: the calibration's own config, else ``iwr``).

    An explicit ``robot`` must be the config ``cal`` was made for (:class:`ConfigError` otherwise).
    """
    from iwr_calib.model.robot import load_robot, load_robot_from_dict

    if robot is None and cal is not None:
        return load_robot_from_dict(cal.robot_config, source=f"{cal.path}: robot_config")
    r = load_robot(robot or "iwr")
    if cal is not None and cal.robot_config.get("name") != r.name:
        raise ConfigError(f"{cal.path}: the calibration was made for robot config "
                          f"{cal.robot_config.get('name')!r}, not {r.name!r} (--robot {robot}); "
                          "leave out --robot to use the calibration's own")
    return r


def input_files(robot=None, *paths) -> list:
    """Input files an output must never replace (the given paths and the robot's config file)."""
    out = [p for p in paths if p]
    path = getattr(robot, "config_path", None)
    if path is not None and Path(path).is_file():
        out.append(path)
    return out


about = errors.about   # kept for older imports



def load_calibration_file(path: str | None):
    """CAL.json as a :class:`~iwr_calib.calibrate.calfile.LoadedCalibration`, or None for no path.

    An empty string is a mistake (not "no calibration"): :class:`ConfigError`.
    """
    if path is None:
        return None
    if not str(path).strip():
        raise ConfigError("--calibration: empty path")
    from iwr_calib.calibrate.calfile import load_calibration

    return load_calibration(path)
