"""Calibration and prediction under load (issue "stiffness"): the loaded pose model of both families.

Checks against independent computations: the loaded pose model's Jacobian against central
differences (exact in the compliances, the documented approximation in the geometry); a zero
load reproduces today's unloaded results bit for bit; a loaded IWR and a loaded UR5 calibration
recover the true stiffnesses within a few standard deviations and predict held-out loaded poses
(also under twice the loads) within 1.5x of the noise limit (the fit's covariance propagated to
the held-out poses); the CLI reads wrench columns, writes the stiffness block and predicts loaded
poses equal to the model's.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.identify import calibrate
from iwr_calib.calibrate.iwr_poses import IWRCompliance, IWRPoseModel
from iwr_calib.calibrate.loads import LoadedPoseModel
from iwr_calib.calibrate.target_objective import TargetProblem
from iwr_calib.measure.dataset import Dataset, Noise
from iwr_calib.model import elastostatics as E
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations

ROBOT = load_robot("iwr")
NOISE = Noise(position=3e-6, rotation=3e-6, leg=3e-6)


def _wrenches(rng, n, f=3000.0, m=300.0):
    W = np.zeros((n, 6))
    W[:, :3] = rng.uniform(-f, f, (n, 3))
    W[:, 3:] = rng.uniform(-m, m, (n, 3))
    return W


@pytest.fixture(scope="module")
def iwr_case():
    """A perturbed IWR with secret stiffnesses, 80 loaded identification and 40 held-out poses."""
    rng = np.random.default_rng(0)
    em = EM.make_error_model("full", ROBOT.geometry, ROBOT.config)
    theta = rng.normal(0, 1, em.n) * np.where([p.unit == "rad" for p in em.parameters], 1e-3, 0.5e-3)
    truth = em.geometry(theta)
    s_true = rng.uniform(-0.4, 0.6, 10)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 120, 1)
    W = _wrenches(rng, 120)
    T = E.loaded_tool_poses(truth, cfg.q, cfg.legs, W, s_true, ROBOT.stiffness).T_M_T
    Tm = T @ se3.exp6(rng.normal(0, 3e-6, (120, 6)))
    data = Dataset(q=cfg.q[:80], legs=cfg.legs[:80], T_M_T=Tm[:80], wrench=W[:80])
    cal = calibrate(ROBOT, data, model="full", noise=NOISE)
    return dict(truth=truth, s=s_true, cfg=cfg, W=W, T=T, Tm=Tm, data=data, cal=cal)


def _fd(model, theta, cols, h):
    out = []
    for j in cols:
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        Tp, Tn = model.target_poses(tp)[0], model.target_poses(tm)[0]
        out.append(se3.log6(se3.inv(Tn.reshape(-1, 4, 4)) @ Tp.reshape(-1, 4, 4)).reshape(Tp.shape[:-2] + (6,)) / (2 * h))
    return np.stack(out, axis=-1)


def test_loaded_jacobian_exact_in_the_compliances_and_first_order_in_the_geometry():
    rng = np.random.default_rng(3)
    em = EM.make_error_model("full", ROBOT.geometry, ROBOT.config)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 10, 4)
    poses = IWRPoseModel(em, cfg.q, cfg.legs, tool_only=True)
    model = LoadedPoseModel(poses, _wrenches(rng, 10), IWRCompliance(ROBOT.stiffness))
    theta = np.concatenate([rng.normal(0, 5e-4, em.n), rng.uniform(-0.3, 0.3, 10)])
    _, G = model.target_jacobian(theta)
    s_cols = list(range(em.n, em.n + 10))
    fd_s = _fd(model, theta, s_cols, 1e-5)
    np.testing.assert_allclose(G[..., s_cols], fd_s, rtol=0, atol=1e-6 * np.abs(fd_s).max())
    g_cols = list(range(em.n))
    # the geometry columns are exactly the kinematics' Jacobian at the loaded readings with tau held ...
    held, _, _ = model.yielded(theta)

    class Held:
        def target_poses(self, th):
            return held.target_poses(th[:em.n])

    fd_held = _fd(Held(), theta, g_cols, 1e-7)
    np.testing.assert_allclose(G[..., g_cols], fd_held, rtol=0, atol=2e-6 * np.abs(fd_held).max())
    # ... and what that leaves out, the change of the joints' loads with the geometry, is small: about
    # deflection x (lever-arm sensitivity), seen 2.2e-3 of the largest column at 3 kN / 300 N m
    fd_g = _fd(model, theta, g_cols, 1e-7)
    err = np.abs(G[..., g_cols] - fd_g).max()
    assert 1e-6 * np.abs(fd_g).max() < err < 5e-3 * np.abs(fd_g).max(), err


def test_zero_load_reproduces_the_unloaded_calibration_bit_for_bit():
    rng = np.random.default_rng(5)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 30, 6)
    T = cfg.T_M_T @ se3.exp6(rng.normal(0, 3e-6, (30, 6)))
    a = calibrate(ROBOT, Dataset(q=cfg.q, legs=cfg.legs, T_M_T=T), noise=NOISE)
    b = calibrate(ROBOT, Dataset(q=cfg.q, legs=cfg.legs, T_M_T=T, wrench=np.zeros((30, 6))), noise=NOISE)
    assert np.array_equal(a.theta, b.theta) and b.stiffness is None
    poses = IWRPoseModel(a_em := EM.make_error_model("full", ROBOT.geometry, ROBOT.config), cfg.q, cfg.legs,
                         tool_only=True)
    loaded = LoadedPoseModel(poses, np.zeros((30, 6)), IWRCompliance(ROBOT.stiffness))
    th = np.zeros(a_em.n + 10)
    assert np.array_equal(loaded.target_poses(th)[0], poses.target_poses(th[:a_em.n])[0])


def test_iwr_loaded_calibration_recovers_the_stiffnesses(iwr_case):
    cal, s_true = iwr_case["cal"], iwr_case["s"]
    n = len(cal.parameters) - 10
    std = cal.std[n:]
    assert cal.identifiability.identifiable[-10:] == list(range(n, n + 10))       # every stiffness determined
    z = (cal.stiffness - s_true) / std
    assert np.max(np.abs(z)) < 4.5, z
    assert "determine lambda_1" in cal.fit["stiffness"]["words"]


def _heldout_limit(cal, case, W):
    """RMS position error of held-out loaded poses the fit's covariance predicts (linearised)."""
    em = EM.make_error_model(cal.model, cal.nominal, ROBOT.config)
    cfg = case["cfg"]
    poses = IWRPoseModel(em, cfg.q[80:], cfg.legs[80:], tool_only=True)
    model = LoadedPoseModel(poses, W, IWRCompliance(ROBOT.stiffness))
    T, G = model.target_jacobian(cal.theta)
    idx = cal.identifiability.identifiable
    Jp = np.einsum("nij,njk->nik", T[:, 0, :3, :3], G[:, 0, :3, :])[..., idx]
    full = TargetProblem(LoadedPoseModel(IWRPoseModel(em, case["data"].q, case["data"].legs, tool_only=True,
                                                      T0=case["data"].T_M_T), case["data"].wrench,
                                         IWRCompliance(ROBOT.stiffness)),
                         __import__("iwr_calib.calibrate.objectives", fromlist=["tool_as_target"]).tool_as_target(
                             case["data"], False), NOISE)
    J = full.jacobian(cal.theta)[:, idx]
    C = np.linalg.inv(J.T @ J)
    var = np.einsum("nij,jk,nik->n", Jp, C, Jp)
    return float(np.sqrt(np.mean(var)))


@pytest.mark.parametrize("factor", [1.0, 2.0])
def test_iwr_loaded_predictions_reach_the_noise_limit(iwr_case, factor):
    """Held-out loaded poses (and under twice the identification loads: extrapolation) within 1.5x of
    the linearised noise limit of the fit."""
    c, cal = iwr_case, iwr_case["cal"]
    cfg, W = c["cfg"], factor * c["W"][80:]
    T_true = E.loaded_tool_poses(c["truth"], cfg.q[80:], cfg.legs[80:], W, c["s"], ROBOT.stiffness).T_M_T
    T_pred = E.loaded_tool_poses(cal.geometry, cfg.q[80:], cfg.legs[80:], W, cal.stiffness, ROBOT.stiffness).T_M_T
    rms = float(np.sqrt(np.mean(np.sum((T_pred[:, :3, 3] - T_true[:, :3, 3]) ** 2, axis=1))))
    limit = _heldout_limit(cal, c, W)
    assert rms < 1.5 * limit, (rms, limit)
    # and the deflection itself is two orders of magnitude above that
    T0 = E.loaded_tool_poses(c["truth"], cfg.q[80:], cfg.legs[80:], 0 * W, c["s"], ROBOT.stiffness).T_M_T
    assert np.median(np.linalg.norm(T_true[:, :3, 3] - T0[:, :3, 3], axis=1)) > 50 * rms


def test_stiffness_choice_holds_the_others(iwr_case):
    data = iwr_case["data"]
    cal = calibrate(ROBOT, data, noise=NOISE, stiffness="carriage")
    n = len(cal.parameters) - 10
    assert np.all(cal.stiffness[4:] == 0) and np.all(cal.stiffness[:4] != 0)
    assert all(n + i in cal.identifiability.dropped for i in range(4, 10))
    # held legs at nominal: the fit absorbs their deflection into wrong geometry, residuals far above noise
    assert cal.fit["reduced_chi2"] > 10 * iwr_case["cal"].fit["reduced_chi2"]


def test_axial_loads_only_cannot_tell_every_stiffness_apart():
    """Loads along one direction of the tool only: the analysis names the stiffnesses it cannot separate."""
    rng = np.random.default_rng(8)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 40, 9)
    W = np.zeros((40, 6))
    W[:, 2] = 2000.0                      # the same push along z_T in every pose
    T = E.loaded_tool_poses(ROBOT.geometry, cfg.q, cfg.legs, W, None, ROBOT.stiffness).T_M_T
    T = T @ se3.exp6(rng.normal(0, 3e-6, (40, 6)))
    cal = calibrate(ROBOT, Dataset(q=cfg.q, legs=cfg.legs, T_M_T=T, wrench=W), noise=NOISE, model="full")
    words = cal.fit["stiffness"]["words"]
    assert "determine" in words
    n = len(cal.parameters) - 10
    fitted = [i for i in range(10) if n + i in cal.identifiability.identifiable]
    assert len(fitted) >= 1


def test_serial_loaded_calibration_recovers_joint_stiffness():
    from iwr_calib.serial.calibration import calibrate_serial
    from iwr_calib.serial.load import load_serial
    from iwr_calib.serial.loads import loaded_joint_readings, nominal_stiffness
    from iwr_calib.serial.simulate import random_errors

    rob = load_serial("ur5")
    rng = np.random.default_rng(2)
    theta = random_errors(rob, rng)
    s_true = rng.uniform(-0.3, 0.5, rob.n_joints)
    q = rob.random_configurations(80, rng)
    W = _wrenches(rng, 80, f=200.0, m=20.0)
    model = rob.perturbed_model(theta)
    qL = loaded_joint_readings(rob, model, q, W, s_true)
    T = rob.tool_poses(qL, model=model) @ se3.exp6(rng.normal(0, 3e-6, (80, 6)))
    cal = calibrate_serial(rob, q, T_meas=T, noise=NOISE, wrench=W)
    k0 = nominal_stiffness(rob)
    assert cal.stiffness is not None and len(cal.stiffness) == rob.n_joints
    z = (cal.stiffness - s_true) / cal.std[rob.n_parameters:]
    assert np.max(np.abs(z)) < 4.5, z
    # the physical stiffnesses, k = k0 / (1 + s), within 5 % of the truth
    np.testing.assert_allclose(k0 / (1 + cal.stiffness), k0 / (1 + s_true), rtol=0.05)


def test_cli_under_load_round_trip(iwr_case, tmp_path):
    """calibrate reads fx..mz, writes the stiffness block; predict writes loaded poses equal to the model's."""
    from iwr_calib.cli.app import main
    from iwr_calib.measure.csvio import Measurements, write_measurements

    c = iwr_case
    sl = slice(0, 80)
    write_measurements(tmp_path / "id.csv", Measurements(q=c["cfg"].q[sl], legs=c["cfg"].legs[sl],
                                                         position=c["Tm"][sl, :3, 3],
                                                         quat=se3.matrix_to_quat(c["Tm"][sl, :3, :3]), wrench=c["W"][sl]))
    assert main(["calibrate", str(tmp_path / "id.csv"), "--out", str(tmp_path / "cal.json"),
                 "--noise", "3e-6"]) == 0
    d = json.loads((tmp_path / "cal.json").read_text())
    block = d["stiffness"]
    np.testing.assert_allclose(block["s"], c["cal"].stiffness, rtol=0, atol=1e-9)
    assert [j["joint"] for j in block["joints"]] == ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
    assert block["joints"][0]["unit"] == "N/m" and block["joints"][4]["unit"] == "Pa"
    sv = slice(80, 120)
    write_measurements(tmp_path / "r.csv", Measurements(q=c["cfg"].q[sv], legs=c["cfg"].legs[sv], wrench=c["W"][sv]))
    assert main(["predict", str(tmp_path / "r.csv"), "--calibration", str(tmp_path / "cal.json"),
                 "--out", str(tmp_path / "p.csv")]) == 0
    rows = np.genfromtxt(tmp_path / "p.csv", delimiter=",", names=True)
    from iwr_calib.calibrate.calfile import load_calibration

    loaded = load_calibration(tmp_path / "cal.json")
    T = E.loaded_tool_poses(loaded.geometry, c["cfg"].q[sv], c["cfg"].legs[sv], c["W"][sv], loaded.stiffness,
                            ROBOT.stiffness).T_M_T
    np.testing.assert_allclose(np.column_stack([rows["x"], rows["y"], rows["z"]]), T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(np.column_stack([rows[k] for k in ("fx", "fy", "fz", "mx", "my", "mz")]), c["W"][sv])


def test_compensate_under_load_puts_the_true_loaded_robot_at_the_desired_pose(iwr_case, tmp_path):
    """Set-points for desired poses under given loads: the true robot, loaded, reaches them within 1.5x
    of the calibration's own held-out prediction error; the model's loaded forward kinematics of the
    written set-points gives the desired poses back (1e-9)."""
    from iwr_calib.calibrate.calfile import load_calibration, save_calibration
    from iwr_calib.cli.app import main

    c = iwr_case
    cal_path = save_calibration(c["cal"], tmp_path / "cal.json")
    cfg, W = c["cfg"], c["W"][80:]
    T_des = E.loaded_tool_poses(c["truth"], cfg.q[80:], cfg.legs[80:], W, c["s"], ROBOT.stiffness).T_M_T
    quat = se3.matrix_to_quat(T_des[:, :3, :3])
    cols = ["x", "y", "z", "qx", "qy", "qz", "qw", "fx", "fy", "fz", "mx", "my", "mz"]
    vals = np.column_stack([T_des[:, :3, 3], quat, W])
    (tmp_path / "poses.csv").write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(x)) for x in r)
                                                                        for r in vals) + "\n")
    assert main(["compensate", str(tmp_path / "poses.csv"), "--calibration", str(cal_path), "--out",
                 str(tmp_path / "cmd.csv")]) == 0
    rows = np.genfromtxt(tmp_path / "cmd.csv", delimiter=",", names=True)
    r = np.column_stack([rows[n] for n in ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")])
    order = rows["poses_row"].astype(int) - 1
    loaded = load_calibration(cal_path)
    T_model = E.loaded_tool_poses(loaded.geometry, r[:, :4], r[:, 4:], W[order], loaded.stiffness,
                                  ROBOT.stiffness).T_M_T
    np.testing.assert_allclose(T_model[:, :3, 3], T_des[order, :3, 3], atol=1e-9)
    T_true = E.loaded_tool_poses(c["truth"], r[:, :4], r[:, 4:], W[order], c["s"], ROBOT.stiffness).T_M_T
    miss = float(np.sqrt(np.mean(np.sum((T_true[:, :3, 3] - T_des[order, :3, 3]) ** 2, axis=1))))
    assert miss < 1.5 * _heldout_limit(c["cal"], c, W), miss
    # the set-points differ from the unloaded inverse kinematics by the joints' yield
    from iwr_calib.iwr.compensation import compensate

    plain = compensate(loaded.geometry, ROBOT.ranges, T_des[order], r[:, :4], free=np.zeros(4, dtype=bool))
    assert np.median(np.abs(plain.readings[:, 4:] - r[:, 4:])) > 1e-6
    # COMMANDS.csv carries each row's load: predict on it gives the desired poses back
    np.testing.assert_array_equal(np.column_stack([rows[k] for k in ("fx", "fy", "fz", "mx", "my", "mz")]), W[order])
    assert main(["predict", str(tmp_path / "cmd.csv"), "--calibration", str(cal_path), "--out",
                 str(tmp_path / "back.csv")]) == 0
    back = np.genfromtxt(tmp_path / "back.csv", delimiter=",", names=True)
    np.testing.assert_allclose(np.column_stack([back[k] for k in ("x", "y", "z")]), T_des[order, :3, 3], atol=1e-9)


def test_identifiability_of_loaded_data_is_the_calibrations(iwr_case):
    """``iwr-calib identifiability`` on a file under load analyses the problem ``calibrate`` solves: the
    forward objective with the ten compliances, the same identifiable parameters (it used to analyse the
    unloaded inverse problem, 82 parameters, and say nothing of the stiffnesses)."""
    from iwr_calib.calibrate.identify import analyse_data

    cal = iwr_case["cal"]
    ident, kind, unclosed = analyse_data(ROBOT, iwr_case["data"], model="full", noise=NOISE)
    assert kind == "forward" and unclosed == []
    assert [p.name for p in ident.parameters] == [p.name for p in cal.parameters]
    assert ident.identifiable == cal.identifiability.identifiable
    assert [p.name for p in ident.parameters[-10:]] == [f"{n}.compliance" for n in
                                                         ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")]


def test_stiffness_words_tell_held_by_the_option_from_not_determined():
    """The words of the stiffness block: the joints --stiffness holds are named as held by it, not as
    stiffnesses the loads cannot determine."""
    from types import SimpleNamespace

    from iwr_calib.calibrate.identify_forward import held_stiffness, stiffness_words

    n = 7
    none = stiffness_words(SimpleNamespace(identifiable=[0, 1, 2]), n, held_stiffness("none", n), "none")
    assert "determine" not in none and "held at nominal by --stiffness none: lambda_1, lambda_2" in none
    carriage = stiffness_words(SimpleNamespace(identifiable=[0, 7, 8, 9, 10]), n, held_stiffness("carriage", n),
                               "carriage")
    assert carriage.startswith("the loads in these data determine lambda_1, lambda_2, lambda_3, lambda_4")
    assert "held at nominal by --stiffness carriage: B_h,1, B_h,2, B_h,3, B_h,4, B_h,5, B_h,6" in carriage
    assert "not separable" not in carriage
    # all fitted but q4 and l6 lost to the geometry (e.g. loads along one direction)
    lost = stiffness_words(SimpleNamespace(identifiable=[n + i for i in range(10) if i not in (3, 9)]), n, [], "all")
    assert lost.endswith("held at nominal, not separable from the geometry and the other stiffnesses with these "
                         "loads: lambda_4, B_h,6")
    assert "--stiffness" not in lost


def test_serial_identifiability_of_loaded_data_is_the_calibrations(tmp_path, capsys):
    """A serial robot's ``identifiability`` under load analyses the problem ``calibrate`` solves: the
    same identifiable parameters, the six compliances among them (it used to leave the loads out),
    and the summary names the joints; a file without loads has no stiffness entry."""
    from cli_run import ok

    ok(capsys, "simulate", "--robot", "ur5", "--out", tmp_path / "sim", "--poses", "50", "--loads", "300,30",
       "--seed", "3")
    data = tmp_path / "sim" / "identification.csv"
    d = json.loads(ok(capsys, "identifiability", data, "--robot", "ur5", "--json"))
    ok(capsys, "calibrate", data, "--robot", "ur5", "--out", tmp_path / "cal.json")
    cal = json.loads((tmp_path / "cal.json").read_text())
    assert set(d["identifiable"]) == set(cal["identifiable"])
    joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint"]
    assert [f"{j}.compliance" for j in joints] == [n for n in d["identifiable"] if n.endswith(".compliance")]
    assert d["stiffness"] == {"determined": joints, "not_determined": []}
    text = ok(capsys, "identifiability", data, "--robot", "ur5")
    assert "stiffness: the loads determine shoulder_pan_joint, shoulder_lift_joint, elbow_joint" in text
    ok(capsys, "simulate", "--robot", "ur5", "--out", tmp_path / "plain", "--poses", "30", "--seed", "3")
    plain = json.loads(ok(capsys, "identifiability", tmp_path / "plain" / "identification.csv", "--robot", "ur5",
                          "--json"))
    assert "stiffness" not in plain and not any(n.endswith(".compliance") for n in plain["identifiable"])


def test_stiffness_summary_splits_the_compliances_by_identifiability():
    from types import SimpleNamespace

    from iwr_calib.calibrate.parameters import Parameter
    from iwr_calib.jobs.identifiability import stiffness_summary

    params = (Parameter("q1", "offset"), Parameter("q1", "compliance"), Parameter("l1", "compliance"),
              Parameter("l2", "compliance"))
    got = stiffness_summary(SimpleNamespace(parameters=params, identifiable=[0, 2]))
    assert got == {"determined": ["l1"], "not_determined": ["q1", "l2"]}
    assert stiffness_summary(SimpleNamespace(parameters=params[:1], identifiable=[0])) is None
