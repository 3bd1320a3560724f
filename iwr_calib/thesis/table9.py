"""Thesis Table 9 (POE model, laser tracker, 25 validation poses) in both definitions and both error settings.

The thesis' "RMS" of Table 9 is not a true RMS: a true RMS over 25 poses is at least
``max / sqrt(N)``, and its 3.797 mm maximum would need at least 0.7594 mm against the printed
0.3604 mm.  Two other statistics fit all four printed pairs: ``sqrt(sum_j |e_j|^2) / N`` (the
true RMS divided by ``sqrt(N)``; it lies between ``max / N`` and ``max / sqrt(N)``) and the mean
``|e|`` (between ``max / N`` and ``max``); the thesis does not say which it computed, and neither
is called its definition here.  :func:`table9` computes the true RMS, ``sqrt(sum)/N`` and the mean
from the per-pose errors (independently, not one from another) for

* ``preset``: the thesis' preset errors of Tables 7/8 (model ``poe60``), and
* ``random``: random errors uniform within the manufacturing tolerances
  (:func:`iwr_calib.calibrate.presets.tolerances`), as the POE paper appended to the thesis
  ("within the designed tolerance range", 50 identification poses);

each with 50 identification and 25 validation poses, laser-tracker noise (0.003 mm, 3e-6 rad per
axis), LM calibration of ``poe60`` without base registration (the simulated measurement frame is
S).  "Before" is given twice: the nominal robot in S as the thesis does (``nominal``), and with
its base registered to the validation data (``registered``, the figure of ``iwr-calib demo``).
Errors are against the TRUE validation poses, as in the thesis.  All values SI (m, rad).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["THESIS_TABLE9_SI", "table9", "consistency", "definitions"]

_DEG = math.pi / 180
#: Thesis Table 9 in SI: {quantity: (before, after)}.
THESIS_TABLE9_SI = {"pos_rms_m": (0.3604e-3, 0.001e-3), "pos_max_m": (3.797e-3, 0.0098e-3),
                    "rot_rms_rad": (0.0316 * _DEG, 0.000248 * _DEG), "rot_max_rad": (0.4778 * _DEG, 0.0024 * _DEG)}


def definitions(pos: np.ndarray, rot: np.ndarray) -> dict:
    """Both "RMS" definitions of per-pose position (m) and rotation (rad) errors ``(N,)``.

    ``*_rms_*`` is the true RMS ``sqrt(mean e^2)``; ``*_thesis_*`` is ``sqrt(sum e^2) / N`` (the key
    keeps its first name; it is one of the two statistics that fit the thesis' numbers) and
    ``*_mean_*`` the mean ``|e|``, the other.
    """
    pos, rot = np.asarray(pos, float), np.asarray(rot, float)
    n = len(pos)
    return {"pos_rms_m": float(np.sqrt(np.mean(pos**2))), "pos_thesis_m": float(np.sqrt(np.sum(pos**2)) / n),
            "pos_mean_m": float(np.mean(np.abs(pos))), "pos_max_m": float(np.max(pos)),
            "rot_rms_rad": float(np.sqrt(np.mean(rot**2))), "rot_thesis_rad": float(np.sqrt(np.sum(rot**2)) / n),
            "rot_mean_rad": float(np.mean(np.abs(rot))), "rot_max_rad": float(np.max(rot)), "n_poses": n}


def consistency(n: int = 25) -> dict:
    """Which statistics the thesis' own Table 9 rows can be: for each (quantity, column), the bounds
    ``max/sqrt(N)`` (least true RMS), ``max/N`` (least sqrt(sum)/N and least mean |e|), ``max/sqrt(N)``
    (largest sqrt(sum)/N) and ``max`` (largest mean |e|) against the printed value."""
    out = {}
    for q in ("pos", "rot"):
        unit = "m" if q == "pos" else "rad"
        for col, k in (("before", 0), ("after", 1)):
            rms, mx = THESIS_TABLE9_SI[f"{q}_rms_{unit}"][k], THESIS_TABLE9_SI[f"{q}_max_{unit}"][k]
            out[f"{q}_{col}"] = {"printed": rms, "max": mx, "least_true_rms": mx / math.sqrt(n),
                                 "least_sqrt_sum_over_n": mx / n,
                                 "true_rms_possible": rms >= mx / math.sqrt(n) - 1e-15,
                                 "sqrt_sum_over_n_possible": mx / n <= rms <= mx / math.sqrt(n) + 1e-15,
                                 "mean_abs_possible": mx / n <= rms <= mx + 1e-15}
    return out


def _run(robot, errors: str, seed: int, n_id: int, n_val: int) -> dict:
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.calibrate.objectives import LASER_TRACKER
    from iwr_calib.calibrate.registration import register_base
    from iwr_calib.calibrate.validate import pose_errors
    from iwr_calib.iwr.simulation import simulate

    ex = simulate(robot, model="poe60", errors=errors, n_identification=n_id, n_validation=n_val,
                  noise=LASER_TRACKER, seed=seed)
    cal = calibrate(robot, ex.identification, model="poe60", method="lm", noise=LASER_TRACKER, register=False)
    va, ref = ex.validation, ex.validation_truth
    assert va.position is not None   # simulated: full poses
    g_reg = robot.geometry.copy(base=register_base(robot.geometry, va.q, va.legs, va.position))
    out: dict = {}
    for name, geom in (("before_nominal", robot.geometry), ("before_registered", g_reg), ("after", cal.geometry)):
        e = pose_errors(geom, va, ref)
        if not e["converged"].all():
            raise RuntimeError(f"table 9 ({errors}, {name}): {int((~e['converged']).sum())} poses did not close")
        out[name] = definitions(e["position"], e["rotation"])
    out["after_vs_measured"] = definitions(*(lambda e: (e["position"], e["rotation"]))(pose_errors(cal.geometry, va)))
    out["n_identification"] = n_id
    return out


def table9(robot=None, seed: int = 0, n_identification: int = 50, n_validation: int = 25) -> dict:
    """Both error settings (``preset``, ``random``), both "before" frames and both definitions (SI)."""
    from iwr_calib.model.robot import load_robot
    from iwr_calib.thesis.demo import limit_blas_threads

    robot = robot or load_robot("iwr")
    with limit_blas_threads(1):
        res = {e: _run(robot, "thesis" if e == "preset" else "random", seed, n_identification, n_validation)
               for e in ("preset", "random")}
    return {"settings": res, "thesis": {k: list(v) for k, v in THESIS_TABLE9_SI.items()},
            "thesis_consistency": consistency(n_validation), "seed": seed}
