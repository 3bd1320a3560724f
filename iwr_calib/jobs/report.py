"""The ``iwr-calib report`` job, for every robot family: the HTML report of a calibration.

The family is resolved once here (``--robot`` is not an option of ``report``: the CAL.json's
``robot`` names it, :func:`iwr_calib.family.registry.family_of`) and handed to the one report
writer (:func:`iwr_calib.present.report.write_report`), which asks it for what differs.
"""

from __future__ import annotations

from pathlib import Path

from iwr_calib.errors import ConfigError
from iwr_calib.family.registry import family_of

#: What a family must offer for a report page (:class:`~iwr_calib.family.protocol.RobotFamily`'s report block).
REPORT_METHODS = ("report_data", "report_errors", "report_section", "draw_report_robots")


def report_file(calibration: str | Path, *, data: str | Path | None = None, out_dir: str | Path, force: bool = False,
                units: str = "si", truth=None, view: bool = True, family=None) -> Path:
    """Write ``out_dir/report.html`` (and ``view.html``) of the CAL.json ``calibration``; returns the report's path.

    ``data``: a measurement CSV to validate on; ``truth``: a simulation truth to compare the
    parameters with; ``family``: the robot family (default: the CAL.json's).  Raises
    :class:`~iwr_calib.errors.UserError` subclasses."""
    if not str(calibration).strip():           # Path('') is '.', which would name the directory
        raise ConfigError("calibration: empty path")
    from iwr_calib.present.report import write_report

    fam = family_of(family, None, calibration)
    from iwr_calib.family.protocol import supports

    if not all(supports(fam, m) for m in REPORT_METHODS):      # the report block is optional
        raise ConfigError(f"{calibration}: the {fam.name} robot family has no report page (it offers none of "
                          f"{', '.join(m for m in REPORT_METHODS if not supports(fam, m))}); use validate and predict")
    return write_report(calibration, data=data, out_dir=out_dir, force=force, units=units, truth=truth, view=view,
                        family=fam)
