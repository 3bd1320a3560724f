"""``iwr-calib compensate`` and the report's compensation summary, for every robot family
(:mod:`iwr_calib.jobs.compensate`, :mod:`iwr_calib.deploy.poses`, :mod:`iwr_calib.deploy.compensation_report`).

The ``family`` fixture runs each test on a simulated, calibrated IWR and on a simulated,
calibrated UR5 (example-robot-data), with their true robots known (``compensation_cases``).
What is checked, and against what:

* round trip: ``predict`` of the written commands gives the desired poses back to 1e-9 m / 1e-9
  rad, and the TRUE robot (its own forward kinematics, an independent Newton solve or plain
  Pinocchio) reaches them to the calibration's held-out accuracy; the file's columns and
  ``poses_row``;
* an unreachable row: exit 3, one warning naming the row and the family's reason, the other rows
  written;
* every output checked before any work: an existing output, an input given as output;
* bad POSES.csv files and options: exit 2 with one line naming file, row and column;
* the reader: mm-deg files read as SI (converted here by hand), blank lines counted in the rows;
* the summary of the report: its corrections against the solvers called directly, its predicted
  error of nominal commands against the TRUE robot's error at those commands, against
  ``validate``'s "before" and to first order against the difference of the two models;
* the capability refuses a load (wrench) until loads are modelled.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from compensation_cases import commands, iwr_case, pose_columns, read_csv, run, ur5_case, write_poses
from iwr_calib.errors import ConfigError, UserError
from iwr_calib.family.protocol import DesiredPoses
from iwr_calib.model import se3


@pytest.fixture(scope="module", params=["iwr", "ur5"])
def family(request, tmp_path_factory):
    if request.param == "ur5":
        pytest.importorskip("example_robot_data")
    d = tmp_path_factory.mktemp(request.param)
    return iwr_case(d) if request.param == "iwr" else ur5_case(d)


def validation_desired(family) -> DesiredPoses:
    """Desired poses = the measured validation poses, start readings as measured (the report's page)."""
    return DesiredPoses(T=family.val_T, p=family.val_T[:, :3, 3], frame=family.val_frame, slot=family.val_slot,
                        start=family.val_start, start_names=family.start_names, kept=family.kept)


# ----------------------------------------------------------------------------- the command
def test_round_trip_through_predict_and_the_true_robot(family, tmp_path, capsys):
    T = family.T[:6]
    poses = write_poses(tmp_path / "poses.csv", T)
    cmds, pred = tmp_path / "commands.csv", tmp_path / "pred.csv"
    rc, out, err = run(capsys, "compensate", poses, "--calibration", family.cal_path, "--out", cmds)
    assert rc == 0, err
    assert f"compensated 6 of 6 {family.label} poses" in out and str(cmds) in out
    rows = read_csv(cmds)
    assert list(rows[0]) == list(family.names) + ["id", "poses_row"]
    assert [r["id"] for r in rows] == [f"p{i}" for i in range(1, 7)]
    assert [r["poses_row"] for r in rows] == [str(i) for i in range(1, 7)]
    rc, _, err = run(capsys, "predict", cmds, "--calibration", family.cal_path, "--out", pred)
    assert rc == 0, err
    back = pose_columns(pred, family.predict_tool)
    assert np.abs(back[:, :3, 3] - T[:, :3, 3]).max() < 1e-9
    assert se3.rotation_error(back[:, :3, :3], T[:, :3, :3]).max() < 1e-9
    # the TRUE robot at the commands: the calibration's accuracy
    reached = family.true_tool(commands(cmds, family.names))
    e = np.linalg.norm(reached[:, :3, 3] - T[:, :3, 3], axis=1)
    print(family.name, "true robot at the commands: max %.3g m, held out max %.3g m" % (e.max(), family.held_out))
    assert e.max() < 2 * family.held_out < 4e-5


def test_unreachable_row_exit_3_others_written(family, tmp_path, capsys):
    T = family.T[:4].copy()
    T[2] = family.far(T[2:3])[0]
    cmds = tmp_path / "commands.csv"
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "poses.csv", T), "--calibration",
                       family.cal_path, "--out", cmds)
    assert rc == 3, err
    assert re.search(f"row 3: cannot be reached: {family.far_reason}", err) and "row 1" not in err and "row 2" not in err
    assert len([ln for ln in err.splitlines() if "cannot be reached" in ln]) == 1
    assert f"compensated 3 of 4 {family.label} poses" in out
    rows = read_csv(cmds)
    assert [r["poses_row"] for r in rows] == ["1", "2", "4"] and [r["id"] for r in rows] == ["p1", "p2", "p4"]


def test_outputs_are_checked_before_any_work(family, tmp_path, capsys):
    out = tmp_path / "existing.csv"
    out.write_text("precious\n")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    rc, _, err = run(capsys, "compensate", empty, "--calibration", family.cal_path, "--out", out)
    assert rc == 2 and "already exists" in err and "empty" not in err.replace(str(empty), "")
    assert out.read_text() == "precious\n"
    poses = write_poses(tmp_path / "poses.csv", family.T[:2])
    text, cal_text = poses.read_text(), family.cal_path.read_text()
    for target in (poses, family.cal_path):
        rc, _, err = run(capsys, "compensate", poses, "--calibration", family.cal_path, "--out", target, "--force")
        assert rc == 2 and "refusing to overwrite the input file" in err and len(err.strip().splitlines()) == 1
    assert poses.read_text() == text and family.cal_path.read_text() == cal_text


def _pose_row(T) -> list[str]:
    return [repr(float(v)) for v in np.concatenate([T[:3, 3], se3.matrix_to_quat(T[:3, :3])])]


BAD_FILES = {
    "no_pose": (lambda r, s: "a,b\n1,2\n", "desired pose columns"),
    "nan": (lambda r, s: f"x,y,z,qx,qy,qz,qw\n{','.join(r)}\n{r[0]},nan,{','.join(r[2:])}\n",
            "row 2, column y: 'nan' is not a finite number"),
    "text": (lambda r, s: f"x,y,z,qx,qy,qz,qw\n{','.join(r)}\n{r[0]},abc,{','.join(r[2:])}\n",
             "row 2, column y: 'abc' is not a number"),
    "blank_lines_counted": (lambda r, s: f"x,y,z,qx,qy,qz,qw\n{','.join(r)}\n\n{r[0]},abc,{','.join(r[2:])}\n",
                            "row 3, column y"),
    "zero_quat": (lambda r, s: f"x,y,z,qx,qy,qz,qw\n{','.join(r[:3])},0,0,0,0\n",
                  "row 1, columns qx,qy,qz,qw: the quaternion is zero"),
    "half_quat": (lambda r, s: f"x,y,z,qx,qy,qz\n{','.join(r[:6])}\n", "orientation columns qw are missing"),
    "short_row": (lambda r, s: f"x,y,z,qx,qy,qz,qw\n{','.join(r[:6])}\n",
                  "row 1: 6 cells, but the header has 7 columns"),
    "two_frames": (lambda r, s: f"x,y,z,qx,qy,qz,qw,x1,y1,z1\n{','.join(r)},{','.join(r[:3])}\n", "one frame per file"),
    "header_only": (lambda r, s: "x,y,z,qx,qy,qz,qw\n", "has a header line but no data rows"),
    "empty": (lambda r, s: "\n\n", "the file is empty"),
    "undeclared_target": (lambda r, s: f"x7,y7,z7,qx7,qy7,qz7,qw7\n{','.join(r)}\n", "declares no target 7"),
    "millimetres": (lambda r, s: f"x,y,z,qx,qy,qz,qw\n{','.join(repr(float(v) * 1e4) for v in r[:3])},0,0,0,1\n",
                    "looks like millimetres; use --units mm-deg"),
    "twice": (lambda r, s: f"x,y,z,qx,qy,qz,qw,x\n{','.join(r)},1\n", "column 'x' appears twice"),
    "some_start": (lambda r, s: f"x,y,z,qx,qy,qz,qw,{s[0]}\n{','.join(r)},0\n", "columns {rest} are missing"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_poses_file_is_one_line_exit_2(family, tmp_path, capsys, case):
    make, needle = BAD_FILES[case]
    p = tmp_path / "poses.csv"
    p.write_text(make(_pose_row(family.T[0]), family.start_names))
    needle = needle.replace("{rest}", ",".join(family.start_names[1:]))
    rc, _, err = run(capsys, "compensate", p, "--calibration", family.cal_path, "--out", tmp_path / "c.csv")
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith(f"iwr-calib: error: {p}: "), err
    assert needle in lines[0], lines[0]
    assert not (tmp_path / "c.csv").exists()


def test_bad_options_are_one_line_exit_2(family, tmp_path, capsys):
    poses = write_poses(tmp_path / "poses.csv", family.T[:1])
    for extra, needle in family.bad_options:
        rc, _, err = run(capsys, "compensate", poses, *extra, "--out", tmp_path / "c.csv")
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and needle in lines[0], (extra, err)
    assert not (tmp_path / "c.csv").exists()


def test_keep_is_the_familys_option(family):
    if family.name == "iwr":
        assert family.fam.held_readings(" q3, q1,q3") == ("q3", "q1") and family.fam.held_readings(None) == ()
        with pytest.raises(UserError, match="'q5' is not a list of carriage joints"):
            family.fam.held_readings("q1,q5")
    else:
        assert family.fam.held_readings(None) == ()
        with pytest.raises(ConfigError, match="--keep: only for the IWR"):
            family.fam.held_readings("q1")


def test_poses_in_mm_deg_are_read_as_si(family, tmp_path):
    """The same poses and start readings in SI and in mm / deg (converted here: x1000, rad2deg for angles)."""
    from iwr_calib.deploy.poses import read_desired_poses

    spec = family.fam.desired_pose_columns(family.rob, family.cal)
    assert spec.start == family.start_names and spec.start_units == tuple(np.where(family.angular, "rad", "m"))
    T, start = family.T[:3], family.val_start[:3]
    si = read_desired_poses(write_poses(tmp_path / "si.csv", T, start=start, start_names=spec.start), spec)
    Tmm = T.copy()
    Tmm[:, :3, 3] *= 1000
    start_mm = np.where(family.angular, np.rad2deg(start), start * 1000)
    mm = read_desired_poses(write_poses(tmp_path / "mm.csv", Tmm, start=start_mm, start_names=spec.start), spec,
                            units="mm-deg")
    for got in (si, mm):
        np.testing.assert_allclose(got.T, T, atol=1e-15)
        np.testing.assert_allclose(got.start, start, rtol=1e-15, atol=1e-15)
        assert got.given == spec.start and got.rows.tolist() == [1, 2, 3] and got.label == family.label
        assert list(got.extra["id"]) == ["p1", "p2", "p3"] and got.frame == 0 and got.slot is None


def test_a_load_is_refused_until_loads_are_modelled(family):
    desired = validation_desired(family)
    with pytest.raises(ConfigError, match="not modelled yet"):
        family.fam.solve_commands(family.rob, family.cal, desired, wrench=np.zeros((desired.n, 6)))


# ----------------------------------------------------------------------------- the report's summary
def test_compensation_summary_against_the_true_robot(family):
    """Predicted error of nominal commands (calibrated model) against the TRUE robot's error at them."""
    from iwr_calib.deploy.compensation_report import compensation_summary

    fam, rob, cal = family.fam, family.rob, family.cal
    readings, T = family.val_readings, family.val_T
    desired = validation_desired(family)
    nominal = fam.registered_nominal(rob, cal, readings, T[:, :3, 3])
    table, fig = compensation_summary(fam, rob, cal, nominal, desired)
    json.dumps(table)
    n = len(T)
    assert table["n_poses"] == table["n_solved"] == n and len(fig.axes) == 2
    moved = [j for j, name in enumerate(family.names) if name not in family.kept]
    assert table["readings"] == [family.names[j] for j in moved]
    # the corrections: the solvers called directly, calibrated minus nominal commands
    q_nom, q_cal = family.nominal_commands(readings, T), family.calibrated_commands(readings, T)
    corr = np.array([p["correction"] for p in table["per_pose"]])
    expected = (q_cal - q_nom)[:, moved]
    angular = family.reading_angular[moved]
    expected[:, angular] = np.angle(np.exp(1j * expected[:, angular]))       # angles: the short way round
    np.testing.assert_allclose(corr, expected, atol=1e-12, rtol=0)
    # sub-mm errors need small corrections (mm, mrad; near a wrist singularity a UR5 needs more, and one of its
    # poses has the nominal solution across the elbow's limit: another branch there)
    assert np.median(np.abs(corr).max(axis=1)) < 0.02
    # the calibrated model predicts where the nominal commands put the TRUE robot
    true = family.true_tool(q_nom)
    dp_true = np.linalg.norm(true[:, :3, 3] - T[:, :3, 3], axis=1)
    dp = np.array([p["position_error_m"] for p in table["per_pose"]])
    print(family.name, "predicted - true error of nominal commands: max %.3g m (rms %.3g m)"
          % (np.abs(dp - dp_true).max(), table["nominal_commands_pos_rms_m"]))
    assert np.abs(dp - dp_true).max() < family.summary_tol
    assert table["nominal_commands_pos_rms_m"] == pytest.approx(np.sqrt(np.mean(dp ** 2)), rel=1e-12)
    assert table["nominal_commands_pos_rms_m"] > 50 * family.held_out
    # to first order the model difference at the measured readings, and validate's "before"
    A, B = fam.predict(rob, cal, readings), fam.predict(rob, nominal, readings)
    frame = (lambda P: P.tool) if desired.slot is None else (lambda P: P.targets[:, desired.slot])
    first_order = np.linalg.norm(frame(A)[:, :3, 3] - frame(B)[:, :3, 3], axis=1)
    same = np.abs(corr).max(axis=1) < 0.5                          # rows on the same branch
    assert same.sum() >= n - 1
    np.testing.assert_allclose(dp[same], first_order[same], rtol=0.03, atol=2e-6)
    before = fam.before_after(rob, cal, family.val_data, "validation")["before"]
    assert table["nominal_commands_pos_rms_m"] == pytest.approx(before["pos_rms_m"], rel=0.05)
    assert table["nominal_commands_rot_rms_rad"] == pytest.approx(before["rot_rms_rad"], rel=0.05)
