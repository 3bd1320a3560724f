"""``simulate --robot ur5 --targets T.yaml --missing F`` (issue 13 item 1: several markers, some unseen).

* the truth file's parameters reproduce its true tip poses and true marker positions through the
  independent chain of the serial tests (4x4 products, :class:`test_serial_cli.Chain`), the true
  placements are the YAML's times the truth's target twists;
* ``calibrate --targets`` on them, ``predict`` on the held-out file: the errors against the true
  marker positions equal those of this noise realisation through the linearised least squares
  computed here (finite-difference Jacobian of the independent chain, minimum-norm solve on the
  seen cells) to 1e-3 sigma, and are of the size of the linearised noise limit
  ``sigma^2 tr(J_va (J_id^T J_id)^+ J_va^T)``;
* a known frame marker and the default layout.

What every family shares (the stated noise, the unseen fraction, cells all empty or all filled,
bad options in one line) is tested over both families in tests/test_simulate.py.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from iwr_calib.cli.app import main

pytest.importorskip("example_robot_data")

from cli_run import ok  # noqa: E402  (the CLI helper)
from test_serial_cli import Chain, _exp  # noqa: E402  (the independent forward kinematics)
from test_serial_cli import read_csv as rows_of  # noqa: E402

SIGMA = 20e-6
YAML = """targets:
  - name: target1
    kind: point
    xyz: [0.06, 0.0, 0.02]
  - name: target2
    kind: point
    xyz: [-0.03, 0.07, 0.01]
  - name: target3
    kind: point
    xyz: [0.0, -0.05, 0.05]
"""


def _cells(rows, cols) -> np.ndarray:
    return np.array([[float(r[c]) if r[c] != "" else np.nan for c in cols] for r in rows])


class Markers:
    """True marker positions from the truth's parameters: tip (chain, no target twist) P_k exp(tau_k)."""

    def __init__(self, robot, truth, placements):
        self.chain = Chain(robot)
        self.n = robot.n_joints
        self.B0 = np.eye(4)
        self.B0[:3, 3] = truth["base"]["xyz"]
        from scipy.spatial.transform import Rotation

        self.B0[:3, :3] = Rotation.from_quat(truth["base"]["quat"]).as_matrix()
        self.P = placements

    def positions(self, theta, q) -> np.ndarray:
        """``(N, K, 3)``, m in M."""
        n0 = 6 + 7 * self.n
        th = theta.copy()
        th[n0:n0 + 6] = 0.0                                  # Chain's tool twist: the tip itself
        tip = self.chain.poses(th, self.B0, q)
        X = [tip @ self.P[k] @ _exp(theta[n0 + 6 * k:n0 + 6 * k + 6]) for k in range(len(self.P))]
        return np.stack([x[:, :3, 3] for x in X], axis=1)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim_targets")
    (d / "t.yaml").write_text(YAML)
    for argv in (["simulate", "--robot", "ur5", "--targets", d / "t.yaml", "--missing", "0.2", "--poses", 40,
                  "--validation-poses", 15, "--noise", f"{SIGMA!r}", "--seed", 5, "--out", d / "sim"],
                 ["calibrate", d / "sim" / "identification.csv", "--robot", "ur5", "--targets", d / "t.yaml",
                  "--noise", f"{SIGMA!r}", "--prior", "none", "--out", d / "cal.json"],
                 ["predict", d / "sim" / "validation.csv", "--calibration", d / "cal.json", "--out", d / "pred.csv"]):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
        assert rc == 0, argv
    return d


def test_markers_truth_noise_missing_and_held_out_errors_at_the_noise_limit(sim):
    from iwr_calib.serial.load import load_serial

    truth = json.loads((sim / "sim" / "truth.json").read_text())
    robot = load_serial("ur5")
    P = np.repeat(np.eye(4)[None], 3, axis=0)
    P[:, :3, 3] = [[0.06, 0.0, 0.02], [-0.03, 0.07, 0.01], [0.0, -0.05, 0.05]]
    pos_cols = [f"{c}{k}" for k in (1, 2, 3) for c in "xyz"]
    ident, va = rows_of(sim / "sim" / "identification.csv"), rows_of(sim / "sim" / "validation.csv")
    assert list(ident[0]) == robot.joint_names + pos_cols and len(ident) == 40 and len(va) == 15
    theta = np.array([p["value"] for p in truth["parameters"]])
    names = [p["name"] for p in truth["parameters"]]
    assert names[-18:] == [f"target{k}.placement.{a}" for k in (1, 2, 3) for a in ("tx", "ty", "tz", "rx", "ry", "rz")]
    assert np.all(theta[-18:].reshape(3, 6)[:, 3:] == 0) and np.abs(theta[-18:]).max() > 1e-4   # points: xyz only
    mk = Markers(robot, truth, P)
    q_id = _cells(ident, robot.joint_names)
    q_va = _cells(va, robot.joint_names)
    true_id, true_va = mk.positions(theta, q_id), mk.positions(theta, q_va)
    # the truth file: nominal and true placements, true tip poses and true marker positions
    for k, t in enumerate(truth["targets"]):
        assert (t["name"], t["kind"], t["column"], t["known"]) == (f"target{k + 1}", "point", k + 1, False)
        np.testing.assert_allclose(t["placement"]["xyz"], P[k, :3, 3], rtol=0, atol=1e-15)
        np.testing.assert_allclose(t["true_placement"]["xyz"], P[k, :3, 3] + theta[-18 + 6 * k:-15 + 6 * k],
                                   rtol=0, atol=1e-15)
    th0 = theta.copy()
    th0[6 + 7 * 6:12 + 7 * 6] = 0
    tip = Chain(robot).poses(th0, mk.B0, q_id)
    np.testing.assert_allclose([p["xyz"] for p in truth["identification_true_poses"]], tip[:, :3, 3], rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose([[p["xyz"] for p in row] for row in truth["identification_true_targets"]], true_id,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose([[p["xyz"] for p in row] for row in truth["validation_true_targets"]], true_va,
                               rtol=0, atol=1e-12)
    # the seen readings and their noise (their statistics, for every family: tests/test_simulate.py)
    p_id = _cells(ident, pos_cols).reshape(40, 3, 3)
    seen = np.isfinite(p_id).all(axis=2)
    assert truth["missing"] == 0.2
    res = p_id[seen] - true_id[seen]
    # held-out: predicted markers against the truth, and the linearised noise limit (independent)
    pred = _cells(rows_of(sim / "pred.csv"), pos_cols).reshape(15, 3, 3)
    err2 = np.mean(np.sum((pred - true_va) ** 2, axis=2))
    h = 1e-7
    J_id, J_va = [], []
    for i in range(len(theta)):
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        J_id.append(((mk.positions(tp, q_id) - mk.positions(tm, q_id)) / (2 * h))[seen].ravel())
        J_va.append(((mk.positions(tp, q_va) - mk.positions(tm, q_va)) / (2 * h)).ravel())
    Ji, Jv = np.array(J_id).T, np.array(J_va).T
    _, s, Vt = np.linalg.svd(Ji, full_matrices=False)
    keep = s > 1e-6 * s[0]                                             # finite differences: null ~1e-9
    A = Jv @ Vt[keep].T / s[keep]
    limit2 = SIGMA ** 2 * np.sum(A ** 2) / (15 * 3)                    # expected squared 3-D error per marker
    # this noise realisation through the linearised least squares at the truth: the same errors
    e_lin = Jv @ np.linalg.lstsq(Ji, res.ravel(), rcond=1e-6)[0]
    d_lin = np.abs((pred - true_va).ravel() - e_lin).max()
    print("held-out rms 3-D error", np.sqrt(err2), "linearised limit", np.sqrt(limit2), "max diff to the "
          "linearised fit", d_lin)
    assert d_lin < 1e-3 * SIGMA
    assert 0.3 < err2 / limit2 < 3.0   # a statistical window (seeded), (np.sqrt(err2), np.sqrt(limit2))
    assert np.sqrt(err2) < SIGMA                                       # well below one reading's 3-D noise
    cal = json.loads((sim / "cal.json").read_text())
    assert len(cal["identifiable"]) == keep.sum() == 33


def test_frame_markers_without_noise_and_the_default_layout_unchanged(tmp_path, capsys):
    from scipy.spatial.transform import Rotation

    (tmp_path / "f.yaml").write_text("targets:\n  - name: target2\n    kind: frame\n    xyz: [0.02, 0.0, 0.1]\n"
                                     "    quat: [0, 0, 0.3826834, 0.9238795]\n    known: true\n"
                                     "  - name: target1\n    kind: point\n    xyz: [0.0, 0.04, 0.0]\n")
    ok(capsys, "simulate", "--robot", "ur10", "--targets", tmp_path / "f.yaml", "--poses", 6, "--noise", "none",
       "--out", tmp_path / "f.csv", "--truth", tmp_path / "f.json")
    rows = rows_of(tmp_path / "f.csv")
    assert list(rows[0])[6:] == ["x1", "y1", "z1", "x2", "y2", "z2", "qx2", "qy2", "qz2", "qw2"]
    truth = json.loads((tmp_path / "f.json").read_text())
    t2 = truth["targets"][1]
    assert t2["known"] and t2["true_placement"] == t2["placement"]                  # known: no error
    T = truth["identification_true_targets"]
    np.testing.assert_allclose(_cells(rows, ["x2", "y2", "z2"]), [r[1]["xyz"] for r in T], rtol=0, atol=1e-15)
    quat = _cells(rows, ["qx2", "qy2", "qz2", "qw2"])
    ang = (Rotation.from_quat([r[1]["quat"] for r in T]).inv() * Rotation.from_quat(quat)).magnitude()
    assert ang.max() < 1e-12
    tip = np.array([p["quat"] for p in truth["identification_true_poses"]])
    rel = (Rotation.from_quat(tip).inv() * Rotation.from_quat(quat)).as_quat()      # tip -> marker: the YAML's
    np.testing.assert_allclose(np.abs(rel), np.tile([0, 0, 0.3826834, 0.9238795], (6, 1)), rtol=0, atol=1e-6)
    # without --targets: the tip frame as before
    ok(capsys, "simulate", "--robot", "ur10", "--poses", 3, "--out", tmp_path / "d.csv")
    assert list(rows_of(tmp_path / "d.csv")[0])[6:] == ["x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"]
