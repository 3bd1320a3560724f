"""The ISO 9283 test plan (iwr_calib.metrology.iso_plan, ``iwr-calib iso9283 --plan``).

Geometry checked from the cube's corners rebuilt here; the readings by the IWR's forward
kinematics of the written file (what ``predict`` does).
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from iwr_calib.calibrate import identify as I
from iwr_calib.calibrate.calfile import save_calibration
from iwr_calib.cli.app import main
from iwr_calib.errors import DataError
from iwr_calib.iwr import simulation as S
from iwr_calib.measure.dataset import LASER_TRACKER
from iwr_calib.iwr.family import FAMILY
from iwr_calib.jobs.iso9283 import PLAN_COLUMNS
from iwr_calib.metrology.iso_prediction import predict_figures
from iwr_calib.metrology.iso_plan import Reached, iso_plan, iso_positions
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot


def run(capsys, *argv):
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def read_plan(path):
    with open(path) as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = [[float(c) for c in r] for r in reader]
    return header, np.array(rows)


def check_geometry(P: np.ndarray, side: float) -> None:
    """P1 the centre; P2..P5 on four space diagonals at 10 % of the diagonal from their corner, on one plane
    that contains two opposite edges of the cube (axes-aligned, centred at P1)."""
    c = P[0]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * side / 2 + c
    diag = side * math.sqrt(3)
    used = []
    for p in P[1:]:
        d = np.linalg.norm(corners - p, axis=1)
        j = int(np.argmin(d))
        assert d[j] == pytest.approx(0.1 * diag, rel=1e-12, abs=1e-12)
        # on the diagonal from that corner through the centre
        u = (c - corners[j]) / np.linalg.norm(c - corners[j])
        assert np.linalg.norm(np.cross(p - corners[j], u)) < 1e-12
        used.append(j)
    assert len(set(used)) == 4
    # the four corners used are one diagonal rectangle: coplanar with the centre, sides S and S sqrt(2)
    C4 = corners[used]
    s = np.linalg.svd(np.vstack([C4, c]) - c, compute_uv=False)
    assert s[2] < 1e-12 * side
    edges = sorted(np.linalg.norm(C4[i] - C4[k]) for i in range(4) for k in range(i + 1, 4))
    np.testing.assert_allclose(edges, np.array([1, 1, math.sqrt(2), math.sqrt(2), math.sqrt(3), math.sqrt(3)]) * side,
                               rtol=1e-12)
    np.testing.assert_allclose(P[1:].mean(axis=0), c, atol=1e-12)
    # P2 and P4 are opposite: their distance is 0.8 of the space diagonal
    assert np.linalg.norm(P[1] - P[3]) == pytest.approx(0.8 * diag, rel=1e-12)


def test_positions_geometry():
    check_geometry(iso_positions([1.0, -2.0, 0.5], 0.4), 0.4)


class Ball:
    """A robot whose reachable positions form a ball: the largest cube is known in closed form."""

    def __init__(self, centre, radius):
        self.c, self.r, self.calls = np.asarray(centre, float), radius, 0

    def __call__(self, T):
        self.calls += 1
        d = np.linalg.norm(T[:, :3, 3] - self.c, axis=1)
        ok = d <= self.r
        return Reached(readings=T[:, :3, 3].copy(), reachable=ok,
                       reasons=[None if k else f"{x:.3f} m from the centre" for k, x in zip(ok, d)])


def test_largest_cube_in_a_ball():
    ball = Ball([0.3, 0.1, -0.2], 0.5)
    T0 = np.eye(4)
    T0[:3, 3] = ball.c
    plan = iso_plan(ball, T0)
    best = 2 * 0.5 / math.sqrt(3)                      # corners on the sphere: 0.5774 m
    assert plan.searched and plan.side == pytest.approx(math.floor(best / 0.01) * 0.01, abs=1e-12)
    check_geometry(plan.poses[:, :3, 3], plan.side)
    np.testing.assert_allclose(plan.poses[:, :3, :3], np.broadcast_to(np.eye(3), (5, 3, 3)))
    assert plan.corners_reachable.all() and ball.calls < 20
    # a given side: the positions must be reachable (corners only warned about)
    plan = iso_plan(ball, T0, side=0.7)               # corners 0.606 m away, test positions 0.485 m
    assert not plan.corners_reachable.any() and not plan.searched
    with pytest.raises(DataError, match=r"--side 0.9 m: P2 at .* cannot be reached: 0.624 m from the centre"):
        iso_plan(ball, T0, side=0.9)
    with pytest.raises(DataError, match="no cube of side 0.01 m"):
        iso_plan(Ball([5, 5, 5], 0.001), T0)


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


def test_cli_plan_of_the_nominal_iwr(tmp_path, capsys, robot):
    out = tmp_path / "cmd.csv"
    rc, stdout, err = run(capsys, "iso9283", "--plan", "--out", out)
    assert rc == 0, err
    assert "the largest that fits" in stdout
    header, A = read_plan(out)
    assert tuple(header) == PLAN_COLUMNS
    np.testing.assert_array_equal(A[:, 0], [1, 2, 3, 4, 5])
    P = A[:, 1:4]
    side = float(np.ptp(P[1:, 0]) / 0.8)
    check_geometry(P, side)
    assert side >= 0.3
    # every position keeps the centre's orientation
    np.testing.assert_allclose(A[:, 4:8], np.broadcast_to(A[0, 4:8], (5, 4)), atol=0)
    T = se3.pose_from_position_quat(P, A[:, 4:8])
    q, legs = A[:, 8:12], A[:, 12:18]
    fk = K.tool_poses(robot.geometry, q, legs)
    assert fk.converged.all()
    assert np.abs(fk.T_M_T[:, :3, 3] - P).max() < 1e-9
    assert se3.rotation_error(fk.T_M_T[:, :3, :3], T[:, :3, :3]).max() < 1e-9
    for k, name in enumerate(PLAN_COLUMNS[8:]):        # readings within their ranges
        lo, hi = robot.ranges[name]
        assert np.all((A[:, 8 + k] >= lo) & (A[:, 8 + k] <= hi))
    # a much larger cube: its test positions are out of reach, named in one line
    rc, _, err = run(capsys, "iso9283", "--plan", "--out", tmp_path / "big.csv", "--side", f"{side + 0.3:g}")
    assert rc == 2 and "cannot be reached" in err and err.count("\n") == 1


def test_cli_plan_of_a_calibrated_robot(tmp_path, capsys, robot):
    ex = S.simulate(robot, model="full", errors="random", n_identification=30, n_validation=1, noise=LASER_TRACKER,
                    seed=4)
    cal = I.calibrate(robot, ex.identification, model="full")
    cal_path = tmp_path / "cal.json"
    save_calibration(cal, cal_path)
    out = tmp_path / "cmd.csv"
    rc, stdout, err = run(capsys, "iso9283", "--plan", "--out", out, "--calibration", cal_path, "--side", "0.3",
                          "--repeatability", "1e-5")
    assert rc == 0, err
    assert "cube of side 0.3 m (as given)" in stdout and "predicted before any measurement" in stdout
    header, A = read_plan(out)
    check_geometry(A[:, 1:4], 0.3)
    fk = K.tool_poses(cal.geometry, A[:, 8:12], A[:, 12:18])
    assert np.abs(fk.T_M_T[:, :3, 3] - A[:, 1:4]).max() < 1e-9
    # the predicted figures beside CMD.csv: the joint covariance of the plan's five predictions and sigma
    pred = json.loads((tmp_path / "cmd.json").read_text())
    assert pred["predicted"] is True and pred["family"] == "iwr" and pred["orientation"] is False
    loaded = FAMILY.load_calibration(cal_path)
    joint = FAMILY.prediction_joint_covariance(robot, loaded, A[:, 8:18])
    again = predict_figures({k + 1: A[k, 1:4] for k in range(5)}, joint, 1e-5)
    for k in "12345":
        assert pred["positions"][k]["AP_p"] == pytest.approx(again["positions"][k]["AP_p"], rel=1e-12)
    assert pred["distance"]["AD_p"] == pytest.approx(again["distance"]["AD_p"], rel=1e-12)
    # a measured test of the true robot: the analysis finds and compares the prediction
    true = K.tool_poses(ex.true_geometry, A[:, 8:12], A[:, 12:18]).T_M_T[:, :3, 3]
    rng = np.random.default_rng(1)
    lines = ["cycle,position,x,y,z"] + [f"{c},{k + 1}," + ",".join(repr(float(v)) for v in true[k] + rng.normal(0, 1e-5, 3))
                                        for c in range(1, 11) for k in range(5)]
    (tmp_path / "measured.csv").write_text("\n".join(lines) + "\n")
    rc, stdout, err = run(capsys, "iso9283", tmp_path / "measured.csv", "--commanded", out, "--out", tmp_path / "iso.json")
    assert rc == 0, err
    res = json.loads((tmp_path / "iso.json").read_text())
    assert res["predicted"]["positions"]["4"]["AP_p_95"] == pred["positions"]["4"]["AP_p_95"]
    # the nominal robot does not reach the same poses with these readings (the calibration matters)
    nominal = K.tool_poses(robot.geometry, A[:, 8:12], A[:, 12:18])
    assert np.abs(nominal.T_M_T[:, :3, 3] - A[:, 1:4]).max() > 1e-5
    rc, _, err = run(capsys, "iso9283", "--plan", "--out", cal_path, "--calibration", cal_path, "--force")
    assert rc == 2 and "refusing to overwrite the input file" in err
    rc, _, err = run(capsys, "iso9283", "--plan", "--out", tmp_path / "cal.csv", "--calibration", cal_path, "--force",
                     "--repeatability", "1e-5")                 # its prediction would be cal.json: the input
    assert rc == 2 and "refusing to overwrite the input file" in err
    rc, _, err = run(capsys, "iso9283", "--plan", "--out", tmp_path / "x.csv", "--side", "-1")
    assert rc == 2 and "--side -1" in err
