"""The IWR's before/after accuracy for the shared ``validate`` job (and the report).

"Before" is the nominal robot with the measurement frame (and the target placements) registered
in closed form; "after" the calibrated robot.  Poses whose loops cannot be closed by a robot are
left out of its statistics and named (``unclosed_rows``: 1-based data rows).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.messages import warn_rows
from iwr_calib.calibrate.calfile import calibration_targets

UNCLOSED = "loops could not be closed (outside the workspace or at a singularity?)"


def validation_targets(cal, targets):
    """The targets a validation file is read with: the calibration's own, else the declared ones."""
    if cal is not None and cal.geometry.n_targets:
        return calibration_targets(cal)
    if targets is None:
        return None
    from iwr_calib.measure.targets import load_targets

    return load_targets(targets) if not isinstance(targets, tuple) else targets


def before_after(rob, cal, data, data_path) -> dict:
    """``{"before", "after", "unclosed_rows"}`` (SI statistics; :func:`iwr_calib.calibrate.validate.before_after`)."""
    from iwr_calib.calibrate.validate import before_after as stats

    ba = stats(rob.geometry, None if cal is None else cal.geometry, data, spec=rob.stiffness,
               stiffness=None if cal is None else cal.stiffness, stations=None if cal is None else cal.station_frames)
    unclosed: dict = {"before": [], "after": None}
    for stage in ("before", "after"):
        if ba[stage] is None:
            continue
        n_bad = ba[stage]["n_poses"] - ba[stage]["n_closed"]
        unclosed[stage] = []
        if n_bad:
            from iwr_calib.model import kinematics as K

            geom = rob.geometry if stage == "before" else cal.geometry
            ok = K.tool_poses(geom.copy(base=np.eye(4)), data.q, data.legs, raise_on_failure=False).converged
            unclosed[stage] = [int(r) for r in data.rows[~ok]]
            which = "the nominal robot" if stage == "before" else "the calibrated robot"
            warn_rows(data_path, unclosed[stage], f"{UNCLOSED.replace('closed', 'closed with ' + which, 1)}; "
                      "pose left out of the statistics")
    return dict(ba, unclosed_rows=unclosed)


def analyse(rob, data, *, model, objective, noise, data_path=None):
    """``(Identifiability, objective kind, unclosed rows, robot)`` of the IWR on ``data``."""
    from iwr_calib.calibrate.identify import analyse_data

    ident, kind, unclosed = analyse_data(rob, data, model=model or "full", objective=objective, noise=noise)
    if unclosed:
        warn_rows(data_path or data.source, unclosed, f"{UNCLOSED}; pose left out of the analysis")
    return ident, kind, unclosed, rob
