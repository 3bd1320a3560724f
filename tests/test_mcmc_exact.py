"""MCMC with an estimated noise variance against the exact (conjugate) posterior.

Linear model y = J theta + e with few residuals (m = 12, d = 2), flat prior on theta and the
inverse-gamma prior on sigma^2 with n0 pseudo-observations at s0^2.  Then exactly

    sigma^2 | y ~ InvGamma((n0 + m - d) / 2, (n0 s0^2 + chi2_min) / 2),
    E[sigma^2 | y] = (n0 s0^2 + chi2_min) / (n0 + m - d - 2),

and the joint log density of (theta, sigma^2) is, up to a constant,
-chi2(theta) / (2 sigma^2) - ((m + n0) / 2 + 1) log sigma^2 - n0 s0^2 / (2 sigma^2).
Small m makes the default s0^2 = chi2(theta0) / (m - d) (the docstring's prior guess) and the
degrees of freedom visible.  Both samplers (adaptive Metropolis, emcee) are checked.
"""

from __future__ import annotations

import numpy as np
import pytest

from iwr_calib.bayes.mcmc import adaptive_metropolis, emcee_sample
from iwr_calib.errors import UserError

M, D, N0 = 12, 2, 30.0


class Small:
    def __init__(self):
        rng = np.random.default_rng(7)
        self.J = rng.standard_normal((M, D))
        self.y = self.J @ np.array([0.5, -0.3]) + 0.1 * rng.standard_normal(M)
        self.theta_hat = np.linalg.lstsq(self.J, self.y, rcond=None)[0]
        r = self.J @ self.theta_hat - self.y
        self.chi2_min = float(r @ r)

    def residuals(self, theta):
        return theta @ self.J.T - self.y


@pytest.fixture(scope="module")
def small():
    return Small()


def _expected_sigma2(small, s0sq):
    return (N0 * s0sq + small.chi2_min) / (N0 + M - D - 2)


@pytest.mark.parametrize("sampler", ["am", "emcee"])
def test_sigma2_posterior_mean_is_exact(small, sampler):
    s0sq_default = small.chi2_min / (M - D)      # theta0 = least-squares optimum
    kw = dict(sigma=None, n0=N0, seed=3)
    if sampler == "am":
        p = adaptive_metropolis(small.residuals, small.theta_hat, n_samples=40_000, **kw)
    else:
        p = emcee_sample(small.residuals, small.theta_hat, n_samples=40_000, **kw)
    assert p.sigma2 is not None
    got = float(p.sigma2.mean())
    assert got == pytest.approx(_expected_sigma2(small, s0sq_default), rel=0.05)
    # with d + m residual dofs or an s0 from m the mean would be >= 10 % off
    assert abs(got / _expected_sigma2(small, small.chi2_min / (M + D)) - 1) > 0.08


@pytest.mark.parametrize("sampler", ["am", "emcee"])
def test_joint_log_density_of_theta_and_sigma2(small, sampler):
    s0 = 0.2
    kw = dict(sigma=None, n0=N0, s0=s0, seed=4)
    run = adaptive_metropolis if sampler == "am" else emcee_sample
    p = run(small.residuals, small.theta_hat, n_samples=4000, **kw)
    th = p.samples.reshape(-1, D)
    s2 = p.sigma2.reshape(-1)
    r = small.residuals(th)
    chi2 = np.sum(r * r, axis=1)
    lp = -0.5 * chi2 / s2 - (0.5 * (M + N0) + 1.0) * np.log(s2) - 0.5 * N0 * s0**2 / s2
    diff = p.log_post.reshape(-1) - lp
    assert np.ptp(diff) < 1e-8 * max(1.0, np.max(np.abs(lp)))   # equal up to one constant
    assert float(p.sigma2.mean()) == pytest.approx(_expected_sigma2(small, s0**2), rel=0.1)


def test_walker_count_bounds(small):
    """emcee needs an even number of walkers, at least 2 d."""
    p = emcee_sample(small.residuals, small.theta_hat, n_samples=400, n_walkers=2 * D, sigma=0.1, seed=0)
    assert p.samples.shape[0] == 2 * D
    for bad in (2 * D - 2, 2 * D + 1):
        with pytest.raises(UserError, match="n_walkers"):
            emcee_sample(small.residuals, small.theta_hat, n_samples=400, n_walkers=bad, sigma=0.1, seed=0)
    default = emcee_sample(small.residuals, small.theta_hat, n_samples=640, sigma=0.1, seed=0)
    assert default.samples.shape[0] == 32             # max(2 d + 2, 32)


def test_adapted_proposal_covariance_is_the_sample_covariance(small):
    """The adapted proposal covariance is the covariance of the chain history (Haario): for a
    Gaussian posterior it approaches sigma^2 (J^T J)^-1."""
    sigma = 0.1
    # start from a poor proposal (isotropic, wrong scale): only the adaptation can get it right
    p = adaptive_metropolis(small.residuals, small.theta_hat, n_samples=40_000, sigma=sigma, seed=5,
                            cov0=np.eye(D) * 1e-4)
    exact = sigma**2 * np.linalg.inv(small.J.T @ small.J)
    assert p.proposal_cov is not None
    np.testing.assert_allclose(p.proposal_cov, exact, rtol=0.15, atol=0.15 * np.sqrt(np.outer(np.diag(exact),
                                                                                              np.diag(exact))).max())


def test_laplace_covariance_with_estimated_sigma(small):
    """sigma=None: s^2 (J^T J)^-1 with the textbook s^2 = chi2_min / (m - d)."""
    from iwr_calib.bayes.mcmc import laplace_covariance

    cov = laplace_covariance(small.residuals, small.theta_hat, sigma=None, jacobian=small.J)
    exact = small.chi2_min / (M - D) * np.linalg.inv(small.J.T @ small.J)
    np.testing.assert_allclose(cov, exact, rtol=1e-10)
    known = laplace_covariance(small.residuals, small.theta_hat, sigma=0.1, jacobian=small.J)
    np.testing.assert_allclose(known, 0.01 * np.linalg.inv(small.J.T @ small.J), rtol=1e-10)


def test_converged_needs_both_rhat_and_ess():
    """Well-mixed iid chains: R-hat ~ 1; too few draws for ESS >= 400 -> not converged; many ->
    converged; chains at different locations (R-hat >> 1) with many draws -> not converged."""
    from iwr_calib.bayes.mcmc import Posterior

    rng = np.random.default_rng(0)

    def flag(samples):
        p = Posterior(samples=samples, names=["a"], log_post=np.zeros(samples.shape[:2]),
                      acceptance_rate=np.full(samples.shape[0], 0.3))
        return p.to_json_dict()["diagnostics"]

    few = flag(rng.normal(size=(4, 40, 1)))
    assert few["min_ess"] < 400 and few["max_rhat"] < 1.05 and few["converged"] is False
    many = flag(rng.normal(size=(4, 2000, 1)))
    assert many["min_ess"] > 400 and many["max_rhat"] < 1.01 and many["converged"] is True
    shifted = rng.normal(size=(4, 2000, 1)) + np.array([0.0, 0.0, 0.0, 3.0])[:, None, None]
    bad = flag(shifted)
    assert bad["max_rhat"] > 1.01 and bad["converged"] is False


def test_default_walkers_grow_with_dimension():
    """Default walkers: max(2 d + 2, 32), even: 36 for d = 17."""
    rng = np.random.default_rng(1)
    J = rng.standard_normal((40, 17))
    y = rng.standard_normal(40)
    th = np.linalg.lstsq(J, y, rcond=None)[0]
    p = emcee_sample(lambda t: t @ J.T - y, th, n_samples=36 * 20, sigma=1.0, seed=0)
    assert p.samples.shape[0] == 36
