"""What every job shares: the family of a command, its input files,
the checks of a finished fit (divergence, the stated noise), joints that never move.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.errors import ConfigError
from iwr_calib.family.registry import family_of, load_calibration  # noqa: F401  (every job's)

if TYPE_CHECKING:
    from iwr_calib.family.protocol import RobotFamily

#: The stated noise is called off when the residuals are more than this factor above or below it.
NOISE_FACTOR = 3.0


def input_files(family: RobotFamily, robot, *paths) -> list:
    """Input files an output must never replace: the given paths and the robot's own files."""
    out = [p for p in paths if p]
    out += [p for p in family.robot_inputs(robot) if Path(p).is_file()]
    return out


def noise_mismatch(fit: dict, noise=None, legs: bool = True) -> str | None:
    """A warning when the reduced chi-square says the stated noise is off by more than 3x, else None.

    ``reduced_chi2 = chi2 / dof`` of the weighted residuals (residual / stated sigma) of the poses
    used; with the right noise it is about 1, so ``sqrt(reduced_chi2)`` is the factor by which the
    residuals exceed the stated noise (a factor 3 is a reduced chi-square of 9, or of 1/9).  An
    exact fit (chi-square 0: identical poses, noise-free data) is no evidence about the noise.
    ``legs``: the robot has leg readings (their sigma is named).
    """
    chi2, dof = fit.get("chi2"), fit.get("dof")
    if chi2 is None or not dof or dof <= 0 or not np.isfinite(chi2) or chi2 <= 0:
        return None
    red = float(chi2) / float(dof)
    factor = float(np.sqrt(red))
    stated = ""
    if noise is not None:
        parts = [f"{noise.position:g} m", f"{noise.rotation:g} rad"]
        what = "positions, rotations"
        if legs:
            parts.append(f"{noise.leg:g} m")
            what += ", legs"
        stated = f" ({', '.join(parts)} for {what})"
    if factor > NOISE_FACTOR:
        return (f"reduced chi-square {red:.4g} ({int(dof)} degrees of freedom): the residuals are {factor:.3g}x the "
                f"stated noise{stated}; the noise is stated too small (give --noise) or the model does not fit "
                "the data; standard deviations are scaled by the fit")
    if factor < 1.0 / NOISE_FACTOR:
        return (f"reduced chi-square {red:.4g} ({int(dof)} degrees of freedom): the residuals are {factor:.3g}x the "
                f"stated noise{stated}; the noise is stated about {1.0 / factor:.3g}x too large (give --noise)")
    return None


def idle_readings(names, readings: np.ndarray) -> list[str]:
    """Reading columns whose value never changes in the data (their parameters cannot act)."""
    readings = np.asarray(readings, dtype=float)
    if readings.ndim != 2 or len(readings) == 0:
        return []
    return [n for n, col in zip(names, readings.T) if np.ptp(col) == 0]


def station_frame(fam: RobotFamily, cal, station: str | None, option: str = "--station") -> np.ndarray | None:
    """``T_M_station`` of ``--station S`` from a multi-station calibration (None without ``station``), as the
    family gives its stations (``fam.station_frames``); a one-line :class:`ConfigError` when there is no such
    calibration or station."""
    if station is None:
        return None
    frames = None if cal is None else fam.station_frames(cal)
    if not frames:
        raise ConfigError(f"{option} {station}: needs a calibration made from several tracker stations (a station "
                          "column); this one has " + ("none" if cal is None else "a single station"))
    if str(station) not in frames:
        raise ConfigError(f"{option} {station}: the calibration knows the stations {', '.join(frames)}")
    return np.asarray(frames[str(station)], dtype=float)
