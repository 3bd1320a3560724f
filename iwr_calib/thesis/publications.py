"""The publications' own tables (appended to the thesis), read from ``data/`` and set beside ours.

* Publication 6, Table 1 (``publication6_table1.csv``): the 54-parameter DH model by MCMC without
  noise, all 54 rows (the thesis' Table 3, whose rows 25-54 the transcribed thesis text lacks);
* Publication 1, Tables 2-3 (``publication1_tables_2_3.csv``): DE on the DH hybrid model, all 54
  errors recovered from 15 noise-free poses (76-90 of 100);
* Publication 2, Table 1 (``publication2_table1.csv``): MCMC posterior means of the 54 errors,
  "not too correlated" (its Fig. 3).

:func:`publication_summaries` computes what ``iwr-calib thesis`` prints about them: the preset
errors of every table against :func:`iwr_calib.calibrate.presets.thesis_errors` (one set of errors
throughout), Publication 6's A_i frame, Publication 1 beside the first-order and the exact models
(:mod:`iwr_calib.thesis.first_order`), and Publication 2's means and correlations beside the
linearised posterior of the exact model.  Values are in the tables' units (mm, deg) where a key
says so, SI otherwise.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from iwr_calib.model.config import DATA_DIR

__all__ = ["TABLES", "load_table", "to_si", "publication_summaries", "publication1_rows"]

TABLES = {"publication6_table1": DATA_DIR / "publication6_table1.csv",
          "publication1_tables_2_3": DATA_DIR / "publication1_tables_2_3.csv",
          "publication2_table1": DATA_DIR / "publication2_table1.csv"}
_TEXT = ("symbol", "parameter")

#: The four parameters of Publication 2's Fig. 3 ("not too correlated").
FIG3_PARAMETERS = ("link1.dh.alpha", "link4.dh.a", "A1.point.x", "l5.offset")


def load_table(name: str, path: str | Path | None = None) -> list[dict]:
    """Rows of a transcribed table (``#`` lines are comments); numbers as floats, as printed."""
    lines = [ln for ln in Path(path or TABLES[name]).read_text(encoding="utf-8").splitlines()
             if ln and not ln.startswith("#")]
    return [{k: (v if k in _TEXT else float(v)) for k, v in row.items()} for row in csv.DictReader(lines)]


def to_si(parameter: str, value: float) -> float:
    """A printed value of ``parameter`` (mm or degrees) in SI (m or rad)."""
    angle = parameter.endswith(("theta", "alpha"))
    return value * (math.pi / 180 if angle else 1e-3)


def _preset_check(em) -> dict:
    """Largest |printed preset - our preset| (SI) of each table, and the number of rows."""
    from iwr_calib.calibrate.presets import thesis_errors

    ours = dict(zip((p.name for p in em.parameters), thesis_errors(em)))
    out = {}
    for name, col in (("publication6_table1", "preset"), ("publication1_tables_2_3", "preset"),
                      ("publication2_table1", "assumed")):
        rows = load_table(name)
        out[name] = {"rows": len(rows), "max_difference": max(abs(to_si(r["parameter"], r[col]) - ours[r["parameter"]])
                                                              for r in rows)}
    return out


def _publication6_frame(nominal_A: np.ndarray) -> dict:
    """Publication 6 prints the A_i in a frame turned by -90 deg about z: (x, y) -> (y, -x) of ours."""
    rows = {r["parameter"]: r["nominal"] for r in load_table("publication6_table1")}
    printed = np.array([[rows[f"A{i}.point.{a}"] for a in "xyz"] for i in range(1, 7)]) * 1e-3
    turned = np.column_stack([nominal_A[:, 1], -nominal_A[:, 0], nominal_A[:, 2]])
    return {"max_difference_turned_m": float(np.max(np.abs(printed - turned))),
            "max_difference_as_is_m": float(np.max(np.abs(printed - nominal_A)))}


def publication1_rows(fo: dict, em) -> list[dict]:
    """Publication 1's 54 rows next to the first-order model on its own data and on an exact robot's.

    ``fo`` is :func:`iwr_calib.thesis.first_order.first_order_side_by_side`; errors in SI.
    """
    names = [p.name for p in em.parameters]
    own, real = np.array(fo["fits"]["first_order"]["theta"]), np.array(fo["fits"]["exact"]["theta"])
    out = []
    for r in load_table("publication1_tables_2_3"):
        j = names.index(r["parameter"])
        preset = to_si(r["parameter"], r["preset"])
        out.append({"table": int(r["table"]), "no": int(r["no"]), "symbol": r["symbol"], "parameter": r["parameter"],
                    "preset": preset, "publication_error": to_si(r["parameter"], r["identified"]) - preset,
                    "first_order_own_data_error": float(own[j] - preset),
                    "first_order_exact_robot_error": float(real[j] - preset)})
    return out


def _publication2(robot, seed: int) -> dict:
    """Publication 2's means beside Publication 6's (the same setting), and the correlations of its Fig. 3's
    parameters in the linearised posterior of the exact dh54 (100 noise-free poses, laser-tracker weights,
    a Gaussian prior of 10x the tolerances as notebook 03)."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.objectives import LASER_TRACKER, Objective
    from iwr_calib.calibrate.presets import thesis_errors, tolerances
    from iwr_calib.iwr.simulation import simulate

    p2 = {r["parameter"]: r for r in load_table("publication2_table1")}
    p6 = {r["parameter"]: r for r in load_table("publication6_table1")}
    null_group = [n for n in p2 if n.startswith("A") or n.startswith("link4")]
    lengths = [n for n in p2 if not n.endswith(("theta", "alpha"))]

    def worst(table, group, col):
        return max(abs(table[n][col] - table[n]["assumed" if "assumed" in table[n] else "preset"]) for n in group)

    ex = simulate(robot, model="dh54", errors="thesis", n_identification=100, n_validation=1, noise=None, seed=seed)
    em = EM.make_error_model("dh54", robot.geometry, robot.config)
    J = Objective(ex.identification, "inverse", LASER_TRACKER).jacobian(em, thesis_errors(em))
    cov = np.linalg.inv(J.T @ J + np.diag(1.0 / (10 * tolerances(em)) ** 2))
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    names = [p.name for p in em.parameters]
    ix = [names.index(n) for n in FIG3_PARAMETERS]
    in_group = [n for n in null_group if n in lengths]
    outside = [n for n in lengths if n not in null_group]
    return {"fig3_parameters": list(FIG3_PARAMETERS), "fig3_correlation": corr[np.ix_(ix, ix)].tolist(),
            "rho_a4_a1x": float(corr[names.index("link4.dh.a"), names.index("A1.point.x")]),
            "max_abs_rho_alpha1_l5_with_others": float(max(abs(corr[ix[0], ix[k]]) for k in (1, 2, 3))),
            "p2_null_group_length_error_max_mm": worst(p2, in_group, "posterior_mean"),
            "p2_other_length_error_max_mm": worst(p2, outside, "posterior_mean"),
            "p6_null_group_length_error_max_mm": worst(p6, in_group, "posterior_mean"),
            "p6_other_length_error_max_mm": worst(p6, outside, "posterior_mean"),
            "p2_vs_p6_null_group_max_mm": max(abs(p2[n]["posterior_mean"] - p6[n]["posterior_mean"]) for n in in_group),
            "p2_vs_p6_other_max_mm": max(abs(p2[n]["posterior_mean"] - p6[n]["posterior_mean"]) for n in outside),
            "n_null_group": len(null_group)}


def publication_summaries(fo: dict, seed: int = 0) -> dict:
    """Everything ``iwr-calib thesis`` says about Publications 1, 2 and 6 (``fo``: the first-order side by side)."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.model.robot import load_robot

    robot = load_robot("thesis_dh")
    em = EM.make_error_model("dh54", robot.geometry, robot.config)
    p1 = publication1_rows(fo, em)
    link4 = [r for r in p1 if r["parameter"].startswith("link4")]
    rest = [r for r in p1 if not r["parameter"].startswith("link4")]
    return {"presets": _preset_check(em), "publication6_frame": _publication6_frame(robot.geometry.A),
            "publication1": {"rows": p1,
                             "publication_link4_error_max": max(abs(r["publication_error"]) for r in link4
                                                               if r["parameter"].endswith((".a", ".d"))),
                             "publication_other_length_error_max": max(abs(r["publication_error"]) for r in rest
                                                                       if not r["parameter"].endswith(("theta", "alpha"))),
                             "publication_da4_error_m": next(r["publication_error"] for r in p1
                                                             if r["parameter"] == "link4.dh.a")},
            "publication2": _publication2(robot, seed)}
