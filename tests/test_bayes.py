"""Bayesian identification (thesis Ch. 4.2): posterior vs linearised covariance, correlation analysis."""

import numpy as np
import pytest

from iwr_calib.bayes import pipeline as B
from iwr_calib.calibrate import identify as I
from iwr_calib.iwr import simulation as S
from iwr_calib.calibrate.objectives import Noise
from iwr_calib.model.robot import load_robot


@pytest.fixture(scope="module")
def dh():
    return load_robot("thesis_dh")


def test_posterior_std_matches_linearised_covariance(dh):
    """dh36 with laser-tracker noise is near-linear: MCMC std within 10 % of (J^T J)^-1."""
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=50, n_validation=2, noise=Noise(), seed=1)
    cal = I.calibrate(dh, ex.identification, model="dh36")
    cal = B.run_mcmc(dh, ex.identification, cal, n_samples=64000, n_chains=16, seed=0)
    ratio = np.array(cal.posterior["std_over_linearised"])
    assert np.all(np.abs(ratio - 1) < 0.10), ratio
    assert abs(np.median(ratio) - 1) < 0.05
    # posterior means sit at the least-squares optimum (within a few MC standard errors)
    mean = np.array([s["mean"] for s in cal.posterior["summary"]])
    sd = np.array([s["std"] for s in cal.posterior["summary"]])
    ess = np.array([s["ess"] for s in cal.posterior["summary"]])
    assert np.all(np.abs(mean - cal.theta[cal.identifiability.identifiable]) < 5 * sd / np.sqrt(ess))


def test_dh54_dependencies_found_by_correlation_and_svd(dh):
    """Thesis Figs. 12-17: d4 ~ y of every A_i, a4 ~ x of every A_i; the drops span the SVD null space."""
    ex = S.simulate(dh, model="dh54", errors="thesis", n_identification=50, n_validation=2, noise=Noise(), seed=1)
    cal = I.calibrate(dh, ex.identification, model="dh54")
    cal = B.run_mcmc(dh, ex.identification, cal, n_samples=24000, n_chains=8, seed=0, parameters="all")
    ca = cal.posterior["correlation_analysis"]
    groups = [set(g) for g in ca["groups"]]
    assert any({"link4.dh.d"} | {f"A{i}.point.y" for i in range(1, 7)} <= g for g in groups)
    assert any({"link4.dh.a"} | {f"A{i}.point.x" for i in range(1, 7)} <= g for g in groups)
    assert cal.posterior["null_space_check"]["spans_null_space"] is True
    dropped = {d["name"] for d in ca["drops"]}
    assert {"link4.dh.a", "link4.dh.d", "link4.dh.theta", "link4.dh.alpha"} <= dropped


def test_dh36_has_no_exact_dependence(dh):
    """Tables 4-5: the 36-parameter model is identifiable (full rank); MCMC runs on all of it."""
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=50, n_validation=2, noise=Noise(), seed=1)
    cal = I.calibrate(dh, ex.identification, model="dh36")
    assert cal.identifiability.rank == 36 and not cal.identifiability.dropped
    cal = B.run_mcmc(dh, ex.identification, cal, n_samples=8000, n_chains=8, seed=0)
    assert cal.posterior["null_space_check"] is None


def test_emcee_sampler_agrees(dh):
    """emcee (ensemble) as the alternative sampler: the same posterior scale."""
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=50, n_validation=2, noise=Noise(), seed=1)
    cal = I.calibrate(dh, ex.identification, model="dh36")
    cal = B.run_mcmc(dh, ex.identification, cal, n_samples=60000, seed=0, sampler="emcee")
    ratio = np.array(cal.posterior["std_over_linearised"])
    assert cal.posterior["sampler"] == "emcee"
    assert 0.9 < np.median(ratio) < 1.1   # measured: 0.99 (min 0.90, max 1.13)
