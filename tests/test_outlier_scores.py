"""Outlier scores against a leave-one-out refit (identify._outlier_scores).

For a left-out pose i the score is its prediction error from the fit WITHOUT it, standardized by
its predicted covariance I + J_i (J_-i^T J_-i)^-1 J_i^T.  Here that refit is done explicitly
(a separate least-squares fit on the other poses, scipy), and the leverage computed with plain
numpy; the code's scores must agree, both for the pose counted as left out at the refit and,
through the block-deletion identity, for the pose kept in the full fit.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate.errormodels import drop_preference

from iwr_calib.calibrate.problem import ModelProblem
import pytest
from scipy.optimize import least_squares

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate import identify as I
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.objectives import Dataset, Noise, Objective
from iwr_calib.iwr import simulation as S
from iwr_calib.model.robot import load_robot

NOISE = Noise(leg=3e-6, position=3e-6, rotation=3e-6)
BAD = 4          # the pose with a planted gross error


@pytest.fixture(scope="module")
def setup():
    robot = load_robot("thesis_dh")
    ex = S.simulate(robot, model="dh36", errors="thesis", n_identification=12, n_validation=1, noise=NOISE, seed=5)
    d = ex.identification
    legs = d.legs.copy()
    legs[BAD, 2] += 60e-6     # 20 sigma on one leg
    data = Dataset(q=d.q, legs=legs, T_M_T=d.T_M_T)
    em = EM.make_error_model("dh36", robot.geometry, robot.config)
    obj = Objective(data, "inverse", NOISE)
    idx = analyse(obj.jacobian(em, em.zero()), em.parameters, order=drop_preference).identifiable
    return em, obj, idx


def _fit(obj, em, idx, keep):
    """Least squares on the poses of ``keep`` with scipy directly (finite-difference free: analytic
    Jacobian columns ``idx``)."""
    sub = Objective(obj.data.subset(np.nonzero(keep)[0]), obj.kind, obj.noise)

    def full(x):
        th = em.zero()
        th[idx] = x
        return th

    res = least_squares(lambda x: sub.residuals(em.geometry(full(x))), np.zeros(len(idx)),
                        jac=lambda x: sub.jacobian(em, full(x))[:, idx], method="lm", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    return full(res.x)


def _inv_sqrt(M):
    w, U = np.linalg.eigh(M)
    return U @ np.diag(1 / np.sqrt(w)) @ U.T


def _loo_standardized(obj, em, idx, i):
    """Prediction error of pose i from the fit without it, standardized by its covariance."""
    n, k = obj.data.n, obj.per_pose
    keep = np.ones(n, dtype=bool)
    keep[i] = False
    th = _fit(obj, em, idx, keep)
    r = obj.residuals(em.geometry(th)).reshape(n, k)
    J = obj.jacobian(em, th)[:, idx].reshape(n, k, -1)
    Jk = J[keep].reshape(-1, len(idx))
    C = np.linalg.inv(Jk.T @ Jk)
    V = np.eye(k) + J[i] @ C @ J[i].T
    return th, keep, _inv_sqrt(V) @ r[i]


@pytest.mark.parametrize("i", [BAD, 0, 9])
def test_left_out_score_is_the_leave_one_out_prediction_error(setup, i):
    em, obj, idx = setup
    th, keep, t = _loo_standardized(obj, em, idx, i)
    z, r, sigma = I._outlier_scores(ModelProblem(obj, em), idx, th, keep)
    assert z[i] * sigma == pytest.approx(np.max(np.abs(t)), rel=1e-6)
    assert sigma >= I._OUTLIER_SIGMA_FLOOR
    if i == BAD:
        # ~20 stated sigmas of error on one leg, seen through the leverage
        assert 10 < np.max(np.abs(t)) < 30 and z[i] > 6


def test_kept_score_equals_the_left_out_one(setup):
    """Block deletion: the kept pose's (I - H_ii)^(-1/2) r_i at the full fit equals its
    leave-one-out standardized prediction error (up to the model's nonlinearity)."""
    em, obj, idx = setup
    n = obj.data.n
    th_all = _fit(obj, em, idx, np.ones(n, dtype=bool))
    z, r, sigma = I._outlier_scores(ModelProblem(obj, em), idx, th_all, np.ones(n, dtype=bool))
    # plain-numpy kept-pose standardization at the full fit, and the robust scale of all poses
    k = obj.per_pose
    J = obj.jacobian(em, th_all)[:, idx]
    Hfull = J @ np.linalg.inv(J.T @ J) @ J.T
    rr = r.reshape(n, k)
    t_all = np.array([_inv_sqrt(np.eye(k) - Hfull[j * k:(j + 1) * k, j * k:(j + 1) * k]) @ rr[j] for j in range(n)])
    mad = np.median(np.abs(t_all.ravel() - np.median(t_all.ravel())))
    assert sigma == pytest.approx(max(1.4826 * mad, I._OUTLIER_SIGMA_FLOOR), rel=1e-6)
    np.testing.assert_allclose(z * sigma, np.max(np.abs(t_all), axis=1), rtol=1e-6)
    for i in (BAD, 0):
        _, _, t = _loo_standardized(obj, em, idx, i)
        assert np.max(np.abs(t_all[i])) == pytest.approx(np.max(np.abs(t)), rel=1e-3)
    assert int(np.argmax(z)) == BAD


def test_calibrate_rejects_exactly_the_planted_pose(setup):
    from iwr_calib.model.robot import load_robot

    em, obj, idx = setup
    cal = I.calibrate(load_robot("thesis_dh"), obj.data, model="dh36", noise=NOISE, register=False)
    assert [o["row"] for o in cal.outliers] == [BAD + 1]
    o = cal.outliers[0]
    assert o["rejected"] and o["score"] > 6
    # its reported residual is the leave-one-out prediction error in metres, leg 3 the largest
    th, keep, _ = _loo_standardized(obj, em, idx, BAD)
    pred = (obj.residuals(em.geometry(th)).reshape(obj.data.n, 6)[BAD]) * NOISE.leg
    np.testing.assert_allclose(o["residuals"], pred, rtol=1e-4, atol=1e-9)
    assert int(np.argmax(np.abs(o["residuals"]))) == 2
    assert cal.fit["n_used"] == obj.data.n - 1


def test_calibration_statistics_by_hand(setup):
    """chi2, dof, reduced chi2, rms and standard deviations of the result, recomputed from the
    residuals and Jacobian at the returned theta on the poses used."""
    em, obj, idx = setup
    cal = I.calibrate(load_robot("thesis_dh"), obj.data, model="dh36", noise=NOISE, register=False)
    keep = np.ones(obj.data.n, dtype=bool)
    keep[BAD] = False
    used = Objective(obj.data.subset(np.nonzero(keep)[0]), "inverse", NOISE)
    r = used.residuals(em.geometry(cal.theta))
    J = used.jacobian(em, cal.theta)[:, cal.identifiability.identifiable]
    dof = used.m - len(cal.identifiability.identifiable)
    f = cal.fit
    assert f["n_poses"] == 12 and f["n_used"] == 11 and f["n_residuals"] == 66 and f["dof"] == dof == 66 - 36
    assert f["chi2"] == pytest.approx(float(r @ r), rel=1e-9)
    assert f["reduced_chi2"] == pytest.approx(float(r @ r) / dof, rel=1e-9)
    assert f["rms_weighted"] == pytest.approx(float(np.sqrt(np.mean(r**2))), rel=1e-9)
    assert f["legs_rms_m"] == pytest.approx(float(np.sqrt(np.mean((r * NOISE.leg) ** 2))), rel=1e-9)
    assert f["legs_max_m"] == pytest.approx(float(np.max(np.abs(r * NOISE.leg))), rel=1e-9)
    std = np.sqrt(np.diag(np.linalg.inv(J.T @ J)) * (r @ r) / dof)
    np.testing.assert_allclose(cal.std[cal.identifiability.identifiable], std, rtol=1e-6)
    assert 0.3 < f["reduced_chi2"] < 3.0     # clean poses at the stated noise
    assert f["outlier_test"]["threshold"] == 6.0 and f["outlier_test"]["rejecting"] is True
    kept = I.calibrate(load_robot("thesis_dh"), obj.data, model="dh36", noise=NOISE, register=False,
                       reject_outliers=False)
    assert kept.fit["n_used"] == 12 and [o["row"] for o in kept.outliers] == [BAD + 1]
    assert kept.outliers[0]["rejected"] is False


def test_too_few_poses_says_how_many(setup):
    """dh36 on the inverse objective: 36 identifiable parameters, 6 residuals per pose: 6 poses
    cannot determine them, the message asks for 36 // 6 + 1 = 7."""
    from iwr_calib.errors import DataError

    em, obj, idx = setup
    assert len(idx) == 36
    with pytest.raises(DataError, match=r"6 pose\(s\) are too few .* 36 identifiable parameters and each measured full 6-DOF pose .* need at least 7 poses"):
        I.calibrate(load_robot("thesis_dh"), obj.data.subset(np.arange(6)), model="dh36", noise=NOISE, register=False)


def test_forward_objective_statistics_by_hand(setup):
    """Forward objective on full poses: position rms over the per-pose position error norms (m),
    rotation rms over the rotation error norms (rad), from the weighted residuals at the result."""
    em, obj, idx = setup
    clean = obj.data.subset(np.array([j for j in range(obj.data.n) if j != BAD]))
    cal = I.calibrate(load_robot("thesis_dh"), clean, model="dh36", objective="forward", noise=NOISE,
                      register=False, reject_outliers=False)
    fwd = Objective(clean, "forward", NOISE)
    r = fwd.residuals(em.geometry(cal.theta)).reshape(clean.n, 6)
    pos = np.linalg.norm(r[:, :3] * NOISE.position, axis=1)
    rot = np.linalg.norm(r[:, 3:] * NOISE.rotation, axis=1)
    assert cal.objective == "forward"
    assert cal.fit["pos_rms_m"] == pytest.approx(float(np.sqrt(np.mean(pos**2))), rel=1e-6)
    assert cal.fit["rot_rms_rad"] == pytest.approx(float(np.sqrt(np.mean(rot**2))), rel=1e-6)
    assert 1e-7 < cal.fit["pos_rms_m"] < 1e-4


def test_analyse_data_picks_the_objective(setup):
    """Full poses: inverse objective; positions only: forward (inverse cannot use them)."""
    em, obj, idx = setup
    robot = load_robot("thesis_dh")
    d = obj.data
    ident, kind, unclosed = I.analyse_data(robot, d, model="dh36", noise=NOISE, register=False)
    assert kind == "inverse" and unclosed == [] and ident.rank == 36
    pos = Dataset(q=d.q, legs=d.legs, position=d.position)
    ident, kind, _ = I.analyse_data(robot, pos, model="dh36", noise=NOISE, register=False)
    assert kind == "forward" and ident.rank <= 36
