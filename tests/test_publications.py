"""The publications' tables transcribed in data/ (iwr_calib.thesis.publications): complete, consistent with
the thesis and with our preset errors, and set beside our models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iwr_calib.thesis import publications as P

#: Thesis Table 3 rows 1-24 as printed in the thesis (assumed, posterior mean; mm / deg), typed from the
#: thesis text independently of data/publication6_table1.csv.
THESIS_TABLE3_ROWS_1_24 = [
    (0.0782, 0.07819), (0.0571, 0.0571), (-0.048, -0.048), (0.0417, 0.04173), (-0.2164, -0.2164), (-0.4451, -0.4451),
    (0.1681, 0.1681), (-0.3857, -0.38564), (0.0213, 0.0213), (0.0794, 0.0794), (0.0464, 0.0464), (0.0345, 0.03449),
    (-0.0654, -0.06538), (0.0687, 0.068645), (0.0928, 0.092879), (0.0448, 0.044815), (-0.0942, -0.09425),
    (-0.0731, -0.07301), (0.0229, 0.02291), (0.0133, 0.013246), (-0.0136, -0.01367), (-0.0752, -0.07518),
    (-0.0976, -0.09765), (0.0167, 0.016552)]


def test_tables_are_complete_and_share_the_preset_errors():
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.model.robot import load_robot

    robot = load_robot("thesis_dh")
    em = EM.make_error_model("dh54", robot.geometry, robot.config)
    names = [p.name for p in em.parameters]
    for name in P.TABLES:
        rows = P.load_table(name)
        got = [r["parameter"] for r in rows]
        assert sorted(got) == sorted(names) and got[12:] == names[12:], name     # all 54 (hexapod in our order)
    check = P._preset_check(em)
    assert all(c["rows"] == 54 and c["max_difference"] < 1e-15 for c in check.values()), check


def test_publication6_table1_is_thesis_table3():
    rows = P.load_table("publication6_table1")
    assert [(r["preset"], r["posterior_mean"]) for r in rows[:24]] == THESIS_TABLE3_ROWS_1_24
    # the two standard deviations whose exponent the thesis lost ("x 10^o") are printed there
    by = {r["parameter"]: r for r in rows}
    assert by["link3.dh.alpha"]["posterior_std"] == 5.7552e-9 and by["link4.dh.theta"]["posterior_std"] == 1.1837e-5


def test_publication6_prints_the_A_i_in_a_turned_frame():
    from iwr_calib.model.robot import load_robot

    f = P._publication6_frame(load_robot("thesis_dh").geometry.A)
    assert f["max_difference_turned_m"] < 1e-6 < 0.1 < f["max_difference_as_is_m"]


def test_publication1_recovered_every_error_and_so_does_the_first_order_model():
    from iwr_calib.thesis.first_order import first_order_side_by_side

    fo = first_order_side_by_side(n_random=1)
    s = P.publication_summaries(fo)
    p1 = s["publication1"]
    assert len(p1["rows"]) == 54
    assert p1["publication_da4_error_m"] == pytest.approx(-0.445099998348e-3 + 0.4451e-3, abs=1e-15)   # 1.65e-9 mm
    for r in p1["rows"]:
        tol = 1e-9 if r["parameter"].endswith(("theta", "alpha")) else 1e-11       # rad, m
        assert abs(r["publication_error"]) < tol and abs(r["first_order_own_data_error"]) < tol, r
    link4 = [r for r in p1["rows"] if r["parameter"] in ("link4.dh.a", "link4.dh.d")]
    assert min(abs(r["first_order_exact_robot_error"]) for r in link4) > 1e-3      # on an exact robot: > 1 mm off
    p2 = s["publication2"]
    assert p2["rho_a4_a1x"] < -0.95                       # not "not too correlated"
    assert p2["max_abs_rho_alpha1_l5_with_others"] < 0.1
    # Publication 2's and 6's means (the same setting) differ in the unidentifiable group only
    assert p2["p2_vs_p6_null_group_max_mm"] > 10 * p2["p2_vs_p6_other_max_mm"]
    assert math.isclose(np.asarray(p2["fig3_correlation"]).trace(), 4.0)
