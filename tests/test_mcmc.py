"""Tests of the generic sampler (iwr_calib.bayes.mcmc), the correlation analysis and the MCMC plots.

The reference case is a linear-Gaussian model y = J theta + e, e ~ N(0, sigma^2 I), flat prior,
whose posterior is exactly N(theta_hat, sigma^2 (J^T J)^-1).  J has two nearly collinear columns
so that the posterior has one strongly correlated pair (rho ~ -0.99).
"""

from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np
import pytest
from scipy.signal import lfilter

from iwr_calib.bayes.correlation import (
    analyze_correlation,
    compare_with_null_space,
    correlated_groups,
    multiple_correlation,
)
from iwr_calib.errors import ClosureError, InputError, UserError
from iwr_calib.bayes.mcmc import (
    Posterior,
    adaptive_metropolis,
    emcee_sample,
    ess_bulk,
    ess_tail,
    laplace_covariance,
    rhat,
)

SIGMA = 0.05
M, D = 200, 4


class Linear:
    """y = J theta + noise with columns 0 and 1 nearly collinear."""

    def __init__(self, seed: int = 1, m: int = M, sigma: float = SIGMA) -> None:
        rng = np.random.default_rng(seed)
        J = rng.standard_normal((m, D))
        J[:, 1] = J[:, 0] + 0.1 * rng.standard_normal(m)
        self.J = J
        self.sigma = sigma
        self.theta_true = np.array([0.1, -0.2, 0.3, 0.05])
        self.y = J @ self.theta_true + sigma * rng.standard_normal(m)
        self.theta_hat = np.linalg.lstsq(J, self.y, rcond=None)[0]
        self.cov = sigma**2 * np.linalg.inv(J.T @ J)
        self.std = np.sqrt(np.diag(self.cov))
        self.corr = self.cov / np.outer(self.std, self.std)
        self.calls: list[int] = []

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        self.calls.append(theta.shape[0])
        return theta @ self.J.T - self.y


@pytest.fixture(scope="module")
def lin() -> Linear:
    return Linear()


@pytest.fixture(scope="module")
def post(lin: Linear) -> Posterior:
    return adaptive_metropolis(
        lin.residuals, lin.theta_hat, n_samples=40_000, n_chains=4, sigma=SIGMA, seed=0,
        names=["a", "b", "c", "d"],
    )


# ---------------------------------------------------------------------------------------------
# linear-Gaussian posterior, known sigma


def test_posterior_mean_within_mc_error(post: Posterior, lin: Linear) -> None:
    z = (post.mean - lin.theta_hat) / post.mcse
    assert np.all(np.abs(z) < 4.0), z


def test_posterior_std_matches_exact(post: Posterior, lin: Linear) -> None:
    ratio = post.std / lin.std
    assert np.all(np.abs(ratio - 1.0) < 0.10), ratio


def test_posterior_correlation_matches_exact(post: Posterior, lin: Linear) -> None:
    assert lin.corr[0, 1] < -0.99
    assert abs(post.correlation[0, 1] - lin.corr[0, 1]) < 0.003
    assert np.allclose(post.correlation, lin.corr, atol=0.06)
    assert np.allclose(np.diag(post.correlation), 1.0)


def test_credible_interval_matches_exact(post: Posterior, lin: Linear) -> None:
    iv = post.interval(0.95)
    assert iv.shape == (D, 2)
    exact = np.column_stack([lin.theta_hat - 1.96 * lin.std, lin.theta_hat + 1.96 * lin.std])
    assert np.allclose(iv, exact, atol=0.15 * 1.96 * lin.std[:, None])
    assert np.all(post.interval(0.5)[:, 1] - post.interval(0.5)[:, 0] < iv[:, 1] - iv[:, 0])


def test_diagnostics_and_acceptance(post: Posterior) -> None:
    assert post.samples.shape == (4, 7500, D)  # 10,000 steps per chain, a quarter burnt in
    assert np.all(post.rhat < 1.01), post.rhat
    assert np.all(post.ess > 1500) and np.all(post.ess < post.n_chains * post.n_draws * 1.5), post.ess
    assert np.all(post.ess_tail > 500)
    assert np.all((post.acceptance_rate > 0.5) & (post.acceptance_rate < 0.95))
    info = post.info
    assert 0.15 < info["stage1_acceptance"] < 0.5  # ~0.3 expected at the 2.38^2/d scale for d=4
    assert info["covariance_updates"] > 100


def test_plain_adaptive_metropolis_without_dr(lin: Linear) -> None:
    p = adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=24_000, sigma=SIGMA, seed=6,
                            delayed_rejection=False, freeze_after_burn_in=True)
    assert p.info["dr_acceptance"] is None and p.info["sampler"] == "am"
    assert np.all(np.abs(p.std / lin.std - 1.0) < 0.10)
    assert np.allclose(p.acceptance_rate, p.info["stage1_acceptance"], atol=0.05)
    # the frozen proposal is the covariance adapted during the burn-in: close to the exact one
    assert np.allclose(p.proposal_cov, lin.cov, rtol=0.3, atol=0.3 * np.outer(lin.std, lin.std))


def test_one_vectorized_call_per_stage(lin: Linear) -> None:
    lin.calls.clear()
    p = adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=2000, n_chains=5, sigma=SIGMA,
                            cov0=lin.cov, seed=2)
    steps = p.info["steps_per_chain"]
    sampler_calls = lin.calls[-p.info["residual_calls"]:]
    assert steps <= len(sampler_calls) <= 2 * steps + 1
    assert max(sampler_calls) == 5  # all chains in one call
    assert p.info["residual_calls"] < 2 * steps + 2


def test_summary_and_json(post: Posterior) -> None:
    rows = post.summary()
    assert [r["name"] for r in rows] == ["a", "b", "c", "d"]
    assert set(rows[0]) >= {"name", "mean", "std", "lo", "hi", "ess", "rhat"}
    assert rows[2]["lo"] < rows[2]["mean"] < rows[2]["hi"]
    d = post.to_json_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["diagnostics"]["converged"] is True
    assert len(back["correlation"]) == D and back["noise"] is None


def test_laplace_covariance_from_finite_differences(lin: Linear) -> None:
    cov = laplace_covariance(lin.residuals, lin.theta_hat, sigma=SIGMA)
    assert np.allclose(cov, lin.cov, rtol=1e-5, atol=1e-12)
    cov_j = laplace_covariance(lin.residuals, lin.theta_hat, sigma=SIGMA, jacobian=lin.J)
    assert np.allclose(cov_j, lin.cov, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# unknown sigma, priors, bounds, failures


def test_unknown_sigma_recovered() -> None:
    lin = Linear(seed=1, m=400)
    p = adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=24_000, sigma=None, seed=1)
    assert p.sigma2 is not None and p.sigma2.shape == p.log_post.shape
    s_mean = float(np.sqrt(p.sigma2).mean())
    r = lin.residuals(lin.theta_hat[None])[0]
    s_hat = math.sqrt(r @ r / (400 - D))
    assert abs(s_mean / SIGMA - 1.0) < 0.10
    assert abs(s_mean / s_hat - 1.0) < 0.03
    # marginal posterior of theta is Student-t with nu = m - d: std = s_hat * sqrt(diag) * sqrt(nu/(nu-2))
    nu = 400 - D
    t_std = s_hat / SIGMA * lin.std * math.sqrt(nu / (nu - 2))
    assert np.all(np.abs(p.std / t_std - 1.0) < 0.10)
    noise = p.to_json_dict()["noise"]
    assert noise["sigma_lo"] < s_hat < noise["sigma_hi"]


def test_informative_noise_prior_pulls_sigma() -> None:
    lin = Linear(seed=1, m=400)
    p = adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=8000, sigma=None,
                            s0=2 * SIGMA, n0=400.0, seed=1)
    # with n0 = m pseudo-observations at 2 sigma, E[sigma^2] ~ (4 + 1) / 2 sigma^2
    s2 = float(p.sigma2.mean()) / SIGMA**2
    assert 2.2 < s2 < 2.8


def test_gaussian_prior_matches_exact(lin: Linear) -> None:
    prior_std = np.array([0.02, np.inf, np.inf, 0.01])
    prior_mean = np.zeros(D)
    P = np.diag(np.where(np.isfinite(prior_std), 1.0 / prior_std**2, 0.0))
    H = lin.J.T @ lin.J / SIGMA**2 + P
    cov = np.linalg.inv(H)
    mean = cov @ (lin.J.T @ lin.y / SIGMA**2)
    p = adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=24_000, sigma=SIGMA,
                            prior_mean=prior_mean, prior_std=prior_std, seed=4)
    assert np.all(np.abs(p.std / np.sqrt(np.diag(cov)) - 1.0) < 0.10)
    assert np.all(np.abs(p.mean - mean) < 5.0 * p.mcse)


def test_uniform_bounds_truncate(lin: Linear) -> None:
    lo = lin.theta_hat[3]
    bounds = [(None, None), (None, None), (-1.0, 1.0), (lo, np.inf)]
    p = adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=24_000, sigma=SIGMA,
                            bounds=bounds, seed=3)
    assert p.samples[:, :, 3].min() >= lo
    # the marginal of theta3 is the half-normal N(lo, s^2) restricted to theta3 >= lo
    s = lin.std[3]
    assert abs(p.mean[3] - (lo + s * math.sqrt(2 / math.pi))) < 0.1 * s
    assert abs(p.std[3] - s * math.sqrt(1 - 2 / math.pi)) < 0.1 * s


def test_closure_errors_are_rejected_rows(lin: Linear) -> None:
    limit = lin.theta_hat[2] + 0.5 * lin.std[2]

    def residuals(theta: np.ndarray) -> np.ndarray:
        if np.any(theta[:, 2] > limit):
            raise ClosureError("loop does not close")
        return lin.residuals(theta)

    p = adaptive_metropolis(residuals, lin.theta_hat, n_samples=4000, sigma=SIGMA, seed=0)
    assert p.samples[:, :, 2].max() <= limit
    assert np.all(np.isfinite(p.log_post))


def test_user_errors(lin: Linear) -> None:
    r, t0 = lin.residuals, lin.theta_hat
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0, n_samples=0)
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0, n_samples=100, burn_in=1000)
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0, n_samples=100, sigma=-1.0)
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0, n_samples=100, sigma=np.ones(3))
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0, n_samples=100, bounds=[(0.0, 1.0)] * D)  # theta0 outside
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0, n_samples=100, prior_std=np.ones(D))  # no prior_mean
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0, n_samples=100, cov0=-np.eye(D))
    with pytest.raises(UserError):
        adaptive_metropolis(r, t0[:2].tolist() + [np.nan], n_samples=100)
    with pytest.raises(UserError, match="names"):
        adaptive_metropolis(r, t0, n_samples=100, names=["a"])
    with pytest.raises(UserError):
        emcee_sample(r, t0, n_samples=100, n_walkers=3)
    with pytest.raises(ValueError):
        adaptive_metropolis(lambda th: np.zeros((th.shape[0] + 1, 3)), t0, n_samples=100)
    for err in (InputError,):
        assert issubclass(err, UserError)


def test_progress_callback(lin: Linear) -> None:
    seen: list[tuple[int, int]] = []
    adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=4000, sigma=SIGMA, seed=0,
                        progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (4000, 4000)
    assert all(b >= a for (a, _), (b, _) in zip(seen, seen[1:]))
    assert 10 < len(seen) <= 202


# ---------------------------------------------------------------------------------------------
# reproducibility and persistence


def test_same_seed_same_samples(lin: Linear) -> None:
    kw = dict(n_samples=3000, sigma=None, seed=11, bounds=[(None, None)] * 3 + [(-1, 1)])
    a = adaptive_metropolis(lin.residuals, lin.theta_hat, **kw)
    b = adaptive_metropolis(lin.residuals, lin.theta_hat, **kw)
    c = adaptive_metropolis(lin.residuals, lin.theta_hat, **{**kw, "seed": 12})
    assert np.array_equal(a.samples, b.samples)
    assert np.array_equal(a.sigma2, b.sigma2)
    assert np.array_equal(a.log_post, b.log_post)
    assert not np.array_equal(a.samples, c.samples)
    e1 = emcee_sample(lin.residuals, lin.theta_hat, n_samples=3200, sigma=SIGMA, seed=5)
    e2 = emcee_sample(lin.residuals, lin.theta_hat, n_samples=3200, sigma=SIGMA, seed=5)
    assert np.array_equal(e1.samples, e2.samples)


def test_save_load_round_trip(post: Posterior, tmp_path) -> None:
    lin = Linear(seed=1, m=400)
    p2 = adaptive_metropolis(lin.residuals, lin.theta_hat, n_samples=2000, sigma=None, seed=1)
    for p in (post, p2):
        path = tmp_path / "post.npz"
        assert p.save(path) == path
        q = Posterior.load(path)
        assert np.array_equal(q.samples, p.samples)
        assert q.names == p.names
        assert np.array_equal(q.log_post, p.log_post)
        assert np.array_equal(q.acceptance_rate, p.acceptance_rate)
        assert (q.sigma2 is None) == (p.sigma2 is None)
        if p.sigma2 is not None:
            assert np.array_equal(q.sigma2, p.sigma2)
        assert np.array_equal(q.proposal_cov, p.proposal_cov)
        assert q.info == json.loads(json.dumps(p.info))
        assert q.summary() == p.summary()
    assert sorted(os.listdir(tmp_path)) == ["post.npz"]  # no temp file left behind


def test_load_errors(tmp_path) -> None:
    with pytest.raises(InputError, match="no such file"):
        Posterior.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip file")
    with pytest.raises(InputError):
        Posterior.load(bad)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.arange(3))
    with pytest.raises(InputError, match="not an iwr-calib posterior"):
        Posterior.load(other)


# ---------------------------------------------------------------------------------------------
# diagnostics against known cases


def _ar1(phi: float, chains: int, n: int, seed: int) -> np.ndarray:
    e = np.random.default_rng(seed).standard_normal((chains, n + 500))
    return lfilter([1.0], [1.0, -phi], e, axis=1)[:, 500:]


def test_ess_of_ar1_matches_theory() -> None:
    phi, chains, n = 0.8, 4, 20_000
    x = _ar1(phi, chains, n, seed=0)
    theory = chains * n * (1 - phi) / (1 + phi)
    assert abs(ess_bulk(x)[0] / theory - 1.0) < 0.15
    # quantile indicators decorrelate faster than x itself: tail ESS lies between the two
    assert theory < ess_tail(x)[0] < chains * n
    white = np.random.default_rng(1).standard_normal((4, 5000))
    assert abs(ess_bulk(white)[0] / 20_000 - 1.0) < 0.1


def test_rhat_detects_non_mixing_chains() -> None:
    x = _ar1(0.8, 4, 5000, seed=2)
    assert rhat(x)[0] < 1.01
    shifted = x.copy()
    shifted[0] += 3.0  # about 1.8 stationary standard deviations
    assert rhat(shifted)[0] > 1.1
    const = np.ones((4, 100))
    assert np.isnan(rhat(const)[0]) and np.isnan(ess_bulk(const)[0])


def test_diagnostics_agree_with_arviz() -> None:
    # arviz is a dependency: an import or API failure here is a failure, not a skip (issue 18)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import arviz as az

        x = _ar1(0.9, 4, 3000, seed=3)
        ref_ess = float(np.asarray(az.ess(x, method="bulk")))
        ref_rhat = float(np.asarray(az.rhat(x)))
        ref_tail = float(np.asarray(az.ess(x, method="tail")))
    assert ess_bulk(x)[0] == pytest.approx(ref_ess, rel=1e-6)
    assert rhat(x)[0] == pytest.approx(ref_rhat, rel=1e-6)
    assert ess_tail(x)[0] == pytest.approx(ref_tail, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# emcee path


def test_emcee_matches_exact_std(lin: Linear) -> None:
    p = emcee_sample(lin.residuals, lin.theta_hat, n_samples=40_000, sigma=SIGMA, seed=0)
    assert p.samples.shape[0] == 32
    ratio = p.std / lin.std
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio
    assert abs(p.correlation[0, 1] - lin.corr[0, 1]) < 0.01
    assert np.all((p.acceptance_rate > 0.2) & (p.acceptance_rate < 0.9))
    pu = emcee_sample(lin.residuals, lin.theta_hat, n_samples=16_000, sigma=None, seed=0)
    assert abs(float(np.sqrt(pu.sigma2).mean()) / SIGMA - 1.0) < 0.10


# ---------------------------------------------------------------------------------------------
# correlation analysis


def test_correlation_analysis_finds_the_pair(post: Posterior) -> None:
    a = analyze_correlation(post.correlation, post.names, rho_threshold=0.9)
    assert a.groups == [["a", "b"]]
    assert a.pairs[0][:2] == ("a", "b") and a.pairs[0][2] < -0.99
    assert a.r2["a"] > 0.98 and a.r2["b"] > 0.98 and a.r2["c"] < 0.2
    assert len(a.drops) == 1 and a.drops[0] in ("a", "b")
    assert set(a.kept) == {"a", "b", "c", "d"} - set(a.drops)
    assert all(v < a.r2_threshold for v in a.r2_after.values())
    assert any(set(dp.names) == {"a", "b"} for dp in a.dependencies)
    assert any("drop" in e for e in a.explanations)
    json.dumps(a.to_json_dict(), allow_nan=False)
    keep_b = analyze_correlation(post.correlation, post.names, keep=["b"])
    assert keep_b.drops == ["a"]


def test_correlation_multiple_dependence_without_strong_pairs() -> None:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((20_000, 5))
    x[:, 2] = (x[:, 0] + x[:, 1]) / math.sqrt(2) + 0.05 * rng.standard_normal(20_000)
    C = np.corrcoef(x, rowvar=False)
    pairs, groups = correlated_groups(C, rho_threshold=0.9)
    assert pairs == [] and groups == []
    r2 = multiple_correlation(C)
    assert np.all(r2[:3] > 0.99) and np.all(r2[3:] < 0.01)
    a = analyze_correlation(C, rho_threshold=0.9, mode="marginal")
    assert a.drops == ["theta2"]  # ties broken towards the later parameter
    assert all(v < 0.05 for v in a.r2_after.values())
    # fixing theta2 pins theta0 + theta1: in the refitted reduced model they are anti-correlated
    ac = analyze_correlation(C, rho_threshold=0.9)
    assert ac.mode == "conditional" and ac.drops == ["theta2", "theta1"]
    dep = a.dependencies[0]
    assert set(dep.names) == {"theta0", "theta1", "theta2"}
    # an exactly singular matrix still works
    Cs = np.ones((2, 2))
    assert np.allclose(multiple_correlation(Cs), 1.0)
    assert analyze_correlation(Cs).drops == ["theta1"]
    with pytest.raises(UserError):
        analyze_correlation(C, rho_threshold=1.5)
    with pytest.raises(UserError):
        analyze_correlation(np.eye(3)[:2])
    with pytest.raises(UserError):
        analyze_correlation(C, keep=["nope"])


def test_null_space_comparison() -> None:
    rng = np.random.default_rng(1)
    J = rng.standard_normal((50, 5))
    J[:, 4] = J[:, 2] + J[:, 3]  # null direction (0, 0, 1, 1, -1)
    J[:, 1] = 2.0 * J[:, 0]  # null direction (2, -1, 0, 0, 0)
    _, s, Vt = np.linalg.svd(J)
    null = Vt[s.size - 2 :].T  # (5, 2)
    names = ["p0", "p1", "p2", "p3", "p4"]
    ok = compare_with_null_space(["p1", "p4"], null, names)
    assert ok.spans and ok.rank == 2 and ok.null_dim == 2 and ok.uncovered.shape == (5, 0)
    bad = compare_with_null_space(["p0", "p1"], null, names)
    assert not bad.spans and bad.rank == 1 and bad.uncovered.shape == (5, 1)
    u = bad.uncovered[:, 0] / np.abs(bad.uncovered[:, 0]).max()
    assert np.allclose(np.abs(u), [0, 0, 1, 1, 1], atol=1e-8)
    assert "uncovered" in " ".join(bad.explanations)
    # parameters in other units (rows scaled) and another basis of the same space: same answer
    units = np.array([1e-3, 1.0, 1e-3, 1.0, 1e2])[:, None]
    other = (null * units) @ np.array([[2.0, 1.0], [0.5, -3.0]])
    assert compare_with_null_space(["p1", "p4"], other, names).spans
    bad2 = compare_with_null_space(["p0", "p1"], other, names)
    assert not bad2.spans and bad2.rank == 1
    v = bad2.uncovered[:, 0] / units[:, 0]
    assert np.allclose(np.abs(v / np.abs(v).max()), [0, 0, 1, 1, 1], atol=1e-6)
    # the correlation analysis of the corresponding (regularised) posterior finds a cover
    cov = np.linalg.inv(J.T @ J + 1e-8 * np.eye(5))
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    a = analyze_correlation((corr + corr.T) / 2, names)
    assert len(a.drops) == 2  # one per null direction
    assert compare_with_null_space(a, null, names).spans
    # marginalising instead of fixing leaves the p2, p3, p4 block at |rho| = 1: three drops
    am = analyze_correlation((corr + corr.T) / 2, names, mode="marginal")
    assert len(am.drops) == 3
    json.dumps(ok.to_json_dict())
    with pytest.raises(UserError):
        compare_with_null_space(["p0"], null[:3], names)


# ---------------------------------------------------------------------------------------------
# nonlinear smoke test and plots


def banana(theta: np.ndarray, a: float = 1.0, b: float = 1.0) -> np.ndarray:
    """Haario's twisted Gaussian: x1 ~ N(0, a^2), x2 + b (x1^2 - a^2) ~ N(0, 1)."""
    x1, x2 = theta[:, 0], theta[:, 1]
    return np.column_stack([x1 / a, x2 + b * (x1**2 - a**2)])


def test_banana_smoke_and_plots(tmp_path) -> None:
    from iwr_calib.present import mcmc_plots

    p = adaptive_metropolis(banana, np.array([0.0, 1.0]), n_samples=16_000, sigma=1.0,
                            cov0=np.eye(2), seed=0, names=["x1", "x2"])
    assert np.all(np.isfinite(p.samples)) and np.all(np.isfinite(p.log_post))
    assert abs(p.mean[0]) < 0.3 and abs(p.std[0] - 1.0) < 0.25
    assert 0.2 < p.acceptance_rate.mean() < 0.95
    pe = emcee_sample(banana, np.array([0.0, 1.0]), n_samples=8000, cov0=np.eye(2), seed=0)
    assert np.all(np.isfinite(pe.samples))

    figs = {
        "trace.png": mcmc_plots.plot_traces(p, path=tmp_path / "trace.png"),
        "marg.png": mcmc_plots.plot_marginals(p, truth=[0.0, 0.0], path=tmp_path / "marg.png"),
        "corner.png": mcmc_plots.plot_corner(p, ["x1", "x2"], path=tmp_path / "corner.png"),
        "scatter.png": mcmc_plots.plot_corner(p, [0, 1], kind="scatter", path=tmp_path / "scatter.png"),
        "corr.png": mcmc_plots.plot_correlation_matrix(p, groups=[["x1", "x2"]], path=tmp_path / "corr.png"),
    }
    for name, fig in figs.items():
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
        assert fig.axes
    assert sorted(os.listdir(tmp_path)) == sorted(figs)
    with pytest.raises(UserError):
        mcmc_plots.plot_corner(p, ["nope"])
    with pytest.raises(UserError):
        mcmc_plots.plot_corner(p, kind="contour")
