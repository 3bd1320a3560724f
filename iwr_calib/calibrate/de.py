"""Differential evolution on the identifiable parameters (scipy), population on any engine.

:func:`_de` runs :func:`scipy.optimize.differential_evolution` (vectorized, deferred updating)
in a box around the start, optionally in coordinates whitened by the identification Jacobian.
Each generation's population is evaluated by :class:`PopulationCost` through
:class:`iwr_calib.parallel.RowMap`: in this process, on forked processes, on a
``concurrent.futures.Executor`` or a Dask cluster (``DEOptions.workers``), with the same result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.parallel import RowMap, Workers

if TYPE_CHECKING:
    from iwr_calib.calibrate.fitter import Fitter

__all__ = ["DEOptions", "PopulationCost", "thesis_bounds", "THESIS_STOP_SS"]

#: The thesis' DE stop rule SS < 1e-23 (mm^2, its leg lengths in mm), in m^2.
THESIS_STOP_SS = 1e-23 * 1e-6


@dataclass
class DEOptions:
    """Differential-evolution settings (scipy ``differential_evolution``).

    ``bound`` is the half-width of the search box per parameter in units of the model's
    scale (1 mm, 1 mrad): a scalar, or an array with one entry per model parameter (or per
    identifiable parameter); the thesis used +/-0.5 in its units (mm, degrees, unitless twist
    components; ``bound="thesis"``, :func:`thesis_bounds`), a box that contains all of its preset
    errors of Tables 3, 7 and 8 (``iwr-calib thesis`` counts them).
    ``population`` is the number of individuals (the thesis' NP). ``workers`` evaluates the
    population elsewhere: an int (forked processes), a ``concurrent.futures.Executor``, a
    ``dask.distributed.Client`` or a map-like ``map(func, chunks)`` (see
    :mod:`iwr_calib.parallel`); the population is split into ``chunks`` pieces (default one per
    worker slot), and the result is the same as with one process. ``whiten`` runs DE in
    coordinates whitened by the identification Jacobian at the start (the default; measured in
    ``benchmarks/``: poe60 with 100 noisy poses reaches the LM optimum in about 7 s, where plain
    DE does not within 60 s).  ``stop_ss`` stops when the best individual's sum of squared leg
    residuals (the thesis' SS of Eqs. 30/36, unweighted, in m^2; inverse objective only) falls
    below it; ``max_seconds`` stops after that wall time (checked once per generation).
    """

    strategy: str = "randtobest1bin"
    mutation: float | tuple = 0.75
    recombination: float = 0.95
    population: int | None = 100       # None: 10 x number of parameters
    maxiter: int = 3000
    tol: float = 1e-10
    atol: float = 0.0
    bound: float | np.ndarray | str = 40.0
    seed: int = 0
    workers: Workers = 1
    chunks: int | None = None          # None: one chunk per worker (process, thread, Dask thread)
    whiten: bool = True
    stop_ss: float | None = None       # m^2, the thesis' SS (inverse objective)
    max_seconds: float | None = None

    @staticmethod
    def thesis() -> DEOptions:
        """The thesis' preset (Ch. 4.1 and Publication 2): DE/rand-to-best/1, F = 0.75, CR = 0.95, NP = 600,
        +/-0.5 bounds in the thesis' units (mm for lengths, degrees for angles, unitless twist components),
        G_max = 40000 and the stop SS < 1e-23.

        Storn's DE code (the thesis' Matlab source) writes rand-to-best/1 as
        ``x_i + F (best - x_i) + F (r1 - r2)``: that is scipy's ``currenttobest1bin`` (scipy's
        ``randtobest1bin`` starts from a random member r0 instead of x_i).  The thesis' SS is in
        mm^2 (its leg lengths are in mm): 1e-23 mm^2 = 1e-29 m^2.  Two differences from the thesis'
        DE remain (:func:`_de`): only the identifiable parameters are searched (54 of poe60's 60 on
        random full poses), and the start (the nominal robot) is a member of the initial population.
        """
        return DEOptions(strategy="currenttobest1bin", mutation=0.75, recombination=0.95, population=600,
                         maxiter=40000, tol=0.0, atol=0.0, bound="thesis", whiten=False, stop_ss=THESIS_STOP_SS)



def thesis_bounds(em: EM.ErrorModel, half_width: float = 0.5) -> np.ndarray:
    """The thesis' DE box (+/-0.5 in mm, degrees or unitless twist components) in SI, per parameter."""
    out = []
    for p in em.parameters:
        if p.kind == "twist":
            revolute_moment = p.axis.startswith("v") and em.nominal.kinds[int(p.element[1]) - 1] == "revolute"
            out.append(half_width * 1e-3 if revolute_moment else half_width)
        elif p.unit == "rad":
            out.append(np.radians(half_width))
        else:
            out.append(half_width * 1e-3)
    return np.array(out)


class PopulationCost:
    """Sum of squared weighted residuals for a population of kept-parameter vectors ``(S, k)``.

    A plain picklable object, so a map-like ``workers`` (a process pool, Dask's or Ray's map)
    can ship it to other processes or machines.
    """

    def __init__(self, fitter: Fitter, theta0: np.ndarray):
        self.problem, self.idx, self.theta0 = fitter.problem, fitter.idx, np.asarray(theta0)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        th = np.array(np.broadcast_to(self.theta0, (len(X),) + self.theta0.shape), dtype=float)
        th[:, self.idx] = X
        r = self.problem.residuals(th)
        return np.sum(r * r, axis=-1)


def _de(fitter: Fitter, theta0: np.ndarray, opts: DEOptions, progress=None, history=None, *, em: EM.ErrorModel,
        kind: str, noise):
    """Differential evolution on the kept parameters, optionally in whitened coordinates.

    Whitening: with ``J0 = U diag(s) V^T`` the weighted-residual Jacobian at the start, DE
    searches ``z`` with ``x = x0 + V diag(1/s) z``; a unit step of ``z`` in any direction changes
    the linearised residuals by one sigma, so the long thin valleys of correlated parameters
    become round.  The z-box is the bounding box of the image of the x-box.
    """
    idx = fitter.idx
    problem = fitter.problem
    scale = em.scales()[idx]
    bound = thesis_bounds(em) / em.scales() if isinstance(opts.bound, str) else np.asarray(opts.bound, dtype=float)
    if bound.ndim and bound.shape[0] == em.n and em.n != len(idx):
        bound = bound[idx]          # one entry per model parameter
    bound = np.broadcast_to(bound, (len(idx),))   # a scalar, or one entry per identifiable parameter
    x0 = theta0[idx]
    half_x = bound * scale
    D = len(idx)
    if opts.whiten:
        J0 = problem.jacobian(theta0)[:, idx]
        _, sv, Vt = np.linalg.svd(J0, full_matrices=False)
        sv = np.maximum(sv, sv[0] * 1e-12)
        M = Vt.T / sv                                   # x = x0 + M z
        half_z = np.abs(sv[:, None] * Vt) @ half_x
        if kind == "forward":
            # forward kinematics of far-off members do not close (and cost 50 Newton steps each):
            # keep the box a few times around the linearised optimum z* = -U^T r0 of the start,
            # which the closed-form registration puts within the robot's errors
            U = J0 @ M
            r0 = problem.residuals(theta0)
            half_z = np.minimum(half_z, 3.0 * np.abs(U.T @ r0) + 3.0)
        lo, hi = -half_z, half_z
    else:
        M = None
        lo, hi = x0 - half_x, x0 + half_x
    npop = opts.population or 10 * D
    rng = np.random.default_rng(opts.seed)
    init = rng.uniform(lo, hi, size=(npop, D))
    init[0] = np.clip(0.0 if M is not None else x0, lo, hi)     # the start itself is a member
    cost_chunk = PopulationCost(fitter, theta0)
    evaluate = RowMap(cost_chunk, opts.workers, chunks=opts.chunks)

    def to_x(Z):
        return Z if M is None else x0 + Z @ M.T

    def cost(Zt):  # Zt: (D, S)
        return evaluate(to_x(np.atleast_2d(Zt.T)))

    gen = [0]
    t0 = time.perf_counter()
    # weighted cost -> the thesis' SS in m^2 (inverse objective: residuals are leg errors / sigma_leg)
    ss_scale = noise.leg ** 2 if (opts.stop_ss is not None and kind == "inverse") else None

    def callback(intermediate_result):
        gen[0] += 1
        f = float(intermediate_result.fun)
        if history is not None:
            history.append({"generation": gen[0], "cost": f, "seconds": time.perf_counter() - t0})
        if progress:
            progress(gen[0], opts.maxiter, f)
        if ss_scale is not None and f * ss_scale < opts.stop_ss:
            return True
        return opts.max_seconds is not None and time.perf_counter() - t0 > opts.max_seconds

    try:
        from scipy.optimize import differential_evolution   # imported on need (start-up)

        res = differential_evolution(cost, list(zip(lo, hi)), strategy=opts.strategy, mutation=opts.mutation,
                                     recombination=opts.recombination, maxiter=opts.maxiter, tol=opts.tol,
                                     atol=opts.atol, seed=opts.seed, init=init, polish=False, vectorized=True,
                                     updating="deferred", callback=callback)
    finally:
        evaluate.close()
    return fitter.full(to_x(res.x[None, :])[0], theta0), res
