"""R-hat and ESS (arviz) pinned against the previous hand-written implementation and textbook formulas;
convergence warnings; the MCMC options checked before anything is computed (issues 12, 16, 18)."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from scipy import special, stats
from scipy.signal import lfilter

from iwr_calib.bayes import diagnostics as D
from iwr_calib.bayes.mcmc import OptionError, Posterior, adaptive_metropolis, emcee_sample, ess_bulk, ess_tail, rhat


class _Records(logging.Handler):
    """Collects the records of one logger (whatever its propagation and the root handlers)."""

    def __init__(self, name: str) -> None:
        super().__init__(logging.DEBUG)
        self.logger = logging.getLogger(name)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)

    def __enter__(self) -> _Records:
        self.logger.addHandler(self)
        self.level0 = self.logger.level
        self.logger.setLevel(logging.DEBUG)
        return self

    def __exit__(self, *exc: object) -> None:
        self.logger.removeHandler(self)
        self.logger.setLevel(self.level0)


def _ar1(phi: float, chains: int, n: int, seed: int) -> np.ndarray:
    e = np.random.default_rng(seed).standard_normal((chains, n + 500))
    return lfilter([1.0], [1.0, -phi], e, axis=1)[:, 500:]


def _cases() -> dict[str, np.ndarray]:
    out = {"ar1_09": _ar1(0.9, 4, 3000, 3)}
    x = _ar1(0.5, 4, 1001, 7)
    x[0] *= 3.0
    out["scale3_odd"] = x
    x = _ar1(0.3, 4, 800, 11)
    x[1] += 0.5
    out["shift"] = x
    rng = np.random.default_rng(5)
    out["multi"] = np.stack([_ar1(0.7, 3, 500, 13), rng.standard_t(3, (3, 500)), np.exp(_ar1(0.2, 3, 500, 17))],
                            axis=2)
    return out


# (rhat, ess_bulk, ess_tail) computed by the hand-written implementation of release 0.2
# (iwr_calib.mcmc before the move to arviz) on exactly these seeded chains.
PREVIOUS = {
    "ar1_09": ([1.0018057450423663], [684.1834988272184], [1525.389710669111]),
    "scale3_odd": ([1.1498772577885545], [1225.1272776237568], [36.53927696287523]),
    "shift": ([1.027985890469642], [916.4179815665108], [2268.8410571580716]),
    "multi": ([1.0086871676174292, 1.003647411198203, 1.0038859876329946],
              [340.3312085356797, 1414.7145011759976, 1011.5614751853861],
              [566.1072275161738, 1456.1820073899448, 1056.898509138745]),
}


@pytest.mark.parametrize("case", sorted(PREVIOUS))
def test_arviz_diagnostics_equal_the_previous_implementation(case: str) -> None:
    x = _cases()[case]
    r, eb, et = PREVIOUS[case]
    np.testing.assert_allclose(rhat(x), r, rtol=1e-9)
    np.testing.assert_allclose(ess_bulk(x), eb, rtol=1e-9)
    np.testing.assert_allclose(ess_tail(x), et, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# textbook formulas (Gelman & Rubin 1992; Vehtari et al. 2021, eqs. 3-4 and section 4)


def _gelman_rubin(chains: np.ndarray) -> float:
    """Classic potential scale reduction of ``(m chains, n draws)``: sqrt(((n-1)/n W + B/n) / W)."""
    m, n = chains.shape
    W = np.mean(np.var(chains, axis=1, ddof=1))
    B = n * np.var(np.mean(chains, axis=1), ddof=1)
    return math.sqrt(((n - 1) / n * W + B / n) / W)


def _rank_normalised_split_rhat(x: np.ndarray) -> float:
    """Vehtari et al. 2021 from the definitions: split chains, rank (average ties), z = Phi^-1((r - 3/8) /
    (S + 1/4)), Gelman-Rubin of z; the same of the folded draws |x - median|; the larger of the two."""
    def z_split(a: np.ndarray) -> np.ndarray:
        half = a.shape[1] // 2
        s = np.concatenate([a[:, :half], a[:, a.shape[1] - half:]], axis=0)
        r = stats.rankdata(s, method="average").reshape(s.shape)
        return special.ndtri((r - 0.375) / (s.size + 0.25))

    return max(_gelman_rubin(z_split(x)), _gelman_rubin(z_split(np.abs(x - np.median(x)))))


def test_gelman_rubin_formula_on_chains_with_a_known_answer() -> None:
    # every chain is the same set of values (within variance W = var(base)) shifted by c_j, so
    # B = n var(c) exactly: with W = 1, n = 4, c = (-1, 1): B = 4 * 2 = 8, R = sqrt((3/4 + 2) / 1)
    base = np.array([-1.0, 1.0, -1.0, 1.0]) * math.sqrt(3.0) / 2.0   # var(ddof=1) = 1
    chains = np.stack([base - 1.0, base + 1.0])
    assert _gelman_rubin(chains) == pytest.approx(math.sqrt(0.75 + 2.0), rel=1e-12)
    assert _gelman_rubin(np.stack([base, base[::-1]])) == pytest.approx(math.sqrt(0.75), rel=1e-12)


@pytest.mark.parametrize("case", ["ar1_09", "scale3_odd", "shift"])
def test_rhat_equals_the_textbook_rank_normalised_split_rhat(case: str) -> None:
    x = _cases()[case]
    assert rhat(x)[0] == pytest.approx(_rank_normalised_split_rhat(x), rel=1e-10)


def test_chains_differing_only_in_scale_are_not_converged() -> None:
    """Same mean, one chain 3x wider: the classic R-hat misses it, the folded rank R-hat does not."""
    x = np.random.default_rng(21).standard_normal((4, 2000))
    x[0] *= 3.0
    half = x.shape[1] // 2
    split = np.concatenate([x[:, :half], x[:, half:]])
    assert _gelman_rubin(split) < 1.01            # location-based diagnostic: looks converged
    assert rhat(x)[0] > 1.1                       # folded (tail) R-hat: clearly not
    same = np.random.default_rng(21).standard_normal((4, 2000))
    assert rhat(same)[0] < 1.005


def test_ess_of_independent_draws_and_of_ar1() -> None:
    # iid draws: ESS ~ number of draws; AR(1): S (1 - phi) / (1 + phi)
    white = np.random.default_rng(8).standard_normal((4, 5000))
    assert ess_bulk(white)[0] == pytest.approx(20_000, rel=0.08)
    x = _ar1(0.5, 4, 20_000, 9)
    assert ess_bulk(x)[0] == pytest.approx(80_000 * 0.5 / 1.5, rel=0.1)


def test_degenerate_draws_give_nan_without_arviz_noise() -> None:
    with _Records("arviz") as log:
        assert np.isnan(rhat(np.ones((4, 100)))[0]) and np.isnan(ess_bulk(np.ones((4, 100)))[0])
        assert np.isnan(rhat(np.random.default_rng(0).standard_normal((8, 3)))[0])     # 3 draws per chain
        one = np.random.default_rng(0).standard_normal((1, 100))
        assert np.isnan(rhat(one)[0]) and ess_bulk(one)[0] > 0                          # R-hat needs 2 chains
        bad = np.random.default_rng(0).standard_normal((4, 100))
        bad[0, 3] = np.nan
        assert np.isnan(rhat(bad)[0]) and np.isnan(ess_tail(bad)[0])
    assert log.records == []


def test_posterior_ess_is_ess_bulk_and_json_uses_them() -> None:
    x = np.stack([_ar1(0.8, 4, 600, 30), _ar1(0.2, 4, 600, 31)], axis=2)
    post = Posterior(samples=x, names=["a", "b"], log_post=np.zeros((4, 600)), acceptance_rate=np.full(4, 0.3))
    np.testing.assert_array_equal(post.ess, ess_bulk(x))
    np.testing.assert_array_equal(post.rhat, rhat(x))
    np.testing.assert_array_equal(post.ess_tail, ess_tail(x))
    np.testing.assert_allclose(post.mcse, x.reshape(-1, 2).std(axis=0, ddof=1) / np.sqrt(ess_bulk(x)))
    d = post.to_json_dict()["diagnostics"]
    assert d["min_ess"] == pytest.approx(float(np.min(ess_bulk(x))))
    assert d["max_rhat"] == pytest.approx(float(np.max(rhat(x))))
    assert d["converged"] is (d["max_rhat"] < 1.01 and d["min_ess"] >= 400)
    assert d["thresholds"] == {"rhat_max": 1.01, "ess_min": 400.0}
    # mixed chains (R-hat ~ 1) but too few draws for an ESS of 400: not converged, with one warning
    few = np.random.default_rng(2).standard_normal((4, 75, 1))
    p2 = Posterior(samples=few, names=["a"], log_post=np.zeros((4, 75)), acceptance_rate=np.full(4, 0.3))
    assert p2.rhat[0] < 1.005 and p2.ess[0] < 400
    d2 = p2.to_json_dict()["diagnostics"]
    assert d2["converged"] is False and len(d2["warnings"]) == 1 and "below 400" in d2["warnings"][0]


# ---------------------------------------------------------------------------------------------
# convergence warnings


def test_convergence_problems_thresholds() -> None:
    names = ["p", "q", "r"]
    assert D.convergence_problems([1.0, 1.01, 1.005], [400.0, 1e4, 500.0], names) == []
    msgs = D.convergence_problems([1.0, 1.0101, 1.2], [399.0, 1e4, 500.0], names)
    assert len(msgs) == 2
    assert "R-hat > 1.01 for 2 of 3 parameters (r 1.2, q 1.01)" in msgs[0]
    assert "below 400 for 1 of 3 parameters (p 399)" in msgs[1]
    only = D.convergence_problems([math.nan] * 3, [math.nan] * 3, names)
    assert len(only) == 1 and "cannot be checked" in only[0]
    assert D.convergence_problems([1.0, 1.0, 1.0], [10.0, 10.0, 10.0], names, ess_min=5) == []


class _Lin:
    def __init__(self) -> None:
        rng = np.random.default_rng(4)
        self.J = rng.standard_normal((60, 3))
        self.y = self.J @ np.array([0.3, -0.1, 0.2]) + 0.1 * rng.standard_normal(60)
        self.theta = np.linalg.lstsq(self.J, self.y, rcond=None)[0]

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        return theta @ self.J.T - self.y


def test_samples_must_exceed_chains() -> None:
    lin = _Lin()
    for n in (8, 3):
        with pytest.raises(OptionError, match=r"n_samples \(\d\) must exceed n_chains \(8\)"):
            adaptive_metropolis(lin, lin.theta, n_samples=n, n_chains=8, sigma=0.1)
    with pytest.raises(OptionError, match="must exceed n_walkers"):
        emcee_sample(lin, lin.theta, n_samples=32, n_walkers=32, sigma=0.1)
    post = adaptive_metropolis(lin, lin.theta, n_samples=9, n_chains=8, sigma=0.1)   # 2 steps: runs
    assert post.n_draws == 2 and np.isnan(post.rhat).all()


@pytest.fixture(scope="module")
def dh36():
    from iwr_calib.calibrate import identify as I
    from iwr_calib.iwr import simulation as S
    from iwr_calib.measure.dataset import Noise
    from iwr_calib.model.robot import load_robot

    robot = load_robot("thesis_dh")
    ex = S.simulate(robot, model="dh36", errors="thesis", n_identification=30, n_validation=2, noise=Noise(), seed=2)
    return robot, ex.identification, I.calibrate(robot, ex.identification, model="dh36")


def test_run_mcmc_checks_options_and_chain_file_before_sampling(dh36, tmp_path, monkeypatch) -> None:
    from iwr_calib.bayes import mcmc
    from iwr_calib.bayes import pipeline as B
    from iwr_calib.errors import UserError

    robot, data, cal = dh36

    def never(*a, **k):
        raise AssertionError("sampled before the options were checked")

    monkeypatch.setattr(mcmc, "adaptive_metropolis", never)
    with pytest.raises(OptionError, match=r"samples \(8\) must exceed chains \(8\)"):
        B.run_mcmc(robot, data, cal, n_samples=8, n_chains=8)
    existing = tmp_path / "c.chain.npz"
    existing.write_bytes(b"keep me")
    with pytest.raises(UserError, match="exists"):
        B.run_mcmc(robot, data, cal, n_samples=800, n_chains=8, chain_path=existing)
    assert existing.read_bytes() == b"keep me"
    with pytest.raises(UserError):
        B.run_mcmc(robot, data, cal, n_samples=800, n_chains=8, chain_path=tmp_path)      # a directory
    with pytest.raises(UserError, match="parameters"):
        B.run_mcmc(robot, data, cal, n_samples=800, n_chains=8, parameters="some")


def test_unconverged_mcmc_is_logged_as_a_warning(dh36) -> None:
    from iwr_calib.bayes import pipeline as B

    robot, data, cal = dh36
    with _Records("iwr_calib.bayes.pipeline") as log:
        out = B.run_mcmc(robot, data, cal, n_samples=400, n_chains=4, seed=0)
    diag = out.posterior["diagnostics"]
    assert diag["max_rhat"] > 1.01 and not diag["converged"]
    assert {r.levelno for r in log.records} == {logging.WARNING}
    warned = [r.getMessage() for r in log.records]
    assert warned == diag["warnings"] and any("R-hat > 1.01" in w for w in warned)
    assert any("below 400" in w for w in warned)


def test_converged_run_has_no_warnings() -> None:
    lin = _Lin()
    post = adaptive_metropolis(lin, lin.theta, n_samples=40_000, n_chains=4, sigma=0.1, seed=1)
    assert post.rhat.max() < 1.01 and post.ess.min() >= 400
    assert post.convergence_problems() == [] and post.to_json_dict()["diagnostics"]["warnings"] == []


# ---------------------------------------------------------------------------------------------
# the command line: one line, exit 2, nothing written; warnings on stderr


@pytest.fixture(scope="module")
def sim_csv(tmp_path_factory, dh36):
    from iwr_calib.iwr import simulation as S

    robot, data, _ = dh36
    path = tmp_path_factory.mktemp("mcmc_cli") / "id.csv"
    S.write_dataset(path, data, force=False)
    return path


def _cli(capsys, *argv):
    from cli_run import run

    return run(capsys, *argv)


def test_cli_samples_not_above_chains_is_a_one_line_error(sim_csv, tmp_path, capsys) -> None:
    out = tmp_path / "cal.json"
    rc, _, err = _cli(capsys, "calibrate", sim_csv, "--robot", "thesis_dh", "--model", "dh36", "--method", "mcmc",
                      "--samples", 8, "--chains", 8, "--out", out)
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("iwr-calib: error: samples (8) must exceed chains (8)")
    assert list(tmp_path.iterdir()) == []


def test_cli_unconverged_mcmc_warns_on_stderr(sim_csv, tmp_path, capsys) -> None:
    out = tmp_path / "cal.json"
    rc, _, err = _cli(capsys, "calibrate", sim_csv, "--robot", "thesis_dh", "--model", "dh36", "--method", "mcmc",
                      "--samples", 400, "--chains", 4, "--out", out, "--quiet")
    assert rc == 0 and out.is_file() and out.with_suffix(".chain.npz").is_file()
    lines = [ln for ln in err.splitlines() if ln.startswith("iwr-calib: warning: MCMC")]
    assert any("R-hat > 1.01" in ln for ln in lines) and any("below 400" in ln for ln in lines), err
