"""Benchmark of the generic sampler: 200,000 samples, d = 36 parameters, m = 600 residuals.

Plain script (not a test)::

    .venv/bin/python benchmarks/bench_mcmc_generic.py [--samples 200000] [--cost-us 100]
        [--chains 4] [--no-dr] [--seed 0]

The synthetic model is a mildly nonlinear least-squares problem
``r(theta) = A theta + 0.05 sin(B theta) - y`` (vectorized over K parameter vectors) with two
strongly correlated parameter pairs, like an over-parameterised kinematic model.  ``--cost-us``
pads every residual call with a busy wait up to that many microseconds, to emulate the cost of a
real robot model (the thesis-size case is ~100 us per call); ``--cost-us 0`` measures the
sampler's own overhead.  It prints the wall time, the time per residual call, the acceptance
rate and the worst R-hat / ESS.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from iwr_calib.bayes.correlation import analyze_correlation  # noqa: E402
from iwr_calib.bayes.mcmc import adaptive_metropolis  # noqa: E402


def make_problem(d: int = 36, m: int = 600, seed: int = 0, cost_us: float = 100.0):
    """Return ``(residuals, theta_hat, cov0, counter)`` of a synthetic vectorized model."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((m, d))
    A[:, 1] = A[:, 0] + 0.05 * rng.standard_normal(m)  # a strongly correlated pair
    A[:, 7] = 0.7 * A[:, 5] - 0.7 * A[:, 6] + 0.05 * rng.standard_normal(m)  # a near-linear triple
    B = 0.3 * rng.standard_normal((m, d))
    theta_true = 1e-3 * rng.standard_normal(d)
    sigma = 1e-4
    y = A @ theta_true + 0.05 * np.sin(B @ theta_true) + sigma * rng.standard_normal(m)
    cost_s = cost_us * 1e-6
    counter = {"calls": 0, "time": 0.0}

    def residuals(theta: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        r = theta @ A.T + 0.05 * np.sin(theta @ B.T) - y
        while time.perf_counter() - t0 < cost_s:
            pass
        counter["calls"] += 1
        counter["time"] += time.perf_counter() - t0
        return r

    # Gauss-Newton optimum and covariance (what the robot code would hand over)
    theta = np.zeros(d)
    for _ in range(20):
        J = A + 0.05 * np.cos(B @ theta)[:, None] * B
        r = A @ theta + 0.05 * np.sin(B @ theta) - y
        theta -= np.linalg.lstsq(J, r, rcond=None)[0]
    J = A + 0.05 * np.cos(B @ theta)[:, None] * B
    cov0 = sigma**2 * np.linalg.inv(J.T @ J)
    return residuals, theta, cov0, sigma, counter


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--dim", type=int, default=36)
    ap.add_argument("--residuals", type=int, default=600)
    ap.add_argument("--cost-us", type=float, default=100.0)
    ap.add_argument("--no-dr", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    residuals, theta_hat, cov0, sigma, counter = make_problem(
        args.dim, args.residuals, seed=args.seed, cost_us=args.cost_us
    )
    exact_std = np.sqrt(np.diag(cov0))
    counter.update(calls=0, time=0.0)
    t0 = time.perf_counter()
    post = adaptive_metropolis(
        residuals, theta_hat, n_samples=args.samples, n_chains=args.chains, cov0=cov0,
        sigma=sigma, delayed_rejection=not args.no_dr, seed=args.seed,
    )
    wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    ess, rh = post.ess, post.rhat
    t_diag = time.perf_counter() - t1
    ratio = post.std / exact_std
    print(f"samples            : {args.samples} ({args.chains} chains x {post.info['steps_per_chain']} steps, "
          f"d={args.dim}, m={args.residuals}, DR={'off' if args.no_dr else 'on'})")
    print(f"wall time          : {wall:.2f} s  ({wall / args.samples * 1e6:.1f} us per sample)")
    print(f"residual calls     : {counter['calls']}  ({counter['time'] / max(counter['calls'], 1) * 1e6:.1f} us "
          f"per call, {counter['time']:.2f} s total)")
    print(f"sampler overhead   : {wall - counter['time']:.2f} s")
    print(f"acceptance         : {post.acceptance_rate.mean():.3f} (stage 1 {post.info['stage1_acceptance']:.3f}"
          + (f", DR {post.info['dr_acceptance']:.3f})" if post.info["dr_acceptance"] is not None else ")"))
    print(f"diagnostics        : max R-hat {np.nanmax(rh):.4f}, min bulk ESS {np.nanmin(ess):.0f} "
          f"({t_diag:.2f} s to compute)")
    print(f"std / Laplace std  : min {ratio.min():.3f}, median {np.median(ratio):.3f}, max {ratio.max():.3f}")
    print(f"|corr(theta0, theta1)| = {abs(post.correlation[0, 1]):.4f}")
    ana = analyze_correlation(post.correlation, post.names)
    print(f"correlation groups : {ana.groups}")
    print(f"proposed drops     : {ana.drops} (built in: one of theta0/theta1, one of theta5/6/7)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
