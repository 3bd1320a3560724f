"""The ``iwr-calib identifiability`` job, for every robot family: what measured data can determine.

The family builds its calibration problem on the data at the (registered) nominal robot and the
shared analysis (:func:`iwr_calib.calibrate.identifiability.analyse`) gives the rank, condition
number, identifiable parameters, the lost directions in words and the observability indices.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.errors import about
from iwr_calib.jobs.common import family_of, idle_readings
from iwr_calib.measure.dataset import LASER_TRACKER, AnyNoise


def identifiability_file(data_path: str, *, robot: str | None = None, units: str = "si", model: str | None = None,
                         objective: str = "auto", noise: AnyNoise = LASER_TRACKER, targets: str | None = None,
                         tip: str | None = None, family=None):
    """Identifiability of measured data: ``(Identifiability, summary dict)``.

    The dict is the JSON of ``iwr-calib identifiability --json`` (rank, condition number,
    identifiable parameters, lost directions in words, observability indices O1-O5, joints that
    never moved, rows left out because the robot could not be evaluated there; for data under load
    (``fx..mz``) ``stiffness``: the joints whose compliance the loads determine and those they do not).
    """
    fam = family_of(family, robot)
    fam.check_model(model)
    rob = fam.load_robot(robot, tip=tip)
    data = fam.read_data(rob, data_path, units=units, targets=targets)
    with about(data_path):
        ident, kind, unclosed, rob = fam.analyse(rob, data, model=model, objective=objective, noise=noise)
    used = ~np.isin(data.rows, unclosed)
    d = ident.to_dict()
    d.update({"model": model or fam.default_model, "objective": kind, "n_poses": int(used.sum()),
              "robot": rob.name, **fam.describe(rob),
              "joints_never_moved": idle_readings(fam.reading_names(rob), data.readings[used]),
              "unclosed_rows": list(unclosed)})
    stiffness = stiffness_summary(ident)
    if stiffness is not None:
        d["stiffness"] = stiffness
    return ident, d


def stiffness_summary(ident) -> dict | None:
    """Which joint compliances (parameters of kind ``compliance``: data under load) the data determine:
    ``{"determined": [joints], "not_determined": [joints]}``, None without any."""
    comp = [i for i, p in enumerate(ident.parameters) if p.kind == "compliance"]
    if not comp:
        return None
    ok = set(int(i) for i in ident.identifiable)
    return {"determined": [ident.parameters[i].element for i in comp if i in ok],
            "not_determined": [ident.parameters[i].element for i in comp if i not in ok]}
