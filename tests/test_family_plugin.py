"""A third robot family (a planar two-link arm, ``tests/planar_family``) through the shared commands.

The family is registered from here (``family.registry.register``), nothing in ``iwr_calib`` names it;
its data are simulated with known true errors (seeded) and checked against closed forms: calibrate
recovers the truth within its stated standard deviations, predict matches the true robot's forward
kinematics, compensate's commands put the TRUE robot on the desired points (closed-form inverse
kinematics), plan's predicted accuracy beats random poses and agrees with an independent
computation from the family's Jacobian, validate improves on the registered nominal.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from cli_run import ok, run
from iwr_calib.family import registry
from planar_family import kinematics as K

SIGMA = 2e-5                    # m, the measurement noise (x, y, z)
#: The secret truth: base (m), offsets (rad), link length errors (m).
TRUTH = np.array([0.12, -0.05, 0.010, -0.020, 1.5e-3, -0.8e-3])
ROB = K.PlanarRobot()


@pytest.fixture(autouse=True)
def planar():
    registry.register("planar", "planar_family.family:FAMILY")
    yield registry.family_named("planar")
    registry.unregister("planar")


def write_csv(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([[repr(float(v)) for v in r] for r in rows])
    return path


def read_csv(path) -> dict:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def measured(q, rng):
    """The true robot's tip positions of readings ``q`` with noise SIGMA on x, y, z (z = 0 exactly in truth)."""
    return K.tip_poses(ROB, TRUTH, q)[:, :3, 3] + rng.normal(0.0, SIGMA, (len(q), 3))


@pytest.fixture(scope="module")
def data_file(tmp_path_factory):
    rng = np.random.default_rng(24)
    q = K.sample_readings(ROB, 60, rng)
    return write_csv(tmp_path_factory.mktemp("planar") / "data.csv", ["q1", "q2", "x", "y", "z"],
                     np.column_stack([q, measured(q, rng)]))


@pytest.fixture
def cal_file(tmp_path, capsys, data_file):
    out = tmp_path / "cal.json"
    ok(capsys, "calibrate", data_file, "--robot", "planar2", "--noise", str(SIGMA), "--out", out)
    return out


def test_registry_resolves_the_new_family(planar):
    assert registry.resolve("planar2") is planar
    assert registry.resolve("iwr").name == "iwr"
    assert "planar" in registry.known_families()


def test_jacobian_matches_finite_differences():
    """The analytic local twists against central differences of the closed-form poses (log of T^-1 T')."""
    import pinocchio as pin

    rng = np.random.default_rng(3)
    q, theta, h = K.sample_readings(ROB, 8, rng), TRUTH, 1e-6
    T, G = K.tip_jacobian(ROB, theta, q)
    for j in range(K.N_PAR):
        d = np.zeros(K.N_PAR)
        d[j] = h
        Tp, Tm = K.tip_poses(ROB, theta + d, q), K.tip_poses(ROB, theta - d, q)
        fd = np.array([pin.log6(np.linalg.inv(a) @ b).vector for a, b in zip(Tm, Tp)]) / (2 * h)
        assert np.abs(fd - G[:, :, j]).max() < 1e-8, K.PARAMETERS[j].name


def test_inverse_kinematics_both_branches():
    rng = np.random.default_rng(4)
    q = K.sample_readings(ROB, 50, rng, {"q2": (0.1, 2.8)})
    for sign in (1, -1):
        qs = q * [1, sign]
        p = K.tip_poses(ROB, TRUTH, qs)[:, :3, 3]
        qi, reach = K.inverse(ROB, TRUTH, p, np.sign(qs[:, 1] + TRUTH[3]))
        assert reach.all()
        assert np.abs(K.tip_poses(ROB, TRUTH, qi)[:, :3, 3] - p).max() < 1e-12


def test_calibrate_recovers_the_truth(cal_file):
    cal = json.loads(cal_file.read_text())
    assert cal["robot"] == "planar"
    par = {p["name"]: p for p in cal["parameters"]}
    names = [p.name for p in K.PARAMETERS]
    value = np.array([par[n]["value"] for n in names])
    std = np.array([par[n]["std"] for n in names])
    assert all(par[n]["identifiable"] for n in names)
    assert np.all(std > 0) and np.all(std[[0, 1, 4, 5]] < SIGMA) and np.all(std[2:4] < SIGMA / 0.3)
    z = (value - TRUTH) / std
    assert np.all(np.abs(z) < 3.5), dict(zip(names, z))
    # the noise was stated right: the reduced chi-square of 3 * 60 residuals less 6 parameters is near 1
    assert 0.7 < cal["fit"]["reduced_chi2"] < 1.35


def test_calibrate_names_unevaluated_rows_in_the_family_words(tmp_path, capsys, data_file, planar, monkeypatch, caplog):
    """Rows a family's fit left out are named with ITS reason (``unevaluated``), not the IWR's loops."""
    fit = planar.fit_statistics
    monkeypatch.setattr(planar, "fit_statistics", lambda cal: dict(fit(cal), unclosed_rows=[3]))
    ok(capsys, "calibrate", data_file, "--robot", "planar2", "--noise", str(SIGMA), "--out", tmp_path / "c.json")
    text = caplog.text
    assert "row 3" in text and planar.unevaluated in text and "loops" not in text


def test_calibrate_holds_what_the_data_cannot_determine(tmp_path, capsys):
    """q2 never moves: the tip is b + exp(i (q1 + dq1)) w with w = (a1 + da1) + (a2 + da2) exp(i (q2 + dq2)) one
    complex number, so of dq1, dq2, da1, da2 two directions are lost; the shared job says so through the
    family (held_at_nominal)."""
    rng = np.random.default_rng(11)
    q = np.column_stack([K.sample_readings(ROB, 30, rng)[:, 0], np.full(30, 0.9)])
    src = write_csv(tmp_path / "d.csv", ["q1", "q2", "x", "y", "z"], np.column_stack([q, measured(q, rng)]))
    out = ok(capsys, "calibrate", src, "--robot", "planar2", "--noise", str(SIGMA), "--out", tmp_path / "c.json")
    assert "joints never moved in these data: q2" in out and "2 unidentifiable direction(s) held at nominal" in out
    cal = json.loads((tmp_path / "c.json").read_text())
    assert [p["name"] for p in cal["parameters"] if not p["identifiable"]] == ["q1.offset", "q2.offset"]
    assert len(cal["unidentifiable"]) == 2


def test_the_family_owns_its_error_models(tmp_path, capsys, data_file):
    """``--model`` names are the family's (``check_model``), not a list in the command line."""
    out = ok(capsys, "calibrate", data_file, "--robot", "planar2", "--model", "lengths", "--noise", str(SIGMA),
             "--out", tmp_path / "c.json")
    assert "4 of 6 parameters" in out
    par = {p["name"]: p for p in json.loads((tmp_path / "c.json").read_text())["parameters"]}
    assert par["q1.offset"]["value"] == par["q2.offset"]["value"] == 0.0
    assert not par["q1.offset"]["identifiable"] and par["tool.placement.x"]["identifiable"]
    rc, _, err = run(capsys, "calibrate", data_file, "--robot", "planar2", "--model", "dh54", "--out", tmp_path / "d.json")
    assert rc == 2 and "the planar arm has the error models full, lengths" in err


def test_predict_matches_the_true_robot(tmp_path, capsys, cal_file):
    rng = np.random.default_rng(5)
    q = K.sample_readings(ROB, 40, rng)
    src = write_csv(tmp_path / "q.csv", ["q1", "q2", "label"], np.column_stack([q, np.arange(40)]))
    out = tmp_path / "pred.csv"
    ok(capsys, "predict", src, "--calibration", cal_file, "--uncertainty", "--out", out)
    pred = read_csv(out)
    true = K.tip_poses(ROB, TRUTH, q)
    e = np.column_stack([pred["x"], pred["y"], pred["z"]]) - true[:, :3, 3]
    assert np.abs(e).max() < SIGMA                         # below the noise of one measurement
    sd = np.sqrt(pred["cov_xx"] + pred["cov_yy"])
    assert np.all(np.linalg.norm(e, axis=1) < 4 * sd)      # within the predicted uncertainty
    assert np.all(pred["cov_zz"] == 0.0)                    # planar: z carries no parameter
    yaw = 2 * np.arctan2(pred["qz"], pred["qw"])
    assert np.abs(np.angle(np.exp(1j * (yaw - np.arctan2(true[:, 1, 0], true[:, 0, 0]))))).max() < 1e-4
    np.testing.assert_array_equal(pred["label"], np.arange(40))
    nominal = tmp_path / "nominal.csv"
    ok(capsys, "predict", src, "--robot", "planar2", "--out", nominal)
    np.testing.assert_allclose(read_csv(nominal)["x"], K.tip_poses(ROB, np.zeros(6), q)[:, 0, 3], rtol=0, atol=1e-15)


def test_predict_asks_the_family_for_its_stations(tmp_path, capsys, cal_file, planar, monkeypatch):
    """``--station``: the frames are the family's answer (``station_frames``), not an attribute of its calibration."""
    q = K.sample_readings(ROB, 5, np.random.default_rng(8))
    src = write_csv(tmp_path / "q.csv", ["q1", "q2"], q)
    rc, _, err = run(capsys, "predict", src, "--calibration", cal_file, "--station", "A", "--out", tmp_path / "a.csv")
    assert rc == 2 and "several tracker stations" in err
    T_M_A = np.eye(4)
    T_M_A[:3, 3] = [0.5, -0.25, 0.0]
    monkeypatch.setattr(planar, "station_frames", lambda cal: {"A": T_M_A}, raising=False)
    ok(capsys, "predict", src, "--calibration", cal_file, "--station", "A", "--out", tmp_path / "b.csv")
    ok(capsys, "predict", src, "--calibration", cal_file, "--out", tmp_path / "m.csv")
    a, m = read_csv(tmp_path / "b.csv"), read_csv(tmp_path / "m.csv")
    np.testing.assert_allclose(a["x"], m["x"] - 0.5, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a["y"], m["y"] + 0.25, rtol=0, atol=1e-15)


def test_compensate_puts_the_true_robot_on_the_desired_points(tmp_path, capsys, cal_file):
    rng = np.random.default_rng(6)
    p = K.tip_poses(ROB, TRUTH, K.sample_readings(ROB, 30, rng, {"q2": (0.2, 2.6)}))[:, :3, 3]
    poses = write_csv(tmp_path / "poses.csv", ["x", "y", "z"], np.vstack([p, [[2.0, 0.0, 0.0], [0.5, 0.3, 0.1]]]))
    out = tmp_path / "cmd.csv"
    rc, _, err = run(capsys, "compensate", poses, "--calibration", cal_file, "--out", out)
    assert rc == 3 and "row 31" in err and "row 32" in err and "z = 0" in err
    cmd = read_csv(out)
    np.testing.assert_array_equal(cmd["poses_row"], np.arange(1, 31))
    reached = K.tip_poses(ROB, TRUTH, np.column_stack([cmd["q1"], cmd["q2"]]))[:, :3, 3]
    miss = np.linalg.norm(reached - p, axis=1)
    nominal_out = tmp_path / "nominal_cmd.csv"
    run(capsys, "compensate", poses, "--robot", "planar2", "--out", nominal_out)
    nom = read_csv(nominal_out)                    # the nominal robot (base at M's origin) misses, or cannot reach
    at = nom["poses_row"].astype(int) - 1
    assert 10 < len(at) < 30
    miss_nominal = np.linalg.norm(K.tip_poses(ROB, TRUTH, np.column_stack([nom["q1"], nom["q2"]]))[:, :3, 3] - p[at],
                                  axis=1)
    assert miss.max() < SIGMA and miss_nominal.min() > 100 * miss.max()
    # the desired points' own branch (elbow +, model angle 2 >= 0 of the calibration)
    assert np.all(cmd["q2"] + json.loads(cal_file.read_text())["parameters"][3]["value"] >= 0)


def test_plan_beats_random_and_agrees_with_the_family_jacobian(tmp_path, capsys):
    out = tmp_path / "plan.csv"
    ok(capsys, "plan", "--robot", "planar2", "--poses", "8", "--candidates", "400", "--noise", str(SIGMA),
       "--curve-points", "0", "--out", out, "--seed", "2")
    res = json.loads((tmp_path / "plan.json").read_text())
    assert res["family"] == "planar" and res["n_identifiable"] == 6
    assert res["predicted_rms_m"] < res["random_rms_m"]["median"]
    plan = read_csv(out)
    q = np.column_stack([plan["q1"], plan["q2"]])
    # independent: the covariance of a fit on these poses, sigma^2 (J^T J)^-1 of the tip's positions, and
    # its mean squared error over the workspace (many uniform readings, the planner's held-out distribution)
    _, G = K.tip_jacobian(ROB, np.zeros(6), q)
    J = G[:, :3].reshape(-1, 6)                              # tip frame = rotation only: norms as in M
    Sigma = SIGMA ** 2 * np.linalg.inv(J.T @ J)
    Th, Gh = K.tip_jacobian(ROB, np.zeros(6), K.sample_readings(ROB, 20000, np.random.default_rng(9)))
    A = Th[:, :3, :3] @ Gh[:, :3]
    rms = np.sqrt(np.einsum("nij,jk,nik->", A, Sigma, A) / len(A))
    assert res["predicted_rms_m"] == pytest.approx(rms, rel=0.1)


def test_validate_improves_on_the_registered_nominal(tmp_path, capsys, cal_file):
    rng = np.random.default_rng(7)
    q = K.sample_readings(ROB, 30, rng)
    src = write_csv(tmp_path / "held.csv", ["q1", "q2", "x", "y", "z"], np.column_stack([q, measured(q, rng)]))
    res = json.loads(ok(capsys, "validate", src, "--calibration", cal_file, "--json"))
    assert res["after"]["pos_rms_m"] < 2 * SIGMA < 0.01 * res["before"]["pos_rms_m"]
    assert res["coverage"]["n"] == 30


def test_simulate_then_calibrate_recovers_the_simulated_truth(tmp_path, capsys):
    """The shared simulate job with the family's simulate block: the tip pose (yaw measured too), then calibrate."""
    sim = tmp_path / "sim"
    ok(capsys, "simulate", "--robot", "planar2", "--poses", "50", "--noise", "2e-5,1e-5", "--seed", "3", "--out", sim)
    truth = json.loads((sim / "truth.json").read_text())
    assert truth["family"] == "planar"
    true = np.array([p["value"] for p in truth["parameters"]])
    ok(capsys, "calibrate", sim / "identification.csv", "--robot", "planar2", "--noise", "2e-5,1e-5",
       "--out", tmp_path / "cal.json")
    par = json.loads((tmp_path / "cal.json").read_text())["parameters"]
    z = (np.array([p["value"] for p in par]) - true) / np.array([p["std"] for p in par])
    assert np.all(np.abs(z) < 3.5), z
    # the simulated true tip poses are the closed form of the truth
    d = read_csv(sim / "identification.csv")
    T = K.tip_poses(ROB, true, np.column_stack([d["q1"], d["q2"]]))
    xyz = np.array([t["xyz"] for t in truth["identification_true_poses"]])
    np.testing.assert_allclose(xyz, T[:, :3, 3], rtol=0, atol=1e-12)
    assert np.abs(np.column_stack([d["x"], d["y"], d["z"]]) - xyz).max() < 6 * 2e-5    # the noise only


def test_identifiability_and_export(tmp_path, capsys, data_file, cal_file):
    res = json.loads(ok(capsys, "identifiability", data_file, "--robot", "planar2", "--noise", str(SIGMA), "--json"))
    assert res["rank"] == 6 and res["model"] == "full" and not res["joints_never_moved"]
    ok(capsys, "export", cal_file, "--out", tmp_path / "exp")
    exp = json.loads((tmp_path / "exp" / "planar2.json").read_text())
    assert exp["a1_m"] == pytest.approx(K.A1 + TRUTH[4], abs=3e-5) and exp["a2_m"] == pytest.approx(K.A2 + TRUTH[5], abs=3e-5)


def test_a_family_without_the_report_block_is_told_so(tmp_path, capsys, cal_file):
    """The report is an optional block of the interface: the planar family has none, so ``report``
    refuses in one line (exit 2) naming what is missing, and writes nothing."""
    rc, _, err = run(capsys, "report", cal_file, "--out", tmp_path / "rep")
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "the planar robot family has no report page (it offers none of report_data, report_errors" in err
    assert not (tmp_path / "rep").exists()


def test_show_is_refused_for_a_family_without_a_view_of_readings(tmp_path, capsys):
    rc, _, err = run(capsys, "show", "--robot", "planar2", "--out", tmp_path / "v.html")
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "the planar robot family has no view of readings" in err and not (tmp_path / "v.html").exists()
