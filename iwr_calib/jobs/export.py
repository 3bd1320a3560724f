"""The ``iwr-calib export`` job, for every robot family: a calibrated (or the nominal) robot as files.

What each family writes: the IWR its config YAML, URDF (legs cut open), loops file and MJCF
(MuJoCo, loops closed by equality constraints); a serial robot its calibrated URDF (world = M,
the target frames added).  Every output is checked before any is written.
"""

from __future__ import annotations

from pathlib import Path

from iwr_calib.errors import ConfigError, UserError
from iwr_calib.jobs.common import family_of, load_calibration


def export_calibration(calibration: str | Path | None, out_dir: str | Path, *, name: str | None = None,
                       force: bool = False, nominal: bool = False, robot: str | None = None, targets=None,
                       tip: str | None = None, family=None) -> list[Path]:
    """Export a CAL.json (or, with ``nominal``, the nominal robot of ``robot``) to ``out_dir``; the paths."""
    if nominal and calibration is not None:
        raise UserError("give either a calibration file or --nominal, not both")
    if not nominal and calibration is None:
        raise UserError("give a calibration file (CAL.json) to export, or --nominal for the nominal robot")
    fam = family_of(family, robot if nominal else None, calibration)
    if nominal:
        return fam.export(fam.load_robot(robot, tip=tip), None, out_dir, name=name, force=force, targets=targets)
    if robot is not None:
        from iwr_calib.family.registry import resolve

        other = resolve(robot)
        if other.name != fam.name:
            raise ConfigError(f"{calibration}: the calibration is of a {fam.name} robot, --robot {robot} names a "
                              f"{other.name} robot; leave out --robot (a calibration carries its own robot)")
        raise UserError("--robot applies to --nominal; a calibration carries its own robot")
    cal = load_calibration(fam, calibration)
    return fam.export(fam.robot_for(None, tip, cal), cal, out_dir, name=name, force=force, targets=targets)
