"""Measurement planning (issue 17): design updates, plans vs random sets, predictions, files."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from iwr_calib.calibrate.identify import calibrate
from iwr_calib.cli.app import main
from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
from iwr_calib.iwr.simulation import add_noise, true_errors
from iwr_calib.model import kinematics as K
from iwr_calib.model.robot import load_robot
from iwr_calib.plan import design as D
from iwr_calib.plan.campaign import plan_poses
from iwr_calib.plan.problem import hexapod_condition, parse_region


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


# ----------------------------------------------------------------------------- design (linear algebra)
@pytest.mark.parametrize("criterion", ["d", "a", "e"])
@pytest.mark.parametrize("sign", [+1, -1])
def test_rank_k_changes_equal_recomputed_criteria(criterion, sign):
    rng = np.random.default_rng(3)
    F = rng.normal(size=(9, 3, 5))
    M = D.information(F) + 0.1 * np.eye(5)
    W = np.diag(rng.uniform(0.5, 2, 5)) if criterion == "a" else None
    got = D.changes(M, F, sign, criterion, W)
    base = D.criterion_value(M, criterion, W)
    want = [D.criterion_value(M + sign * F[i].T @ F[i], criterion, W) - base for i in range(len(F))]
    assert np.allclose(got, want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("criterion", ["d", "a", "e"])
def test_exchange_matches_exhaustive_search(criterion):
    """14 candidates, choose 5 (2002 sets): the plan is the best set or within 1 % of it, and
    never worse than the greedy start."""
    rng = np.random.default_rng(11)
    F = rng.normal(size=(14, 2, 4)) * rng.uniform(0.2, 2.0, size=(14, 1, 1))
    design = D.plan_design(F, 5, criterion=criterion, ridge=0.0)
    values = sorted(D.criterion_value(D.information(F[list(c)]), criterion) for c in itertools.combinations(range(14), 5))
    best = values[-1]
    assert design.value >= design.greedy_value - 1e-12
    assert design.value >= best - 0.01 * abs(best)
    assert design.value > np.percentile(values, 99)
    assert len(set(design.chosen.tolist())) == 5


def test_design_keeps_fixed_information():
    rng = np.random.default_rng(5)
    F = rng.normal(size=(30, 2, 4))
    fixed = 50.0 * np.outer([1, 0, 0, 0], [1, 0, 0, 0])      # parameter 1 already well measured
    a = D.plan_design(F, 4, criterion="d", fixed_information=fixed)
    M = fixed + D.information(F[a.chosen])
    assert np.isclose(a.value, D.criterion_value(M, "d"), rtol=1e-6)


# ----------------------------------------------------------------------------- the IWR
def _achieved(pb, em, rng, idx, robot) -> float:
    """Held-out RMS position error after calibrating a random true robot on candidates ``idx``."""
    gt = em.geometry(true_errors(em, "random", rng))
    c, h = pb.candidates, pb.heldout
    T = K.tool_poses(gt, c.q[idx], c.legs[idx], c.T_M_T[idx]).T_M_T
    data = Dataset(q=c.q[idx], legs=c.legs[idx], T_M_T=add_noise(T, LASER_TRACKER, rng))
    cal = calibrate(robot, data, reject_outliers=False)
    t_true = K.tool_poses(gt, h.q, h.legs, h.T_M_T).T_M_T[:, :3, 3]
    t_cal = K.tool_poses(cal.geometry, h.q, h.legs, h.T_M_T).T_M_T[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((t_true - t_cal) ** 2, axis=1))))


def test_planned_poses_beat_random_sets_and_predictions_hold(robot):
    """Calibrating simulated robots (random errors, laser-tracker noise) on the planned poses vs
    on random sets of the same size from the same candidates; 2 seeds x (plan + 3 random sets).

    Seen when written: median achieved ratio plan/random 0.71 (N = 15) and 0.79 (N = 30);
    achieved/predicted rms 0.94 pooled over the 16 calibrations (median of the ratios 0.95)."""
    achieved, predicted, ratios = [], [], {}
    for n in (15, 30):
        plan_err, rand_err = [], []
        for seed in (0, 1):
            res = plan_poses(robot, n, candidates=1000, heldout=200, seed=seed, curve_points=0, n_random=10)
            pb = res.problem
            assert res.predicted_rms_m < 0.8 * res.random_median_m
            rng = np.random.default_rng(1000 + seed)
            a = _achieved(pb, pb.model, rng, res.chosen, robot)
            plan_err.append(a)
            achieved.append(a)
            predicted.append(res.predicted_rms_m)
            for _ in range(3):
                idx = rng.choice(pb.candidates.n, n, replace=False)
                a = _achieved(pb, pb.model, rng, idx, robot)
                rand_err.append(a)
                achieved.append(a)
                predicted.append(pb.predicted_rms(idx))
        ratios[n] = np.median(plan_err) / np.median(rand_err)
    assert ratios[15] < 0.8, ratios
    assert ratios[30] < 0.9, ratios
    achieved, predicted = np.array(achieved), np.array(predicted)
    pooled = np.sqrt(np.mean(achieved ** 2) / np.mean(predicted ** 2))
    assert 0.7 < pooled < 1.3, pooled
    assert 0.7 < np.median(achieved / predicted) < 1.3


def test_planned_configurations_are_commandable_and_reproducible(robot):
    res = plan_poses(robot, 12, candidates=400, heldout=50, seed=7, curve_points=3, n_random=4, max_condition=10.0)
    r = res.readings()
    names = [f"q{k}" for k in range(1, 5)] + [f"l{i}" for i in range(1, 7)]
    lo = np.array([robot.ranges[k][0] for k in names])
    hi = np.array([robot.ranges[k][1] for k in names])
    assert r.shape == (12, 10) and np.all((r >= lo) & (r <= hi))
    fk = K.tool_poses(robot.geometry, r[:, :4], r[:, 4:], raise_on_failure=False)   # from the home pose
    assert np.all(fk.converged)
    assert np.allclose(fk.T_M_T, res.configurations.T_M_T, atol=1e-9)
    assert np.all(hexapod_condition(robot.geometry, r[:, :4], fk.T_M_T) <= 10.0)
    again = plan_poses(robot, 12, candidates=400, heldout=50, seed=7, curve_points=3, n_random=4, max_condition=10.0)
    assert np.array_equal(again.readings(), r) and again.curve == res.curve
    other = plan_poses(robot, 12, candidates=400, heldout=50, seed=8, curve_points=0, n_random=4)
    assert not np.allclose(other.readings(), r)
    sizes = [c["n_poses"] for c in res.curve]
    assert sizes == sorted(sizes) and 12 in sizes and sizes[0] == 9   # 54 parameters / 6 per pose
    plan_curve = [c["plan_rms_m"] for c in res.curve]
    assert all(a > b for a, b in zip(plan_curve, plan_curve[1:]))   # more poses, better


def test_fixed_region_and_position_only(robot):
    region = parse_region("q1=0.1,q3=0,q2=-0.25:-0.05", robot.ranges)
    assert region == {"q1": (0.1, 0.1), "q3": (0.0, 0.0), "q2": (-0.25, -0.05)}
    base = plan_poses(robot, 20, candidates=300, heldout=50, seed=1, curve_points=0, n_random=4)
    keep = base.configurations
    res = plan_poses(robot, 25, candidates=300, heldout=50, seed=2, region=region, fixed=keep, curve_points=0,
                     n_random=4, objective="forward", position_only=True)
    r = res.readings()
    assert res.n_fixed == 20 and np.array_equal(r[:20], keep.readings())
    new = r[20:]
    assert np.all(new[:, 0] == 0.1) and np.all(new[:, 2] == 0.0) and np.all((new[:, 1] >= -0.25) & (new[:, 1] <= -0.05))
    # a plan that reuses the 20 kept poses predicts better than those 20 alone with 25 random others
    assert res.predicted_rms_m < res.random_median_m
    assert res.problem.per_pose == 3 and res.problem.objective == "forward"
    with pytest.raises(UserError, match="q9"):
        parse_region("q9=1", robot.ranges)
    with pytest.raises(UserError, match="range of q1"):
        parse_region("q1=5", robot.ranges)
    with pytest.raises(UserError, match="l1"):
        parse_region("l1=0.4", robot.ranges)
    with pytest.raises(DataError, match="too few"):
        plan_poses(robot, 5, candidates=100, heldout=20, curve_points=0)


def test_plan_command_writes_files_and_refuses_mistakes(tmp_path, capsys):
    out = tmp_path / "plan.csv"
    args = ["plan", "--poses", "12", "--out", str(out), "--candidates", "300", "--curve-points", "2", "--seed", "4"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "predicted held-out position error" in text and "ratio" in text
    header = out.read_text().splitlines()[0]
    assert header == "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6" and len(out.read_text().splitlines()) == 13
    d = json.loads((tmp_path / "plan.json").read_text())
    assert d["n_poses"] == 12 and d["criterion"] == "d" and d["predicted_rms_m"] < d["random_rms_m"]["median"]
    assert (tmp_path / "plan_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "plan_curve.csv").read_text().startswith("n_poses,n_new,plan_rms_m,random_median_rms_m")
    # the plan read back as --fixed: kept in front of 10 new poses
    out2 = tmp_path / "more.csv"
    assert main(["plan", "--poses", "10", "--out", str(out2), "--candidates", "300", "--curve-points", "0",
                 "--fixed", str(out), "--exclude", "q4", "--view"]) == 0
    capsys.readouterr()
    page = (tmp_path / "more_view.html").read_text()
    assert page.startswith("<") and "planned: 22 tool poses to measure (12 kept)" in page
    lines = out2.read_text().splitlines()
    assert lines[1:13] == out.read_text().splitlines()[1:] and len(lines) == 23
    assert all(float(row.split(",")[3]) == 0.0 for row in lines[13:])
    yml = tmp_path / "targets.yaml"
    yml.write_text("targets:\n  - {name: target1, kind: point, xyz: [0.1, 0, 0.05]}\n"
                   "  - {name: target2, kind: frame, xyz: [-0.05, 0.09, 0.05]}\n")
    assert main(["plan", "--poses", "8", "--out", str(tmp_path / "t.csv"), "--candidates", "150", "--curve-points", "0",
                 "--targets", str(yml)]) == 0
    capsys.readouterr()
    d = json.loads((tmp_path / "t.json").read_text())
    assert d["objective"] == "forward" and [t["kind"] for t in d["settings"]["targets"]] == ["point", "frame"]
    for bad, words in ((args, "already exists"), (args[:-4] + ["--exclude", "q1=x", "--force"], "--exclude"),
                       (["plan", "--poses", "3", "--out", str(tmp_path / "p.csv")], "too few")):
        assert main(bad) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("iwr-calib: error:") and words in err[0], err


def test_plan_for_declared_targets(robot):
    """Three reflectors with unknown placements (targets API): the plan uses their Jacobians; a
    calibration with the targets (forward objective) on the plan and on a random set is as
    accurate, at the held-out reflector positions, as predicted (pooled, within 30 %)."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.measure import targets as TG

    def point(i, xyz):
        T = np.eye(4)
        T[:3, 3] = xyz
        return TG.Target(f"target{i}", i, "point", T)

    tg = (point(1, [0.1, 0.0, 0.05]), point(2, [-0.05, 0.09, 0.05]), point(3, [-0.05, -0.09, 0.05]))
    res = plan_poses(robot, 15, candidates=500, heldout=100, seed=0, curve_points=0, n_random=10, targets=tg)
    pb = res.problem
    assert pb.objective == "forward" and pb.per_pose == 9
    assert sum(p.element.startswith("target") for p in pb.model.parameters) == 9
    assert res.predicted_rms_m < 0.8 * res.random_median_m
    with pytest.raises(UserError, match="position-only"):
        plan_poses(robot, 15, candidates=50, heldout=10, targets=tg, position_only=True)
    em = EM.make_error_model("full", robot.geometry, robot.config)
    rng = np.random.default_rng(50)
    c, h = pb.candidates, pb.heldout
    achieved, predicted = [], []
    for idx in (res.chosen, rng.choice(c.n, 15, replace=False)):
        gt = em.geometry(true_errors(em, "random", rng))
        P = np.array([t.placement for t in tg])
        P[:, :3, 3] += rng.normal(0, 1e-3, (3, 3))                 # the true reflector positions
        T = K.tool_poses(gt, c.q[idx], c.legs[idx], c.T_M_T[idx]).T_M_T
        data = Dataset(q=c.q[idx], legs=c.legs[idx], targets=TG.observe(T, tg, P, sigma_p=LASER_TRACKER.position,
                                                                           rng=rng))
        cal = calibrate(robot, data, reject_outliers=False)
        t_true = K.tool_poses(gt, h.q, h.legs, h.T_M_T).T_M_T
        t_cal = K.tool_poses(cal.geometry, h.q, h.legs, h.T_M_T).T_M_T
        p_true = np.einsum("nij,kj->nki", t_true[:, :3], np.c_[P[:, :3, 3], np.ones(3)])
        p_cal = np.einsum("nij,kj->nki", t_cal[:, :3], np.c_[cal.geometry.targets[:, :3, 3], np.ones(3)])
        achieved.append(np.mean(np.sum((p_true - p_cal) ** 2, axis=-1)))
        predicted.append(pb.predicted_rms(idx) ** 2)
    ratio = np.sqrt(np.sum(achieved) / np.sum(predicted))
    assert 0.7 < ratio < 1.3, ratio


def test_prediction_with_leg_reading_noise(robot):
    """Leg readings with noise (1e-5 m, three times the pose noise): the sandwich covariance of the
    inverse fit predicts the achieved held-out error (plan + 3 random sets, pooled, within 30 %),
    and more than without leg noise."""
    res = plan_poses(robot, 30, candidates=600, heldout=150, seed=3, curve_points=0, n_random=5, leg_noise=1e-5)
    quiet = plan_poses(robot, 30, candidates=600, heldout=150, seed=3, curve_points=0, n_random=5)
    pb = res.problem
    assert res.predicted_rms_m > 1.5 * quiet.predicted_rms_m
    em, rng = pb.model, np.random.default_rng(9)
    c, h = pb.candidates, pb.heldout
    achieved, predicted = [], []
    for idx in [res.chosen] + [rng.choice(c.n, 30, replace=False) for _ in range(3)]:
        gt = em.geometry(true_errors(em, "random", rng))
        T = K.tool_poses(gt, c.q[idx], c.legs[idx], c.T_M_T[idx]).T_M_T
        legs = K.leg_lengths(gt, c.q[idx], T) + rng.normal(0, 1e-5, (30, 6))
        cal = calibrate(robot, Dataset(q=c.q[idx], legs=legs, T_M_T=add_noise(T, LASER_TRACKER, rng)),
                        reject_outliers=False)
        p_true = K.tool_poses(gt, h.q, h.legs, h.T_M_T).T_M_T[:, :3, 3]
        p_cal = K.tool_poses(cal.geometry, h.q, h.legs, h.T_M_T).T_M_T[:, :3, 3]
        achieved.append(np.mean(np.sum((p_true - p_cal) ** 2, axis=1)))
        predicted.append(pb.predicted_rms(idx) ** 2)
    ratio = np.sqrt(np.sum(achieved) / np.sum(predicted))
    assert 0.7 < ratio < 1.3, ratio


# ----------------------------------------------------------------------------- mutation-testing kills (docs/mutation-testing.md, run 3)
def test_covariance_with_a_prior_in_closed_form():
    """One parameter, 1-row blocks f_i, prior information P: white residuals give 1 / (sum f^2 + P);
    residual variances c_i give the sandwich (sum f^2 c + P) / (sum f^2 + P)^2 (by hand)."""
    from iwr_calib.plan.engine import DesignProblem

    f = np.array([1.0, 2.0, 3.0])
    c = np.array([0.5, 2.0, 1.5])
    P = 4.0
    G = np.array([[[1.0], [2.0], [2.0]]])                         # one held-out point, |G| = 3
    common = dict(identifiability=None, idx=np.arange(1), scale=np.ones(1), F=f.reshape(3, 1, 1),
                  Ff=np.zeros((0, 1, 1)), G=G, prior=np.array([[P]]))
    white = DesignProblem(C=None, Cf=None, **common)
    assert white.covariance(np.array([0, 2]))[0, 0] == pytest.approx(1 / (1 + 9 + P), rel=1e-12)
    assert white.predicted_rms(np.array([0, 2])) == pytest.approx(3 / np.sqrt(14.0), rel=1e-12)
    assert white.fixed_information()[0, 0] == pytest.approx(P, rel=1e-12)
    assert white.prediction_weight()[0, 0] == pytest.approx(9.0, rel=1e-12)    # sum G^2 / 1 point
    sand = DesignProblem(C=c.reshape(3, 1, 1), Cf=np.zeros((0, 1, 1)), **common)
    expect = (1 * 0.5 + 4 * 2.0 + 9 * 1.5 + P) / (1 + 4 + 9 + P) ** 2
    assert sand.covariance(np.arange(3))[0, 0] == pytest.approx(expect, rel=1e-12)


def test_exactly_the_minimum_number_of_poses_is_planned(robot):
    """Full model: 54 identifiable parameters, 6 residuals per pose -> 54 / 6 = 9 poses at least."""
    res = plan_poses(robot, 9, candidates=100, heldout=20, curve_points=0, n_random=2)
    assert len(res.readings()) == 9 and np.isfinite(res.predicted_rms_m)
    with pytest.raises(DataError, match="plan at least 9"):
        plan_poses(robot, 8, candidates=100, heldout=20, curve_points=0)


def test_column_scales_are_rms_column_norms_per_pose():
    """scaled_blocks: column norm / sqrt(n) by hand; 1 for a zero column."""
    from iwr_calib.plan.engine import scaled_blocks

    F = np.zeros((2, 2, 3))
    F[0, :, 0], F[1, :, 0] = [3.0, 0.0], [0.0, 4.0]                 # column norm 5
    F[1, 1, 1] = 2.0                                                # column norm 2
    np.testing.assert_allclose(scaled_blocks(F, 4), [5 / 2, 2 / 2, 1.0], rtol=1e-12)
