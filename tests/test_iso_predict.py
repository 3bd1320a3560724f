"""ISO 9283 figures predicted before any measurement (iwr_calib.metrology.iso_prediction, the plan job's
prediction, the families' joint covariance of predictions).

Checked against closed forms (chi distribution, half-normal, scipy's chi-square and normal quantiles),
large seeded Monte Carlo draws, and simulated measurement campaigns of a calibrated UR5: true robots
drawn from the calibration's parameter covariance (plain forward kinematics of perturbed parameters,
no Jacobian), 30 cycles with the stated repeatability, the figures computed by the analysis code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from iso_cases import iwr_calibrated, true_tip_positions, ur5_calibrated
from iwr_calib.calibrate.uncertainty import joint_position_covariance, pose_covariances
from iwr_calib.metrology import iso9283 as ISO
from iwr_calib.metrology import iso_prediction as P
from iwr_calib.jobs.iso_plan import plan_prediction


# ----------------------------------------------------------------------------- closed forms
def test_chi3_moments_against_a_monte_carlo():
    assert P.chi3_mean(1.0) == pytest.approx(1.5957691216057308, rel=1e-15)      # 2 sqrt(2/pi)
    assert P.chi3_std(1.0) == pytest.approx(0.6734396116428514, rel=1e-15)       # sqrt(3 - 8/pi)
    rng = np.random.default_rng(1)
    sigma, N = 1.7e-5, 2_000_000
    r = np.linalg.norm(rng.normal(0.0, sigma, (N, 3)), axis=1)
    assert P.chi3_mean(sigma) == pytest.approx(r.mean(), abs=4 * r.std() / math.sqrt(N))
    assert P.chi3_std(sigma) == pytest.approx(r.std(), rel=2e-3)
    # about the sample mean of n cycles: sigma sqrt(1 - 1/n) times the chi variable
    n, campaigns = 30, 20_000
    p = rng.normal(0.0, sigma, (campaigns, n, 3))
    ell = np.linalg.norm(p - p.mean(axis=1, keepdims=True), axis=2)
    shrink = math.sqrt(1 - 1 / n)
    assert shrink * P.chi3_mean(sigma) == pytest.approx(ell.mean(), rel=2e-3)
    assert shrink * P.chi3_std(sigma) == pytest.approx(ell.std(), rel=5e-3)
    assert P.chi3_rp_factor(n) * sigma == pytest.approx(ell.mean() + 3 * ell.std(), rel=3e-3)
    assert P.chi3_rp_factor(30) == pytest.approx(3.5553, abs=1e-4)


def test_expected_norm_closed_forms_and_monte_carlo():
    s = 2e-5
    assert P.expected_norm(s ** 2 * np.eye(3)) == pytest.approx(s * 2 * math.sqrt(2 / math.pi), rel=1e-10)
    assert P.expected_norm(np.diag([s ** 2, 0, 0])) == pytest.approx(s * math.sqrt(2 / math.pi), rel=1e-10)
    assert P.expected_norm(np.diag([s ** 2, s ** 2, 0])) == pytest.approx(s * math.sqrt(math.pi / 2), rel=1e-10)
    assert P.expected_norm(np.zeros((3, 3))) == 0.0
    rng = np.random.default_rng(7)
    A = rng.normal(0, 1e-5, (3, 3))
    C = A @ A.T
    norms = np.linalg.norm(rng.multivariate_normal(np.zeros(3), C, 400_000), axis=1)
    assert P.expected_norm(C) == pytest.approx(norms.mean(), abs=4 * norms.std() / math.sqrt(len(norms)))


def test_norm_quantile_closed_forms_and_an_independent_monte_carlo():
    s = 3e-5
    assert P.Z95 == pytest.approx(stats.norm.ppf(0.975), rel=1e-14)
    assert P.norm_quantile(s ** 2 * np.eye(3)) == pytest.approx(math.sqrt(stats.chi2.ppf(0.95, 3)) * s, rel=3e-3)
    assert P.norm_quantile(np.diag([s ** 2, 0, 0])) == pytest.approx(P.Z95 * s, rel=3e-3)
    assert P.norm_quantile(np.diag([s ** 2, s ** 2, 0])) == pytest.approx(math.sqrt(stats.chi2.ppf(0.95, 2)) * s,
                                                                          rel=3e-3)
    rng = np.random.default_rng(9)
    A = rng.normal(0, 1e-5, (3, 3))
    C = A @ A.T + np.diag([1e-12, 0, 0])
    other = np.quantile(np.linalg.norm(rng.multivariate_normal(np.zeros(3), C, 1_000_000), axis=1), 0.95)
    assert P.norm_quantile(C) == pytest.approx(other, rel=4e-3)
    assert P.norm_quantile(C) == P.norm_quantile(C)              # seeded: the same number every time
    assert P.norm_quantile(np.zeros((3, 3))) == 0.0


def test_joint_position_covariance_equals_its_blocks():
    rng = np.random.default_rng(2)
    N, n = 4, 7
    T = np.stack([np.eye(4)] * N)
    for i in range(N):
        T[i, :3, :3] = stats.special_ortho_group.rvs(3, random_state=10 + i)
    G = rng.normal(size=(N, 6, n))
    A = rng.normal(size=(n, n))
    C = A @ A.T
    S = joint_position_covariance(T, G, C)
    for i in range(N):
        for j in range(N):
            Ai, Aj = T[i, :3, :3] @ G[i, :3], T[j, :3, :3] @ G[j, :3]
            np.testing.assert_allclose(S[i, :, j, :], Ai @ C @ Aj.T, rtol=1e-12)
    np.testing.assert_allclose(np.stack([S[i, :, i, :] for i in range(N)]), pose_covariances(T, G, C)[0], rtol=1e-12)


def test_predicted_figures_against_a_monte_carlo_of_campaigns():
    """Campaigns of a robot whose errors e (fixed per campaign) are jointly Gaussian with strongly correlated
    positions, and repeatability sigma per cycle: the averages of the measured figures over campaigns are the
    predicted ones; the distance needs the cross-covariance (without it the prediction is far off)."""
    rng = np.random.default_rng(8)
    n, sigma, campaigns = 30, 8e-6, 4000
    cmd = {1: np.zeros(3), 2: np.array([-0.2, -0.2, -0.2]), 4: np.array([0.2, 0.2, 0.2])}
    B = rng.normal(0, 1.5e-5, (9, 4))                      # 4 error sources shared by the 3 positions
    S = (B @ B.T + np.diag(rng.uniform(1e-12, 4e-11, 9))).reshape(3, 3, 3, 3)
    pred = P.predict_figures(cmd, S, sigma, n_cycles=n)
    e = rng.multivariate_normal(np.zeros(9), S.reshape(9, 9), campaigns).reshape(campaigns, 3, 3)
    ap = {k: [] for k in cmd}
    rp = {k: [] for k in cmd}
    ad, rd = [], []
    for m in range(campaigns):
        att = {k: (np.arange(n), cmd[k] + e[m, i] + rng.normal(0, sigma, (n, 3)), None) for i, k in enumerate(cmd)}
        f = ISO.iso9283({k: (c, None) for k, c in cmd.items()}, att)
        for k in cmd:
            ap[k].append(f["positions"][str(k)]["AP_p"])
            rp[k].append(f["positions"][str(k)]["RP_l"])
        ad.append(abs(f["distance"]["AD_p"]))
        rd.append(f["distance"]["RD_p"])
    for k in cmd:
        g = pred["positions"][str(k)]
        a = np.array(ap[k])
        assert g["AP_p"] == pytest.approx(a.mean(), abs=4 * a.std() / math.sqrt(campaigns))
        assert np.mean(a <= g["AP_p_95"]) == pytest.approx(0.95, abs=0.015)
        assert np.mean(rp[k]) / g["RP_l"] == pytest.approx(0.994, abs=0.004)     # the sample S_l: 0.6 % smaller
    d = pred["distance"]
    assert d["AD_p"] == pytest.approx(np.mean(ad), abs=4 * np.std(ad) / math.sqrt(campaigns))
    assert np.mean(np.array(ad) <= d["AD_p_95"]) == pytest.approx(0.95, abs=0.015)
    assert np.mean(rd) / d["RD_p"] == pytest.approx(0.99, abs=0.015)
    blocks = np.zeros_like(S)                              # the same errors taken as independent
    for i in range(3):
        blocks[i, :, i, :] = S[i, :, i, :]
    alone = P.predict_figures(cmd, blocks, sigma, n_cycles=n)["distance"]["AD_p"]
    assert abs(alone - np.mean(ad)) > 10 * np.std(ad) / math.sqrt(campaigns)
    assert P.repeatability_sigma(pred["positions"]["1"]["RP_l"], n) == pytest.approx(sigma, rel=1e-12)


def test_prediction_refuses_wrong_shapes_and_sigmas():
    cmd = {1: np.zeros(3), 2: np.ones(3)}
    with pytest.raises(ValueError, match=r"\(2, 3, 2, 3\)"):
        P.predict_figures(cmd, np.zeros((2, 3, 3)), 1e-5)
    with pytest.raises(ValueError, match="repeatability"):
        P.predict_figures(cmd, np.zeros((2, 3, 2, 3)), -1.0)


# ----------------------------------------------------------------------------- calibrated robots
@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    return ur5_calibrated(tmp_path_factory.mktemp("ur5"))


@pytest.fixture(scope="module")
def iwr(tmp_path_factory):
    return iwr_calibrated(tmp_path_factory.mktemp("iwr"))


@pytest.mark.parametrize("name", ["ur5", "iwr"])
def test_joint_covariance_blocks_are_the_prediction_covariances(name, request):
    case = request.getfixturevalue(name)
    plan = case.fam.iso_positions(case.rob, case.cal, 0.3)
    S = case.fam.prediction_joint_covariance(case.rob, case.cal, plan.readings)
    assert S.shape == (5, 3, 5, 3)
    own = case.fam.prediction_covariances(case.rob, case.cal, plan.readings)["tool_position"]
    scale = float(np.abs(own).max())                       # entries that cancel carry the sums' rounding
    np.testing.assert_allclose(np.stack([S[i, :, i, :] for i in range(5)]), own, rtol=1e-9, atol=1e-9 * scale)
    flat = S.reshape(15, 15)
    np.testing.assert_array_equal(flat, flat.T)
    assert np.linalg.eigvalsh(flat).min() > -1e-12 * np.trace(flat)
    # correlated: the five positions share the calibration's parameter errors
    sd = np.sqrt(np.diag(flat))
    corr = flat / np.outer(sd, sd)
    assert max(np.abs(corr[3 * i:3 * i + 3, 3 * j:3 * j + 3]).max() for i in range(5) for j in range(i)) > 0.3


def test_predicted_figures_of_a_calibrated_ur5_against_simulated_campaigns(ur5):
    """The brief's check: true UR5s drawn from the calibration's covariance, 30 cycles of SIGMA noise each, the
    figures by the analysis code; the predicted means agree within a few %, the 95 % quantiles cover 95 %."""
    sigma, n, campaigns = 1e-5, 30, 2500
    plan = ur5.fam.iso_positions(ur5.rob, ur5.cal, 0.3)
    pred = plan_prediction(ur5.fam, ur5.rob, ur5.cal, plan, sigma)
    rng = np.random.default_rng(5)
    E = true_tip_positions(ur5, plan.readings, campaigns, rng)
    # the joint covariance of the five predictions is the true robots' scatter (nonlinear forward kinematics)
    S = ur5.fam.prediction_joint_covariance(ur5.rob, ur5.cal, plan.readings).reshape(15, 15)
    emp = np.cov(E.reshape(campaigns, 15).T)
    np.testing.assert_allclose(np.diag(emp) / np.diag(S), 1.0, atol=0.12)
    d = plan.poses[1, :3, 3] - plan.poses[3, :3, 3]
    u = np.concatenate([d, -d]) / np.linalg.norm(d)            # the P2-P4 distance's direction in (e_2, e_4)
    sel = [3, 4, 5, 9, 10, 11]
    assert np.var(E[:, [1, 3]].reshape(campaigns, 6) @ u) / (u @ S[np.ix_(sel, sel)] @ u) == pytest.approx(1, abs=0.1)
    cmd = {k + 1: (plan.poses[k, :3, 3], None) for k in range(5)}
    ap = np.zeros((campaigns, 5))
    rp = np.zeros((campaigns, 5))
    ad, rd = np.zeros(campaigns), np.zeros(campaigns)
    for m in range(campaigns):
        att = {k + 1: (np.arange(n), plan.poses[k, :3, 3] + E[m, k] + rng.normal(0, sigma, (n, 3)), None)
               for k in range(5)}
        f = ISO.iso9283(cmd, att)
        ap[m] = [f["positions"][str(k)]["AP_p"] for k in range(1, 6)]
        rp[m] = [f["positions"][str(k)]["RP_l"] for k in range(1, 6)]
        ad[m], rd[m] = abs(f["distance"]["AD_p"]), f["distance"]["RD_p"]
    for k in range(5):
        g = pred["positions"][str(k + 1)]
        assert ap[:, k].mean() / g["AP_p"] == pytest.approx(1.0, abs=0.035), k
        assert np.mean(ap[:, k] <= g["AP_p_95"]) == pytest.approx(0.95, abs=0.02), k
        assert rp[:, k].mean() / g["RP_l"] == pytest.approx(0.994, abs=0.006), k
    dist = pred["distance"]
    assert ad.mean() / dist["AD_p"] == pytest.approx(1.0, abs=0.07)
    assert np.mean(ad <= dist["AD_p_95"]) == pytest.approx(0.95, abs=0.02)
    assert rd.mean() / dist["RD_p"] == pytest.approx(0.99, abs=0.02)
    assert pred["assumptions"]["repeatability_m"] == sigma and pred["assumptions"]["n_cycles"] == 30


def test_the_prediction_imports_nothing_heavy():
    import subprocess
    import sys

    code = ("import sys, iwr_calib.metrology.iso_prediction; "
            "print(sorted(m for m in ('pinocchio', 'scipy', 'matplotlib', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
