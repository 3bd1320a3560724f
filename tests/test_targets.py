"""Measured targets (issue 11): Jacobians, closed-form start far away, CLI round trip, errors."""

import contextlib
import csv
import io

import numpy as np
import pytest

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.objectives import Objective
from iwr_calib.cli import main
from iwr_calib.measure import targets as TG
from iwr_calib.measure.dataset import Dataset
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations

ROBOT = load_robot("iwr")
READ = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def test_target_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    tg = (TG.Target("target1", 1, "point", se3.exp6(np.array([0.1, -0.05, 0.08, 0, 0, 0]))),
          TG.Target("target2", 2, "frame", se3.exp6(np.array([-0.15, 0.1, 0.05, 0.3, -0.5, 0.4]))))
    g = TG.with_targets(ROBOT.geometry, tg)
    cfg = sample_configurations(g, ROBOT.ranges, 12, 3)
    d = Dataset(q=cfg.q, legs=cfg.legs, targets=TG.observe(cfg.T_M_T, tg, missing=0.25, rng=rng))
    obj = Objective(d, "forward")
    assert obj.observed.sum() < obj.m          # some readings are unseen
    for name in ("full", "poe60"):
        em = EM.make_error_model(name, g, ROBOT.config)
        th = 1e-4 * rng.standard_normal(em.n)
        J = obj.jacobian(em, th)
        h = 1e-7
        Jfd = np.array([(obj.residuals(em.geometry(th + h * e)) - obj.residuals(em.geometry(th - h * e))) / (2 * h)
                        for e in np.eye(em.n)]).T
        assert np.abs(J - Jfd).max() < 1e-6 * np.abs(Jfd).max()
        assert np.all(J[~obj.observed] == 0)


def _write(path, q, legs, pos):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        K_ = pos.shape[1]
        w.writerow(READ + [f"{a}{k}" for k in range(1, K_ + 1) for a in "xyz"])
        for i in range(len(q)):
            cells = [repr(float(v)) for v in list(q[i]) + list(legs[i])]
            for k in range(K_):
                cells += ["" if np.isnan(v) else repr(float(v)) for v in pos[i, k]]
            w.writerow(cells)


@pytest.fixture(scope="module")
def three_reflectors(tmp_path_factory):
    """60 + 30 poses of a robot with random errors, tracker 3 m away and rotated ~120 deg,
    three reflectors up to 0.3 m from T, 20 % of readings missing."""
    rng = np.random.default_rng(5)
    tmp = tmp_path_factory.mktemp("targets")
    tg = tuple(TG.default_target(k, "point") for k in (1, 2, 3))
    P = np.array([se3.exp6(np.concatenate([rng.uniform(-0.3, 0.3, 3), np.zeros(3)])) for _ in tg])
    em = EM.make_error_model("full", ROBOT.geometry, ROBOT.config)
    theta = rng.normal(0, 3e-4, em.n)
    theta[:6] = [3.0, -1.0, 0.5, 0.3, -2.0, 1.0]
    truth = em.geometry(theta)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 90, 7)
    T = K.tool_poses(truth, cfg.q, cfg.legs).T_M_T
    sigma = 3e-6
    td = TG.observe(T, tg, P, sigma_p=sigma, missing=0.2, rng=rng)
    _write(tmp / "ident.csv", cfg.q[:60], cfg.legs[:60], td.position[:60])
    _write(tmp / "valid.csv", cfg.q[60:], cfg.legs[60:], np.stack([(T[60:] @ P[k])[:, :3, 3] for k in range(3)], 1))
    true_valid = np.stack([(T[60:] @ P[k])[:, :3, 3] for k in range(3)], 1)
    return tmp, true_valid, sigma


def test_three_reflectors_calibrate_and_predict_at_the_noise_limit(three_reflectors):
    tmp, true_valid, sigma = three_reflectors
    rc, out, err = run("calibrate", tmp / "ident.csv", "--out", tmp / "cal.json", "--quiet", "--force")
    assert rc == 0, err
    # three reflectors observe the platform pose: the robot's rank is that of full-pose data (54)
    # plus the 3 shape parameters of the reflector triangle (9 unknowns less the 6-DOF gauge of T)
    assert "57 of 91 parameters identifiable" in out
    rc, _, err = run("predict", tmp / "valid.csv", "--calibration", tmp / "cal.json", "--out", tmp / "pred.csv")
    assert rc == 0, err
    rows = list(csv.DictReader(open(tmp / "pred.csv")))
    for k in range(3):
        p = np.array([[float(r[f"{a}{k + 1}"]) for a in "xyz"] for r in rows])
        rms = np.sqrt(np.mean(np.sum((p - true_valid[:, k]) ** 2, 1)))
        # noise limit of a 57-parameter fit on ~145 position readings: about sigma * sqrt(3 * 57/435) ~ 2 um
        assert rms < 2 * sigma, rms


def test_target_errors_are_one_line(three_reflectors, tmp_path):
    tmp, _, _ = three_reflectors
    yml = tmp_path / "t.yaml"
    yml.write_text("targets:\n  - {name: target1, kind: point}\n  - {name: target7, kind: point}\n")
    rc, _, err = run("calibrate", tmp / "ident.csv", "--out", tmp_path / "c.json", "--targets", yml)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "target7" in err
    rows = list(csv.reader(open(tmp / "ident.csv")))
    for r in rows[1:]:
        r[16:19] = ["", "", ""]
    with open(tmp_path / "never.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    rc, _, err = run("calibrate", tmp_path / "never.csv", "--out", tmp_path / "c2.json")
    assert rc == 2 and "target3 is never seen" in err


@pytest.mark.parametrize("pose", [False, True], ids=["reflector-100mm-position-only", "probe-150mm-40deg-full-pose"])
def test_plain_columns_of_a_far_reflector_or_probe_reach_the_noise_limit(pose):
    """Issue 11's first two cases: without a targets file the measured point/frame is the tool;
    its offset from the nominal T is found in closed form, whatever its size."""
    from iwr_calib.calibrate.identify import calibrate

    rng = np.random.default_rng(11)
    em = EM.make_error_model("full", ROBOT.geometry, ROBOT.config)
    truth = em.geometry(rng.normal(0, 3e-4, em.n))
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 80, 3)
    P = se3.exp6(np.array([0.1, 0.08, -0.08, 0.4, -0.5, 0.3]) if pose else np.array([0.06, -0.05, 0.06, 0, 0, 0]))
    X = K.tool_poses(truth, cfg.q, cfg.legs).T_M_T @ P
    sigma = 3e-6
    Xn = X.copy()
    Xn[:, :3, 3] += sigma * rng.standard_normal((80, 3))
    Xn[:, :3, :3] = Xn[:, :3, :3] @ se3.exp3(sigma * rng.standard_normal((80, 3)))
    d = Dataset(q=cfg.q[:50], legs=cfg.legs[:50], T_M_T=Xn[:50]) if pose else \
        Dataset(q=cfg.q[:50], legs=cfg.legs[:50], position=Xn[:50, :3, 3])
    cal = calibrate(ROBOT, d, model="full")
    pred = K.tool_poses(cal.geometry, cfg.q[50:], cfg.legs[50:]).T_M_T
    rms = np.sqrt(np.mean(np.sum((pred[:, :3, 3] - X[50:, :3, 3]) ** 2, 1)))
    assert rms < 3 * sigma, rms            # release 0.1: 1.5 mm residuals / "the fit diverged"


def _random_setup(seed, kinds, n=80):
    rng = np.random.default_rng(seed)
    tg, P = [], []
    for k, kind in enumerate(kinds, start=1):
        tg.append(TG.default_target(k, kind))
        d = rng.normal(size=3)
        axis = rng.normal(size=3)
        angle = np.pi * rng.uniform(0.5, 1.0) if kind == "frame" else 0.0
        P.append(se3.exp6(np.concatenate([0.5 * rng.uniform(0.3, 1.0) * d / np.linalg.norm(d),
                                          angle * axis / np.linalg.norm(axis)])))
    em = EM.make_error_model("full", ROBOT.geometry, ROBOT.config)
    theta = rng.normal(0, 3e-4, em.n)
    # the tracker 3 m away, rotated by 120 degrees
    axis = rng.normal(size=3)
    theta[:6] = np.concatenate([3.0 * axis / np.linalg.norm(axis), np.radians(120) * axis / np.linalg.norm(axis)])
    truth = em.geometry(theta)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, n, seed)
    T = K.tool_poses(truth, cfg.q, cfg.legs).T_M_T
    return rng, tuple(tg), np.array(P), truth, cfg, T


@pytest.mark.parametrize("seed,kinds", [(21, ("point", "frame")), (22, ("point", "point", "frame", "point"))])
def test_random_targets_reach_the_linearised_noise_limit_and_the_truth_started_fit(seed, kinds):
    from iwr_calib.calibrate.identify import Fitter, calibrate, error_model_of
    from iwr_calib.calibrate.problem import ModelProblem
    from iwr_calib.measure.dataset import Noise

    rng, tg, P, truth, cfg, T = _random_setup(seed, kinds)
    sigma = 5e-6
    noise = Noise(position=sigma, rotation=sigma, leg=sigma)
    n_id = 50
    td = TG.observe(T[:n_id], tg, P, sigma_p=sigma, sigma_r=sigma, missing=0.2, rng=rng)
    data = Dataset(q=cfg.q[:n_id], legs=cfg.legs[:n_id], targets=td)
    cal = calibrate(ROBOT, data, model="full", noise=noise, reject_outliers=False)
    held = TG.TargetData(tg, np.stack([(T[n_id:] @ P[k])[:, :3, 3] for k in range(len(tg))], 1),
                         np.stack([(T[n_id:] @ P[k])[:, :3, :3] for k in range(len(tg))], 1))
    hd = Dataset(q=cfg.q[n_id:], legs=cfg.legs[n_id:], targets=held)

    def held_out_rms(geom):
        from iwr_calib.calibrate.validate import target_errors

        e = np.concatenate([v["position"] for v in target_errors(geom, hd)["targets"].values()])
        return float(np.sqrt(np.mean(e**2)))

    rms = held_out_rms(cal.geometry)
    # noise limit: the linearised covariance of the fit propagated to the held-out targets
    em = error_model_of(cal)
    idx = cal.identifiability.identifiable
    J = Objective(data, "forward", noise).jacobian(em, cal.theta)[:, idx]
    Jh = Objective(hd, "forward", noise).jacobian(em, cal.theta)[:, idx]
    C = np.linalg.inv(J.T @ J)
    var = np.einsum("ij,jk,ik->i", Jh, C, Jh) * sigma**2        # per held-out residual
    pos_rows = np.concatenate([np.r_[j:j + 3] for j in np.cumsum([0] + [t.dim for t in tg])[:-1]])
    per_pose = sum(t.dim for t in tg)
    mask = np.zeros(per_pose, bool)
    mask[pos_rows] = True
    limit = np.sqrt(np.sum(var[np.tile(mask, hd.n)]) / (hd.n * len(tg)))
    assert rms < 1.2 * limit, (rms, limit)
    # the same optimum as a fit started at the truth (nominal = the true robot and placements)
    fitter = Fitter(ModelProblem(Objective(data, "forward", noise), em), idx)
    from iwr_calib.calibrate.errormodels import tangent_between
    start = np.zeros(em.n)
    g_true = TG.with_targets(truth, tg).copy(targets=P)
    d = tangent_between(em.nominal, g_true)     # full model: the tangent is the parameter vector
    start[:] = d
    theta_t, _ = fitter.lm(start)
    assert abs(held_out_rms(em.geometry(theta_t)) - rms) < 0.02 * rms


def test_report_and_validate_show_every_target(three_reflectors):
    """validate --json and the HTML report give per-target errors equal to an independent computation."""
    import json
    import re

    tmp, true_valid, sigma = three_reflectors
    cal = tmp / "cal_rep.json"
    rc, _, err = run("calibrate", tmp / "ident.csv", "--out", cal, "--quiet", "--force")
    assert rc == 0, err
    rc, out, err = run("validate", tmp / "valid.csv", "--calibration", cal, "--json")
    assert rc == 0, err
    per = json.loads(out)["after"]["targets"]
    rc, _, err = run("predict", tmp / "valid.csv", "--calibration", cal, "--out", tmp / "pred_rep.csv", "--force")
    rows = list(csv.DictReader(open(tmp / "pred_rep.csv")))
    for k in range(3):
        p = np.array([[float(r[f"{a}{k + 1}"]) for a in "xyz"] for r in rows])
        # valid.csv holds the true positions: the validation error is the prediction error
        rms = np.sqrt(np.mean(np.sum((p - true_valid[:, k]) ** 2, 1)))
        assert per[f"target{k + 1}"]["pos_rms_m"] == pytest.approx(rms, rel=1e-9)
    rc, _, err = run("report", cal, "--data", tmp / "valid.csv", "--out", tmp / "rep", "--force")
    assert rc == 0, err
    html = re.sub("<[^>]+>", " ", (tmp / "rep" / "report.html").read_text())
    table = html[html.index("Errors per measured target"):]
    for k in (2, 3):
        assert f"target{k}" in table[:600]
        assert f"{per[f'target{k}']['pos_rms_m'] * 1e3:.4f}" in table[:600]
