"""The report's 95 % radius map (issue 26 item 3): r95 = sqrt(chi2_3(0.95) lambda_max) of the predicted
tool-position covariance, against predict --uncertainty's own columns and a closed form."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest
from scipy import stats

from iwr_calib.cli.app import main
from iwr_calib.present.report_uncertainty import CHI2_3_95, radius95


def test_radius_in_closed_form():
    assert CHI2_3_95 == pytest.approx(stats.chi2.ppf(0.95, 3), rel=1e-12)
    R = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    S = R @ np.diag([1e-12, 4e-12, 9e-12]) @ R.T                  # semi-axis std 1, 2, 3 um
    assert radius95(S[None])[0] == pytest.approx(np.sqrt(CHI2_3_95) * 3e-6, rel=1e-9)
    # 95 % of Gaussian draws fall inside the ellipsoid whose largest semi-axis this is; inside the
    # sphere of that radius at least as many
    x = np.random.default_rng(2).multivariate_normal(np.zeros(3), S, 200_000)
    assert np.mean(np.linalg.norm(x, axis=1) <= radius95(S[None])[0]) >= 0.95


def test_report_map_matches_predict_uncertainty(tmp_path):
    assert main(["simulate", "--poses", "40", "--validation-poses", "4", "--seed", "5", "--out", str(tmp_path / "s")]) == 0
    assert main(["calibrate", str(tmp_path / "s" / "identification.csv"), "--out", str(tmp_path / "c.json"),
                 "--quiet"]) == 0
    assert main(["report", str(tmp_path / "c.json"), "--out", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "report.html").read_text()
    body = re.search(r'<section id="uncertainty">(.*?)</section>', html, re.S).group(1)
    table = dict(re.findall(r'<td class="l">(median|95th percentile|max)</td><td>([0-9.]+)</td>', body))
    # the same radius from predict --uncertainty's cov_xx..cov_zz at the validation readings: same scale
    assert main(["predict", str(tmp_path / "s" / "validation.csv"), "--calibration", str(tmp_path / "c.json"),
                 "--out", str(tmp_path / "p.csv"), "--uncertainty"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "p.csv", newline="")))
    S = np.array([[[float(r["cov_xx"]), float(r["cov_xy"]), float(r["cov_xz"])],
                   [float(r["cov_xy"]), float(r["cov_yy"]), float(r["cov_yz"])],
                   [float(r["cov_xz"]), float(r["cov_yz"]), float(r["cov_zz"])]] for r in rows])
    r_pred = radius95(S) * 1e6
    # the report's covariance function at the same readings gives predict's numbers (written to 12+ digits)
    from iwr_calib.calibrate.calfile import load_calibration
    from iwr_calib.calibrate.iwr_uncertainty import prediction_covariances

    q = np.array([[float(r[c]) for c in ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")] for r in rows])
    S_report = prediction_covariances(load_calibration(tmp_path / "c.json"), q)["tool_position"]
    np.testing.assert_allclose(radius95(S_report) * 1e6, r_pred, rtol=1e-6)
    assert 0.2 < np.median(r_pred) / float(table["median"]) < 5.0
    assert float(table["median"]) <= float(table["95th percentile"]) <= float(table["max"])
    assert "95 % radius map" in body


def test_serial_report_map_is_predict_uncertainty_over_its_workspace(tmp_path, capsys):
    """The same section for a serial robot: the table's median / 95th percentile / max are those of
    the radii that ``predict --uncertainty`` gives at the family's 200 workspace readings (seed 0)."""
    from cli_run import ok
    from iwr_calib.family.registry import resolve

    ok(capsys, "simulate", "--robot", "ur5", "--out", tmp_path / "s", "--poses", "40", "--validation-poses", "4",
       "--seed", "5")
    ok(capsys, "calibrate", tmp_path / "s" / "identification.csv", "--robot", "ur5", "--out", tmp_path / "c.json")
    ok(capsys, "report", tmp_path / "c.json", "--out", tmp_path / "rep")
    html = (tmp_path / "rep" / "report.html").read_text()
    body = re.search(r'<section id="uncertainty">(.*?)</section>', html, re.S).group(1)
    table = dict(re.findall(r'<td class="l">(median|95th percentile|max)</td><td>([0-9.]+)</td>', body))
    fam = resolve("ur5")
    cal = fam.load_calibration(tmp_path / "c.json")
    rob = fam.robot_for(None, None, cal)
    q = fam.report_workspace(rob, cal, 200, 0)
    with open(tmp_path / "w.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(rob.joint_names)
        w.writerows(q.tolist())
    ok(capsys, "predict", tmp_path / "w.csv", "--calibration", tmp_path / "c.json", "--out", tmp_path / "p.csv",
       "--uncertainty")
    rows = list(csv.DictReader(open(tmp_path / "p.csv", newline="")))
    assert len(rows) == 200
    S = np.array([[[float(r["cov_xx"]), float(r["cov_xy"]), float(r["cov_xz"])],
                   [float(r["cov_xy"]), float(r["cov_yy"]), float(r["cov_yz"])],
                   [float(r["cov_xz"]), float(r["cov_yz"]), float(r["cov_zz"])]] for r in rows])
    r = radius95(S) * 1e6
    assert table == {"median": f"{np.median(r):.2f}", "95th percentile": f"{np.percentile(r, 95):.2f}",
                     "max": f"{np.max(r):.2f}"}
    assert "95 % radius map" in body
