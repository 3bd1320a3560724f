"""Gaussian priors on serial-robot parameters (MAP) and their scale chosen by cross-validation.

Real data carry unmodelled errors (compliance, backlash, marker wobble): with 20-30 poses a
complete model over-fits.  A prior ``theta_i ~ N(0, (scale * s_i)^2)`` on the joint parameters
shrinks the fit towards the nominal robot.  Default ``s_i`` (physical units, per joint):

* joint placement translations ``tx, ty, tz``: 1 mm;
* joint placement rotations ``rx, ry, rz``: 1 mrad (0.057 deg);
* joint offsets: 1 mrad (revolute/continuous), 1 mm (prismatic).

The base (where the tracker stood) and the targets (where the markers are mounted) get no prior.
:func:`cross_validate_prior` picks ``scale`` on a grid by K-fold cross-validation of the pooled
held-out position error (``inf`` = no prior, plain least squares, is always a candidate).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.serial.calibration import calibrate_serial
from iwr_calib.serial.robot import SerialRobot

#: Default prior standard deviations (SI): placement translation (m), rotation (rad), offset.
PRIOR_TRANSLATION = 1e-3
PRIOR_ROTATION = 1e-3
PRIOR_OFFSET_REVOLUTE = 1e-3
PRIOR_OFFSET_PRISMATIC = 1e-3
#: Candidate scales of the cross-validation (inf: no prior).
SCALES = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0, np.inf)


def default_prior_std(robot: SerialRobot, scale: float = 1.0) -> np.ndarray:
    """Prior std per parameter ``(n_parameters,)`` in SI, ``inf`` for base and targets."""
    s = np.full(robot.n_parameters, np.inf)
    for i, p in enumerate(robot.parameters):
        if p.element not in robot.joint_names:
            continue
        if p.kind == "offset":
            kind = robot.kinds[robot.joint_names.index(p.element)]
            s[i] = PRIOR_OFFSET_PRISMATIC if kind == "prismatic" else PRIOR_OFFSET_REVOLUTE
        else:
            s[i] = PRIOR_ROTATION if p.axis.startswith("r") else PRIOR_TRANSLATION
    return s * scale


def heldout_position_errors(robot: SerialRobot, cal, q, p_targets) -> np.ndarray:
    """Position error norms (m) of every seen target of held-out poses ``(n_seen,)``."""
    T = robot.target_poses(q, model=cal.model)
    e = np.linalg.norm(T[..., :3, 3] - np.asarray(p_targets), axis=2)
    return e[np.isfinite(e)]


def cross_validate_prior(robot: SerialRobot, q, p_targets, R_targets=None, *, scales=SCALES, folds: int = 5,
                         seed: int = 0, extra_std=None, **kw) -> dict:
    """K-fold cross-validation of the prior scale: ``{"scale", "rms_m" per scale, "folds"}``.

    ``kw`` go to :func:`calibrate_serial` (noise, model, reject_outliers...); ``extra_std``: fixed
    prior std (e.g. of targets) combined with every candidate.  Returns the scale
    with the smallest pooled held-out position rms (``inf``: no prior).
    """
    q = np.asarray(q, dtype=float)
    n = len(q)
    folds = int(min(max(folds, 2), n))
    order = np.random.default_rng(seed).permutation(n)
    parts = np.array_split(order, folds)
    results = {}
    for s in scales:
        errs = []
        for test in parts:
            train = np.setdiff1d(order, test)
            prior = None if not np.isfinite(s) else default_prior_std(robot, s)
            if extra_std is not None and np.isfinite(extra_std).any():
                prior = np.minimum(extra_std, np.inf if prior is None else prior)
            cal = calibrate_serial(robot, q[train], p_targets=p_targets[train],
                                   R_targets=None if R_targets is None else R_targets[train], prior_std=prior, **kw)
            errs.append(heldout_position_errors(robot, cal, q[test], p_targets[test]))
        e = np.concatenate(errs)
        results[float(s)] = float(np.sqrt(np.mean(e ** 2)))
    best = min(results, key=lambda k: (results[k], -k))
    return {"scale": best, "rms_m": {("inf" if not np.isfinite(k) else repr(k)): v for k, v in results.items()},
            "folds": folds, "seed": seed}
