"""The ``iwr-calib validate`` job, for every robot family: before/after accuracy on measured data.

``before`` is the nominal robot with the measurement frame (and unknown target placements)
registered to the data in closed form, so it measures the robot and not where the tracker
stood; ``after`` the calibrated robot (None without a calibration).  Statistics are SI (m, rad)
with the keys of ``iwr-calib validate --json`` (:data:`iwr_calib.calibrate.validate.KEYS`); with
measured targets they pool every target and ``targets`` gives them per target.
"""

from __future__ import annotations

from iwr_calib.errors import about
from iwr_calib.jobs.common import family_of, load_calibration, station_frame


def validate_file(data_path: str, calibration: str | None = None, *, robot: str | None = None,
                  units: str = "si", targets: str | None = None, tip: str | None = None, family=None,
                  station: str | None = None) -> dict:
    """``{"before", "after", "unclosed_rows", "n_poses", "robot", "family"}`` of a measurement CSV.

    ``station``: the file (without a station column) was measured from that station of a
    multi-station calibration; its rows are carried into M by the station's calibrated frame."""
    fam = family_of(family, robot, calibration)
    cal = load_calibration(fam, calibration)
    station_frame(fam, cal, station)                      # refuse an unknown station before reading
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
        record = None if cal is None else fam.calibration_record(cal)
        cov = prediction_coverage(fam, rob, cal, data) if record is not None and record.get("covariance") else None
    return dict(ba, n_poses=data.n, robot=rob.name, family=fam.name, coverage=cov)


def prediction_coverage(fam, rob, cal, data) -> dict | None:
    """How well the calibration's predicted uncertainty covers the held-out errors: squared Mahalanobis
    distances of (predicted - measured) positions under the prediction's covariance plus the stated
    measurement noise's (:mod:`iwr_calib.calibrate.uncertainty`): mean (3 when right) and the share
    inside the 95 % ellipsoid (0.95), pooled over the tool (or every target) and the rows."""
    import numpy as np

    from iwr_calib.calibrate.stations import has_stations
    from iwr_calib.calibrate.uncertainty import coverage, mahalanobis2, measurement_covariance, noise_from_dict

    record = fam.calibration_record(cal)
    noise = noise_from_dict(record.get("noise"))
    if noise is None or has_stations(data):
        return None
    from iwr_calib.jobs.predict import covariances_where

    pred = fam.predict(rob, cal, data.readings, data.wrench)
    cov = covariances_where(fam, rob, cal, np.asarray(data.readings), data.wrench, pred.converged)
    if data.targets is not None and pred.targets.shape[1] == len(data.targets.targets):
        measured, predicted, S = data.targets.position, pred.targets[..., :3, 3], cov["target_position"]
    elif data.position is not None:
        measured, predicted, S = np.asarray(data.position)[:, None], pred.tool[:, None, :3, 3], cov["tool_position"][:, None]
    else:
        return None
    ok = pred.converged[:, None] & np.all(np.isfinite(measured), axis=-1)
    d2 = mahalanobis2((predicted - measured)[ok], (S + measurement_covariance(noise, measured))[ok])
    out = coverage(d2)
    rec = record["covariance"]
    out.update(scaled_by_reduced_chi2=rec.get("scaled_by_reduced_chi2"), measurement_noise_added=True)
    return out
