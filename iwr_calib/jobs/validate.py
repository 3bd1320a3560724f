"""The ``iwr-calib validate`` job, for every robot family: before/after accuracy on measured data.

``before`` is the nominal robot with the measurement frame (and unknown target placements)
registered to the data in closed form, so it measures the robot and not where the tracker
stood; ``after`` the calibrated robot (None without a calibration).  Statistics are SI (m, rad)
with the keys of ``iwr-calib validate --json`` (:data:`iwr_calib.calibrate.validate.KEYS`); with
measured targets they pool every target and ``targets`` gives them per target.
"""

from __future__ import annotations

from iwr_calib.jobs.common import about, family_of, load_calibration, station_frame


def validate_file(data_path: str, calibration: str | None = None, *, robot: str | None = None,
                  units: str = "si", targets: str | None = None, tip: str | None = None, family=None,
                  station: str | None = None) -> dict:
    """``{"before", "after", "unclosed_rows", "n_poses", "robot", "family"}`` of a measurement CSV.

    ``station``: the file (without a station column) was measured from that station of a
    multi-station calibration; its rows are carried into M by the station's calibrated frame."""
    fam = family_of(family, robot, calibration)
    cal = load_calibration(fam, calibration)
    station_frame(cal, station)                      # refuse an unknown station before reading
    rob = fam.robot_for(robot, tip, cal)
    data = fam.read_data(rob, data_path, units=units, targets=fam.validation_targets(cal, targets))
    if station is not None:
        if data.station is not None:
            from iwr_calib.errors import ConfigError

            raise ConfigError(f"{data_path}: has a station column; --station {station} is for a file measured from "
                              "one station without it")
        import numpy as np

        data.station = np.full(data.n, str(station), dtype=object).astype(str)
    with about(data_path):
        ba = fam.before_after(rob, cal, data, data_path)
    return dict(ba, n_poses=data.n, robot=rob.name, family=fam.name)
