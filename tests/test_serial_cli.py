"""Serial robots through the command line (issue 13).

* held-out errors of ``iwr-calib calibrate`` on simulated UR10/UR5 data (0.5 mm / 1 mrad errors per
  joint, 10-50 um noise, 50-1000 poses, position-only and full pose) equal those of an independent
  Gauss-Newton fit written here (own forward kinematics from 4x4 products, finite-difference
  Jacobians, own rotation residual from scipy) on the identifiable set, to 1e-6 relative;
* the round trip simulate-CSV -> calibrate -> predict -> validate -> export -> plain Pinocchio;
* continuous joints (kinova), several targets with unseen cells, --model offsets, priors;
* every bad input of the serial path: exit 2 and one line ``iwr-calib: error: ...``.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from iwr_calib.calibrate.objectives import Noise
from iwr_calib.serial.csvdata import write_serial_csv
from iwr_calib.serial.load import load_serial
from iwr_calib.serial.simulate import simulate_serial
from cli_run import ok, run

pytest.importorskip("example_robot_data")


def read_csv(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# ----------------------------------------------------------------------------- independent model and GN
def _exp(xi):
    """exp of twists ``[v, w]`` (..., 6) -> (..., 4, 4), Rodrigues written out here (not se3.exp6)."""
    xi = np.asarray(xi, dtype=float)
    v, w = xi[..., :3], xi[..., 3:]
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    W = np.zeros(xi.shape[:-1] + (3, 3))
    W[..., 0, 1], W[..., 0, 2], W[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    W[..., 1, 0], W[..., 2, 0], W[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    small = th < 1e-6
    t = np.where(small, 1.0, th)
    a = np.where(small, 1 - th**2 / 6, np.sin(t) / t)
    b = np.where(small, 0.5 - th**2 / 24, (1 - np.cos(t)) / t**2)
    c = np.where(small, 1 / 6 - th**2 / 120, (t - np.sin(t)) / t**3)
    W2 = W @ W
    out = np.zeros(xi.shape[:-1] + (4, 4))
    out[..., :3, :3] = np.eye(3) + a * W + b * W2
    out[..., :3, 3] = ((np.eye(3) + b * W + c * W2) @ v[..., None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def test_own_exponential_is_the_matrix_exponential():
    rng = np.random.default_rng(0)
    for xi in [rng.normal(0, 1, 6), rng.normal(0, 1e-8, 6), np.r_[1.0, 2, 3, 0, 0, 0]]:
        X = np.zeros((4, 4))
        X[:3, :3] = [[0, -xi[5], xi[4]], [xi[5], 0, -xi[3]], [-xi[4], xi[3], 0]]
        X[:3, 3] = xi[:3]
        np.testing.assert_allclose(_exp(xi), expm(X), rtol=0, atol=1e-13)


class Chain:
    """The UR error model written out: T = B exp(b) prod_j M_j exp(e_j) exp((q_j + d_j) S_j) F exp(t)."""

    def __init__(self, robot):
        self.M = [p.homogeneous for p in robot.joint_placements]
        self.S = [robot.motion[j] for j in robot.joint_ids]
        self.F = robot.tool_placement.homogeneous
        self.n = robot.n_joints

    def poses(self, theta, B0, q):
        n = self.n
        X = np.broadcast_to(B0 @ _exp(theta[0:6]), (len(q), 4, 4))
        for k in range(n):
            e = theta[6 + 7 * k:12 + 7 * k]
            d = theta[12 + 7 * k]
            A = self.M[k] @ _exp(e)
            X = X @ A @ _exp((q[:, k:k + 1] + d) * self.S[k][None])
        return X @ (self.F @ _exp(theta[6 + 7 * n:12 + 7 * n]))


def _residuals(chain, theta, B0, q, p, R, noise):
    T = chain.poses(theta, B0, q)
    r = [(T[:, :3, 3] - p) / noise.position]
    if R is not None:
        rv = Rotation.from_matrix(np.einsum("nji,njk->nik", R, T[:, :3, :3])).as_rotvec()
        r.append(rv / noise.rotation)
    return np.concatenate(r, axis=1).ravel()


def gauss_newton(chain, idx, n_par, B0, q, p, R, noise, iters=12):
    theta = np.zeros(n_par)
    h = 1e-7
    for _ in range(iters):
        r = _residuals(chain, theta, B0, q, p, R, noise)
        J = np.empty((len(r), len(idx)))
        for c, i in enumerate(idx):
            tp, tm = theta.copy(), theta.copy()
            tp[i] += h
            tm[i] -= h
            J[:, c] = (_residuals(chain, tp, B0, q, p, R, noise) - _residuals(chain, tm, B0, q, p, R, noise)) / (2 * h)
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        theta[idx] += step
        if np.max(np.abs(step)) < 1e-13:
            break
    return theta


# ----------------------------------------------------------------------------- held-out equality
CASES = [("ur10", False, 50, 10e-6), ("ur5", True, 200, 50e-6), ("ur10", True, 1000, 30e-6)]


@pytest.mark.parametrize("name,position_only,n,sigma", CASES)
def test_heldout_errors_equal_independent_gauss_newton(name, position_only, n, sigma, tmp_path, capsys):
    robot = load_serial(name)
    noise = Noise(position=sigma, rotation=sigma / 0.5)
    ex = simulate_serial(robot, n_identification=n, n_validation=60, noise=noise, translation_error=0.5e-3,
                         rotation_error=1e-3, seed=11)
    R_id = None if position_only else ex.T_id[:, None, :3, :3]
    write_serial_csv(tmp_path / "id.csv", robot, ex.q_id, ex.T_id[:, None, :3, 3], R_id)
    write_serial_csv(tmp_path / "q.csv", robot, ex.q_va)
    cal_path = tmp_path / "cal.json"
    ok(capsys, "calibrate", tmp_path / "id.csv", "--robot", name, "--out", cal_path,
       "--noise", f"{noise.position!r},{noise.rotation!r}")
    ok(capsys, "predict", tmp_path / "q.csv", "--calibration", cal_path, "--out", tmp_path / "pred.csv")
    cal = json.loads(cal_path.read_text())
    assert cal["robot"] == "serial" and cal["fit"]["n_used"] == n
    rows = read_csv(tmp_path / "pred.csv")
    p_cli = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows])
    truth = ex.truth_va[:, :3, 3]
    e_cli = np.linalg.norm(p_cli - truth, axis=1)

    names = [p["name"] for p in cal["parameters"]]
    idx = [names.index(nm) for nm in cal["identifiable"]]
    # Mooring et al.: 4R + 2P + 6 = 30 for full poses; a point on the last joint's axis (tool0) loses the
    # target's 3 rotations, the last offset and the rotation about that axis: 25
    assert len(idx) == (25 if position_only else 30) == cal["identifiability"]["rank"]
    B0 = np.eye(4)
    B0[:3, :3] = Rotation.from_quat(cal["base_registered"]["quat"]).as_matrix()
    B0[:3, 3] = cal["base_registered"]["xyz"]
    chain = Chain(robot)
    theta = gauss_newton(chain, idx, len(names), B0, ex.q_id, ex.T_id[:, :3, 3],
                         None if position_only else ex.T_id[:, :3, :3], noise)
    e_gn = np.linalg.norm(chain.poses(theta, B0, ex.q_va)[:, :3, 3] - truth, axis=1)
    np.testing.assert_allclose(e_cli, e_gn, rtol=1e-6, atol=0)
    assert np.sqrt(np.mean(e_cli**2)) < 10 * sigma                  # at the noise limit, not the 1 mm errors
    values = np.array([p["value"] for p in cal["parameters"]])
    np.testing.assert_allclose(values[idx], theta[idx], rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------- round trip
@pytest.fixture(scope="module")
def trip(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial_cli")
    robot = load_serial("ur5")
    noise = Noise(position=20e-6, rotation=40e-6)
    ex = simulate_serial(robot, n_identification=60, n_validation=30, noise=noise, seed=5)
    write_serial_csv(d / "id.csv", robot, ex.q_id, ex.T_id[:, None, :3, 3], ex.T_id[:, None, :3, :3])
    write_serial_csv(d / "va.csv", robot, ex.q_va, ex.truth_va[:, None, :3, 3], ex.truth_va[:, None, :3, :3])
    write_serial_csv(d / "q.csv", robot, ex.q_va)
    return {"dir": d, "robot": robot, "ex": ex, "noise": noise}


def test_round_trip_calibrate_predict_validate_export_pinocchio(trip, capsys):
    d, robot, ex = trip["dir"], trip["robot"], trip["ex"]
    out = ok(capsys, "calibrate", d / "id.csv", "--robot", "ur5", "--tip", "tool0", "--out", d / "cal.json",
             "--noise", "20e-6,40e-6")
    assert "30 of 54 parameters identifiable" in out
    ok(capsys, "predict", d / "q.csv", "--calibration", d / "cal.json", "--out", d / "pred.csv")
    rows = read_csv(d / "pred.csv")
    T = np.array([[float(r[c]) for c in ("x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1", "tip_x")] for r in rows])
    err = np.linalg.norm(T[:, :3] - ex.truth_va[:, :3, 3], axis=1)
    assert np.sqrt(np.mean(err**2)) < 60e-6
    res = json.loads(ok(capsys, "validate", d / "va.csv", "--calibration", d / "cal.json", "--json"))
    assert res["before"]["pos_rms_m"] > 1e-4 > 60e-6 > res["after"]["pos_rms_m"]
    np.testing.assert_allclose(res["after"]["pos_rms_m"], np.sqrt(np.mean(err**2)), rtol=1e-9)
    ok(capsys, "export", d / "cal.json", "--out", d / "exp")
    m = pin.buildModelFromUrdf(str(d / "exp" / "ur5_calibrated.urdf"))
    data = m.createData()
    fid = m.getFrameId("tool0_target1")
    for k, r in enumerate(rows):
        q = np.array([float(r[j]) for j in robot.joint_names])
        pin.framesForwardKinematics(m, data, q)
        np.testing.assert_allclose(data.oMf[fid].translation, T[k, :3], rtol=0, atol=1e-12)
        quat = pin.Quaternion(data.oMf[fid].rotation).coeffs()
        assert min(np.abs(quat - T[k, 3:7]).max(), np.abs(quat + T[k, 3:7]).max()) < 1e-12
    ident = json.loads(ok(capsys, "identifiability", d / "id.csv", "--robot", "ur5", "--json"))
    assert ident["rank"] == 30 and ident["robot"] == "ur5"


def test_continuous_joints_several_targets_unseen_cells(tmp_path, capsys):
    """kinova (3 continuous joints, nq=9 for 6 joints), two reflectors on the tip, 20 % unseen."""
    P = np.repeat(np.eye(4)[None], 2, axis=0)
    P[0, :3, 3], P[1, :3, 3] = [0.05, 0.0, 0.02], [-0.03, 0.04, 0.0]
    truth_robot = load_serial("kinova", target_placements=P)
    assert truth_robot.kinds.count("continuous") == 3 and truth_robot.nq == 9
    rng = np.random.default_rng(4)
    noise = Noise(position=10e-6, rotation=1e-5)
    ex = simulate_serial(truth_robot, n_identification=80, n_validation=30, noise=None, seed=8)
    q = np.concatenate([ex.q_id, ex.q_va])
    T = truth_robot.target_poses(q, model=ex.model_true)
    p = T[..., :3, 3] + rng.normal(0, noise.position, T[..., :3, 3].shape)
    unseen = rng.random(p.shape[:2]) < 0.2
    p[unseen] = np.nan
    write_serial_csv(tmp_path / "id.csv", truth_robot, ex.q_id, p[:80])
    write_serial_csv(tmp_path / "q.csv", truth_robot, ex.q_va)
    ok(capsys, "calibrate", tmp_path / "id.csv", "--robot", "kinova", "--out", tmp_path / "cal.json",
       "--noise", "10e-6,1e-5")
    ok(capsys, "predict", tmp_path / "q.csv", "--calibration", tmp_path / "cal.json", "--out", tmp_path / "p.csv")
    rows = read_csv(tmp_path / "p.csv")
    pred = np.array([[[float(r[f"{c}{k}"]) for c in "xyz"] for k in (1, 2)] for r in rows])
    err = np.linalg.norm(pred - T[80:, :, :3, 3], axis=2)
    assert np.sqrt(np.mean(err**2)) < 5 * noise.position          # the targets' placements were found (cm away)
    ok(capsys, "export", tmp_path / "cal.json", "--out", tmp_path / "exp")
    m = pin.buildModelFromUrdf(str(tmp_path / "exp" / "kinova_calibrated.urdf"))
    robot = load_serial("kinova")
    data = m.createData()
    qc = robot.configuration(ex.q_va)                     # cos/sin of the continuous joints
    ids = [m.getFrameId(f"{robot.tool_frame}_target{k}") for k in (1, 2)]
    for i in range(len(qc)):
        pin.framesForwardKinematics(m, data, qc[i])
        for k, f in enumerate(ids):
            np.testing.assert_allclose(data.oMf[f].translation, pred[i, k], rtol=0, atol=1e-12)


def test_offsets_model_and_prior(trip, capsys):
    d = trip["dir"]
    ok(capsys, "calibrate", d / "id.csv", "--robot", "ur5", "--model", "offsets", "--out", d / "off.json")
    cal = json.loads((d / "off.json").read_text())
    ident = set(cal["identifiable"])
    assert cal["model"] == "offsets" and not any(".placement." in n and n.split(".")[0] not in ("base", "tool")
                                                 for n in ident)
    assert sum(n.endswith(".offset") for n in ident) == 5      # joint 6's offset is the tool's rz
    ok(capsys, "calibrate", d / "id.csv", "--robot", "ur5", "--prior", "1", "--out", d / "map.json")
    cal = json.loads((d / "map.json").read_text())
    assert cal["method"] == "map" and cal["prior"]["scale"] == 1.0
    assert cal["prior"]["std"]["shoulder_pan_joint.placement.tx"] == 1e-3
    # a prior pulls the joint parameters towards nominal: smaller than the least-squares ones
    lsq = {p["name"]: p["value"] for p in json.loads((d / "cal.json").read_text())["parameters"]} \
        if (d / "cal.json").exists() else None
    if lsq is not None:
        joint = [p for p in cal["parameters"] if p["identifiable"] and p["name"].split(".")[0] in
                 trip["robot"].joint_names]
        assert sum(abs(p["value"]) for p in joint) < sum(abs(lsq[p["name"]]) for p in joint)


# ----------------------------------------------------------------------------- bad inputs
def _bad_files(d, robot):
    good = (d / "id.csv").read_text().splitlines()
    head, rows = good[0], good[1:]
    files = {}

    def write(name, lines):
        files[name] = d / f"bad_{name}.csv"
        files[name].write_text("\n".join(lines) + "\n")

    write("missing_joint", [head.replace("elbow_joint", "elbow")] + rows)
    write("not_a_number", [head, rows[0], "abc" + rows[1][rows[1].index(","):]] + rows[2:])
    cells = rows[2].split(",")
    cells[7] = ""
    write("half_empty_target", [head] + rows[:2] + [",".join(cells)] + rows[3:])
    cells = rows[1].split(",")
    cells[9:13] = ["0", "0", "0", "0"]
    write("zero_quaternion", [head, rows[0], ",".join(cells)] + rows[2:])
    write("no_targets", [",".join(head.split(",")[:6])] + [",".join(r.split(",")[:6]) for r in rows])
    write("too_few", [head] + rows[:3])
    write("short_row", [head, rows[0], ",".join(rows[1].split(",")[:-1])] + rows[2:])
    write("half_quaternion", [head.replace("qw1", "w1")] + rows)
    return files


def test_bad_inputs_one_line_exit_2(trip, capsys, tmp_path):
    d = trip["dir"]
    if not (d / "cal.json").exists():
        ok(capsys, "calibrate", d / "id.csv", "--robot", "ur5", "--out", d / "cal.json")
    f = _bad_files(d, trip["robot"])
    out = tmp_path / "o.json"
    cases = [
        (["calibrate", f["missing_joint"], "--robot", "ur5", "--out", out], "missing joint column(s) elbow_joint"),
        (["calibrate", f["not_a_number"], "--robot", "ur5", "--out", out], "row 2, column shoulder_pan_joint"),
        (["calibrate", f["half_empty_target"], "--robot", "ur5", "--out", out], "row 3, column y1: empty cell"),
        (["calibrate", f["zero_quaternion"], "--robot", "ur5", "--out", out], "row 2"),
        (["calibrate", f["no_targets"], "--robot", "ur5", "--out", out], "no measured target columns"),
        (["calibrate", f["too_few"], "--robot", "ur5", "--out", out], "need at least"),
        (["calibrate", f["short_row"], "--robot", "ur5", "--out", out], "row 2"),
        (["calibrate", f["half_quaternion"], "--robot", "ur5", "--out", out], "qx1,qy1,qz1,qw1 or none"),
        (["calibrate", d / "id.csv", "--robot", "/nonexistent/r.urdf", "--out", out], "does not exist"),
        (["calibrate", d / "id.csv", "--robot", "ur5", "--tip", "nope", "--out", out], "tool frame 'nope'"),
        (["calibrate", d / "id.csv", "--robot", "ur5", "--model", "dh54", "--out", out], "--model dh54"),
        (["calibrate", d / "id.csv", "--robot", "ur5", "--method", "de", "--out", out], "--method de"),
        (["calibrate", d / "id.csv", "--robot", "ur5", "--prior", "-1", "--out", out], "--prior '-1'"),
        (["calibrate", d / "id.csv", "--robot", "ur5", "--out", d / "id.csv"], "refusing to overwrite"),
        (["calibrate", d / "id.csv", "--robot", "ur5", "--out", d / "cal.json"], "already exists"),
        (["calibrate", d / "id.csv", "--robot", "iwr", "--tip", "tool0", "--out", out], "only for serial robots"),
        (["calibrate", d / "id.csv", "--robot", "iwr", "--model", "offsets", "--out", out], "--model offsets: only"),
        (["calibrate", d / "id.csv", "--prior", "cv", "--out", out], "--prior: only for serial"),
        (["validate", d / "id.csv", "--calibration", d / "cal.json", "--robot", "ur10"], "not 'ur10'"),
        (["validate", d / "id.csv", "--calibration", d / "cal.json", "--tip", "wrist_3_link"], "tip frame"),
        (["validate", f["missing_joint"], "--calibration", d / "cal.json"], "missing joint column"),
        (["predict", d / "q.csv", "--robot", "ur5", "--out", d / "q.csv"], "refusing to overwrite"),
        (["predict", f["not_a_number"], "--robot", "ur5", "--out", tmp_path / "p.csv"], "is not a number"),
        (["identifiability", f["no_targets"], "--robot", "ur5"], "no measured target columns"),
        (["export", d / "cal.json", "--out", d / "exp", "--name", "../x"], "--name"),
    ]
    for argv, needle in cases:
        rc, _, err = run(capsys, *argv)
        assert rc == 2, (argv, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("iwr-calib: error: "), (argv, err)
        assert needle in lines[0], (argv, lines[0])
    broken = tmp_path / "broken.json"
    cal = json.loads((d / "cal.json").read_text())
    del cal["parameters"][3]
    broken.write_text(json.dumps(cal))
    rc, _, err = run(capsys, "predict", d / "q.csv", "--calibration", broken, "--out", tmp_path / "p2.csv")
    assert rc == 2 and "is missing" in err and len(err.strip().splitlines()) == 1


def test_map_optimum_tight_prior_and_cross_validation():
    """The MAP fit minimises data + prior cost (every random nearby point costs more); with a tiny
    prior the joint parameters stay nominal (only base and target move); cross-validation returns
    the scale of its smallest held-out error."""
    from iwr_calib.serial.calibration import calibrate_serial
    from iwr_calib.serial.objective import SerialObjective
    from iwr_calib.serial.priors import cross_validate_prior, default_prior_std

    robot = load_serial("ur5")
    noise = Noise(position=3e-4, rotation=1.0)
    ex = simulate_serial(robot, n_identification=24, n_validation=50, noise=noise, seed=2)
    p = ex.T_id[:, None, :3, 3]
    kw = dict(p_targets=p, noise=noise, reject_outliers=False)
    std = default_prior_std(robot, 1.0)
    cal = calibrate_serial(robot, ex.q_id, prior_std=std, **kw)
    obj = SerialObjective(robot, ex.q_id, noise=noise, base=cal.base_registered, p_targets=p)
    w = np.where(np.isfinite(std), 1 / std, 0.0)

    def cost(th):
        r = obj.residuals(th)
        return r @ r + np.sum((w * th) ** 2)

    c0 = cost(cal.theta)
    rng = np.random.default_rng(0)
    idx = cal.identified
    for _ in range(20):
        th = cal.theta.copy()
        th[idx] += rng.normal(0, 1, len(idx)) * np.where(np.isfinite(std[idx]), std[idx], 1e-3) * 1e-3
        assert cost(th) > c0 - 1e-9 * c0
    tight = calibrate_serial(robot, ex.q_id, prior_std=default_prior_std(robot, 1e-7), **kw)
    joint = [i for i, q in enumerate(robot.parameters) if q.element in robot.joint_names]
    assert np.abs(tight.theta[joint]).max() < 1e-8
    cv = cross_validate_prior(robot, ex.q_id, p, noise=noise, scales=(0.3, 3.0, np.inf), folds=3,
                              reject_outliers=False)
    key = "inf" if not np.isfinite(cv["scale"]) else repr(cv["scale"])
    assert cv["rms_m"][key] == min(cv["rms_m"].values()) and len(cv["rms_m"]) == 3
