"""The serial report's "compensation" page (issue 20 item 5): nominal vs calibrated joint commands
for the validation poses and the predicted error of sending the nominal ones.

A six-joint URDF (UR-like, no meshes) keeps it fast.  Checks against independent computations:
the commands reproduce the desired poses under their own model (forward kinematics, not the
inverse kinematics' own residual), and the predicted error of nominal commands equals, to first
order, the difference of the calibrated and the nominal models at the measured readings.
"""

from __future__ import annotations

import contextlib
import io
import re

import numpy as np
import pytest

from iwr_calib import cli

AXES = ["0 0 1", "0 1 0", "0 1 0", "0 1 0", "0 0 1", "0 1 0"]
ORIGINS = ["0 0 0.09", "0 0.13 0", "0.42 -0.12 0", "0.39 0 0", "0 0.09 0", "0 0 0.09"]


def six_r() -> str:
    links = "".join(f'<link name="l{k}"/>' for k in range(7)) + '<link name="tool0"/>'
    joints = "".join(
        f'<joint name="j{k + 1}" type="revolute"><parent link="l{k}"/><child link="l{k + 1}"/>'
        f'<origin xyz="{ORIGINS[k]}" rpy="0 0 0"/><axis xyz="{AXES[k]}"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>' for k in range(6))
    joints += ('<joint name="t" type="fixed"><parent link="l6"/><child link="tool0"/>'
               '<origin xyz="0 0.08 0" rpy="0 0 0"/></joint>')
    return f'<?xml version="1.0"?>\n<robot name="six">{links}{joints}</robot>\n'


def call(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main([str(a) for a in argv])
    assert rc == 0, err.getvalue()
    return out.getvalue()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial_comp")
    (d / "six.urdf").write_text(six_r())
    call("simulate", "--robot", d / "six.urdf", "--poses", 40, "--validation-poses", 12, "--seed", 4,
         "--noise", "1e-5,2e-5", "--out", d / "sim")
    call("calibrate", d / "sim" / "identification.csv", "--robot", d / "six.urdf", "--out", d / "cal.json")
    return d


def _models(d):
    from iwr_calib.serial.calfile import load_serial_calibration
    from iwr_calib.serial.calibration import register_serial_base
    from iwr_calib.serial.csvdata import read_serial_csv

    cal = load_serial_calibration(d / "cal.json")
    data = read_serial_csv(d / "sim" / "validation.csv", cal.robot)
    rob = cal.robot
    nominal = rob.perturbed_model(rob.zero(), register_serial_base(rob, data.q, data.p))
    T = np.repeat(np.eye(4)[None], data.n, axis=0)
    T[:, :3, :3], T[:, :3, 3] = data.R[:, 0], data.p[:, 0]
    return cal, data, nominal, T


def test_summary_against_forward_kinematics(run):
    from iwr_calib.deploy.serial_compensation_report import frame_poses, serial_compensation_summary
    from iwr_calib.deploy.serial_ik import serial_ik

    cal, data, nominal, T = _models(run)
    rob, frame = cal.robot, cal.robot.target_frame_names()[0]
    table, fig = serial_compensation_summary(rob, cal.model, nominal, data.q, frame=frame, T_desired=T)
    assert table["n_poses"] == table["n_solved"] == 12 and fig is not None
    # the commands put their own model exactly at the desired poses (forward kinematics)
    for model in (cal.model, nominal):
        cmd = serial_ik(rob, model, T, frame=frame, q0=data.q)
        X = frame_poses(rob, model, cmd.q, frame)
        assert np.max(np.abs(X[:, :3, 3] - T[:, :3, 3])) < 1e-9
    q_cal = serial_ik(rob, cal.model, T, frame=frame, q0=data.q).q
    q_nom = serial_ik(rob, nominal, T, frame=frame, q0=data.q).q
    corr = np.array([p["correction"] for p in table["per_pose"]])
    np.testing.assert_allclose(corr, q_cal - q_nom, atol=1e-12)
    # a few mrad for sub-mm errors, tens near a singularity (seed 4: 0.052 rad at the pose whose joint Jacobian has
    # condition number 124, 2-12 mrad at the others), not a branch change (~pi)
    assert np.max(np.abs(corr)) < 0.1
    # predicted error of nominal commands = the model difference at the measured readings, to first order
    A = rob.target_poses(data.q, model=cal.model)[:, 0]
    B = rob.target_poses(data.q, model=nominal)[:, 0]
    first_order = np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1)
    err = np.array([p["position_error_m"] for p in table["per_pose"]])
    assert 1e-4 < np.sqrt(np.mean(err ** 2)) < 5e-3             # the "before" error of a 0.5 mm robot
    np.testing.assert_allclose(err, first_order, rtol=0.03, atol=2e-6)
    assert table["nominal_commands_pos_rms_m"] == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=1e-12)
    assert table["nominal_commands_rot_rms_rad"] is not None and table["units"] == ["rad"] * 6
    # and it is the "before" of validate (nominal robot, base registered) up to the 10 um noise
    from iwr_calib.jobs.validate import validate_file

    before = validate_file(str(run / "sim" / "validation.csv"), str(run / "cal.json"))["before"]
    assert table["nominal_commands_pos_rms_m"] == pytest.approx(before["pos_rms_m"], rel=0.05)
    assert table["nominal_commands_rot_rms_rad"] == pytest.approx(before["rot_rms_rad"], rel=0.05)


def test_report_has_the_compensation_page(run):
    out = call("report", run / "cal.json", "--data", run / "sim" / "validation.csv", "--out", run / "rep")
    assert "report.html" in out
    html = (run / "rep" / "report.html").read_text()
    m = re.search(r'<section[^>]*id="compensation".*?</section>', html, re.S)
    assert m, "no compensation section"
    page = m.group(0)
    assert "measured poses of target1" in page and "position error of sending nominal commands (mm)" in page
    assert "correction of j6" in page and "<img" in page
    cal, data, nominal, T = _models(run)
    from iwr_calib.deploy.serial_compensation_report import serial_compensation_summary

    table, _ = serial_compensation_summary(cal.robot, cal.model, nominal, data.q,
                                           frame=cal.robot.target_frame_names()[0], T_desired=T, figure=False)
    assert f"<td>{table['nominal_commands_pos_rms_m'] * 1e3:.4f}</td>" in page
