"""iwr-calib benchmark: our timings next to the thesis' figures (plain script; ``make bench``).

    .venv/bin/python benchmarks/run.py [--quick] [--only KEY[,KEY...]] [--list]
                                       [--blas-threads 1] [--budget-scale 1.0] [--out DIR]

Prints ONE table (thesis figure, ours, thesis/ours, target, peak memory) and writes it to
``benchmarks/results/results.json`` and ``benchmarks/results/results.md``.  Every row runs in
its own subprocess (``run.py --row KEY``) so its peak memory (``ru_maxrss``) is its own; each
child starts with ``OPENBLAS_NUM_THREADS`` etc. set to ``--blas-threads`` (default 1: threaded
BLAS on these small matrices is slower on 2 cores, see the ``lm_full_100_blas_threaded`` row,
which uses all CPUs).  Fast rows are medians of repeats; the DE and MCMC rows run once with
fixed seeds.  Full run ~8 min on 2 cores; ``--quick`` < 1 min (fewer repeats, 2-3 s DE budgets,
20k MCMC samples, slow rows skipped).  ``--only`` re-runs some rows and merges them into the
existing results.  See benchmarks/README.md for the definitions of the rows and targets.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
HOUR = 3600.0
BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")

# ----------------------------------------------------------------------------------------------
# thesis figures (Ch. 4.1 / 4.3; Matlab 7, Core 2 Duo E8500 3.16 GHz)
THESIS_DH54_15 = 8.05 * HOUR      # DE, dh54, 15 noise-free poses, to convergence (~1e-22)
THESIS_DH54_100 = 31.19 * HOUR    # same, 100 poses (not re-run here: the 15-pose case is the row)
THESIS_POE_25 = 7.3 * HOUR        # DE, poe60, 25 noisy poses, 6000 generations
THESIS_POE_100 = 29.0 * HOUR      # DE, poe60, 100 noisy poses, 6000 generations
THESIS_GENERATIONS = 6000

THESIS_SS_MM2 = 1e-22              # the thesis' noise-free convergence level, SS of eq. (30) in mm^2

# The DE setting this benchmark recommends (README "DE settings"): the thesis' strategy and
# F/CR with a small population, in a box that contains the LM optimum.  bound=40: the poe60 LM
# optimum lies up to ~28 units (1 unit = 1 mm, 1 mrad, or 1e-3 for the unitless twist
# components) from the nominal, outside the default +/-2 box.
RECOMMENDED = dict(strategy="randtobest1bin", mutation=0.75, recombination=0.95, population=100, bound=40.0)


# ============================================================================ child-side helpers
def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def _median_time(fn, repeats: int, inner: int = 1) -> dict:
    """Median wall time (s) of ``inner`` calls, per call, over ``repeats`` (after one warm-up)."""
    fn()
    per = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        per.append((time.perf_counter() - t0) / inner)
    return {"median": statistics.median(per), "min": min(per), "max": max(per), "repeats": repeats, "inner": inner}


_ROBOTS: dict = {}


def robot(name: str):
    from iwr_calib.model.robot import load_robot

    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


def patch_de_if_broken() -> str | None:
    """Make DE usable when ``identify.Fitter.full`` cannot take a population (returns a note).

    ``Fitter.full(x, base)`` writes ``x (P, k)`` into a copy of ``base (n,)``, which fails for a
    population; DE then raises "The map-like callable must be of the form f(func, iterable)".
    The benchmark replaces it, in its own process only, with a broadcasting copy (same values for
    a single vector) so the DE rows measure the rest of the library's DE as it is.
    """
    import numpy as np

    from iwr_calib.calibrate import identify as I

    class _Probe:
        idx = np.array([0, 1])

    try:
        out = I.Fitter.full(_Probe(), np.zeros((3, 2)), np.zeros(4))
        if np.shape(out) == (3, 4):
            return None
    except Exception:  # noqa: BLE001 - any failure means "broken for populations"
        pass

    def full(self, x, base):
        x = np.asarray(x, dtype=float)
        base = np.asarray(base, dtype=float)
        th = np.array(np.broadcast_to(base, x.shape[:-1] + base.shape), dtype=float)
        th[..., self.idx] = x
        return th

    I.Fitter.full = full
    return "identify.Fitter.full fails for a population (DE unusable as committed); patched in the benchmark process"


@dataclass
class DEProblem:
    """A simulated thesis experiment with its LM optimum and the DE targets (README definitions)."""

    key: str
    model: str
    n: int
    noisy: bool
    config: str = "thesis_dh"
    seed: int = 0
    exp: object = None
    cal: object = None          # LM calibration (reject_outliers=False): registered nominal, identifiable set
    em: object = None           # error model around cal.nominal
    obj: object = None          # inverse objective of the identification data
    f_lm: float = float("nan")
    f0: float = float("nan")
    lm_seconds: float = float("nan")
    target: float = float("nan")          # "at the LM optimum"
    target_thesis: float | None = None    # noise-free only: the thesis' SS <= 1e-22 mm^2, in our units
    n_identifiable: int = 0
    extra: dict = field(default_factory=dict)


def de_problem(model: str, n: int, noisy: bool, seed: int = 0) -> DEProblem:
    """Simulate the experiment (thesis errors), fit LM, and set the targets.

    Costs are DE's: the sum of squared weighted residuals (chi^2, residuals / 3 um).  Target:
    noisy data, within 1 % of the LM optimum; noise-free data (optimum ~ 0), the gap to the LM
    optimum closed to 1e-6 of the initial gap, ``f <= f_lm + 1e-6 (f0 - f_lm)`` with ``f0`` the
    cost of the nominal robot.
    """
    import numpy as np

    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.calibrate.objectives import LASER_TRACKER, Objective
    from iwr_calib.iwr.simulation import simulate

    p = DEProblem(key=f"{model}_{n}_{'noisy' if noisy else 'free'}", model=model, n=n, noisy=noisy, seed=seed)
    rb = robot(p.config)
    p.exp = simulate(rb, model=model, errors="thesis", n_identification=n, n_validation=1,
                     noise=LASER_TRACKER if noisy else None, seed=seed)
    t0 = time.perf_counter()
    p.cal = calibrate(rb, p.exp.identification, model=model, method="lm", reject_outliers=False)
    p.lm_seconds = time.perf_counter() - t0
    p.f_lm = float(p.cal.fit["chi2"])
    p.em = EM.make_error_model(model, p.cal.nominal, rb.config)
    p.obj = Objective(p.exp.identification, "inverse")
    r0 = p.obj.residuals(p.em.geometry(p.em.zero()))
    p.f0 = float(r0 @ r0)
    p.obj.residuals(p.em.geometry(np.zeros((2, p.em.n))))  # warm-up: compiled population kernels, caches
    idx = p.cal.identifiability.identifiable
    p.n_identifiable = len(idx)
    p.target = p.f_lm * 1.01 if noisy else p.f_lm + 1e-6 * (p.f0 - p.f_lm)
    if not noisy:
        sigma_mm = p.obj.noise.leg * 1e3
        p.target_thesis = max(THESIS_SS_MM2 / sigma_mm**2, p.f_lm * (1 + 1e-6))
    sc = p.em.scales()
    p.extra["lm_optimum_max_units"] = float(np.max(np.abs(p.cal.theta[idx] / sc[idx])))
    return p


class _Tracker:
    """DE progress callback: first generations/times at the targets; stop at ``stop_at`` or budget."""

    def __init__(self, p: DEProblem, budget: float, stop_at: float | None):
        self.p, self.budget, self.stop_at = p, budget, stop_at
        self.t0 = time.perf_counter()
        self.hit = None
        self.hit_thesis = None
        self.gens = 0

    def __call__(self, gen, maxiter, f):
        now = time.perf_counter() - self.t0
        self.gens = gen
        if self.hit is None and f <= self.p.target:
            self.hit = (gen, now)
        if self.p.target_thesis is not None and self.hit_thesis is None and f <= self.p.target_thesis:
            self.hit_thesis = (gen, now)
        if (self.stop_at is not None and f <= self.stop_at) or now > self.budget:
            raise StopIteration


def _de_result(p: DEProblem, tr: _Tracker, opts, wall: float, hist: list, f_final: float, method: str) -> dict:
    import numpy as np

    gen_times = np.diff([0.0] + [h["seconds"] for h in hist]) if hist else np.array([np.nan])
    f_de = float(hist[-1]["cost"]) if hist else float("nan")
    hit = tr.hit
    if hit is None and method == "de+lm" and f_final <= p.target:
        hit = (len(hist), wall)
    hit_th = tr.hit_thesis
    if hit_th is None and method == "de+lm" and p.target_thesis is not None and f_final <= p.target_thesis:
        hit_th = (len(hist), wall)
    return {"wall_s": wall, "generations": len(hist), "sec_per_generation": float(np.median(gen_times)),
            "f_de": f_de, "f_final": f_final, "f_lm": p.f_lm, "f0": p.f0, "target": p.target,
            "target_thesis": p.target_thesis, "f_de_over_lm": f_de / p.f_lm if p.f_lm > 0 else float("inf"),
            "reached": hit is not None, "time_to_target_s": None if hit is None else hit[1],
            "generations_to_target": None if hit is None else hit[0],
            "reached_thesis_level": None if p.target_thesis is None else hit_th is not None,
            "time_to_thesis_level_s": None if hit_th is None else hit_th[1],
            "generations_to_thesis_level": None if hit_th is None else hit_th[0], "budget_s": tr.budget,
            "population": opts.population or 10 * p.n_identifiable, "n_identifiable": p.n_identifiable,
            "strategy": opts.strategy, "mutation": opts.mutation, "recombination": opts.recombination,
            "bound": opts.bound, "lm_seconds": p.lm_seconds, "method": method, **p.extra}


def run_de(p: DEProblem, opts, method: str = "de", budget: float = 60.0, stop_at: float | None = None) -> dict:
    """One library DE (or DE+LM) calibration of ``p`` (``calibrate``), stopped at ``stop_at`` or ``budget`` s."""
    from iwr_calib.calibrate.identify import calibrate

    tr = _Tracker(p, budget, stop_at)
    cal = calibrate(robot(p.config), p.exp.identification, model=p.model, method=method, de=opts,
                    reject_outliers=False, progress=tr)
    wall = time.perf_counter() - tr.t0
    return _de_result(p, tr, opts, wall, cal.history, float(cal.fit["chi2"]), method)


def run_de_whitened(p: DEProblem, opts, budget: float = 60.0, stop_at: float | None = None) -> dict:
    """PROPOSAL (not in the library): the library's DE in Jacobian-whitened coordinates.

    Same cost, box, initialisation and scipy call as ``identify._de``, but DE searches ``z`` with
    ``x = V diag(1/s) z`` (``J0 = U diag(s) V^T``: the weighted-residual Jacobian on the
    identifiable parameters at the start point, which ``calibrate`` computes anyway for the
    identifiability analysis).  A unit step in any direction of ``z`` changes the linearised
    residuals by one sigma, so the long, thin valleys of the correlated parameters become round
    and DE's difference vectors fit them.  The z-box is the bounding box of the x-box's image.
    """
    import numpy as np
    from scipy.optimize import differential_evolution

    em, obj, idx = p.em, p.obj, np.asarray(p.cal.identifiability.identifiable)
    tr = _Tracker(p, budget, stop_at)
    theta0 = em.zero()
    J = obj.jacobian(em, theta0)[:, idx]
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    M = Vt.T / s                                            # x = M z
    half = np.abs(s[:, None] * Vt) @ (opts.bound * em.scales()[idx])
    lo, hi = -half, half
    D = len(idx)
    npop = opts.population or 10 * D
    init = np.random.default_rng(opts.seed).uniform(lo, hi, size=(npop, D))

    def cost(Zt):
        X = np.atleast_2d(Zt.T) @ M.T
        th = np.broadcast_to(theta0, X.shape[:-1] + theta0.shape).copy()
        th[..., idx] = X
        r = obj.residuals(em.geometry(th))
        return np.sum(r * r, axis=-1)

    hist = []

    def callback(intermediate_result):
        hist.append({"generation": len(hist) + 1, "cost": float(intermediate_result.fun),
                     "seconds": time.perf_counter() - tr.t0})
        tr(len(hist), opts.maxiter, float(intermediate_result.fun))

    res = differential_evolution(cost, list(zip(lo, hi)), strategy=opts.strategy, mutation=opts.mutation,
                                 recombination=opts.recombination, maxiter=opts.maxiter, tol=opts.tol,
                                 atol=opts.atol, seed=opts.seed, init=init, polish=False, vectorized=True,
                                 updating="deferred", callback=callback)
    wall = time.perf_counter() - tr.t0
    return _de_result(p, tr, opts, wall, hist, float(res.fun), "de (whitened)")


# ============================================================================ the rows
# Each row function takes ``quick`` and returns a dict with at least ``value`` (in ``unit``).

def _poses(n: int, config: str = "iwr", seed: int = 0):
    from iwr_calib.model.workspace import sample_configurations

    rb = robot(config)
    return sample_configurations(rb.geometry, rb.ranges, n, seed=seed)


def row_fk_single(quick):
    from iwr_calib.model import kinematics as K

    c = _poses(1)
    g = robot("iwr").geometry
    t = _median_time(lambda: K.tool_poses(g, c.q, c.legs), 5 if quick else 15, inner=20)
    return {"value": t["median"] * 1e6, "unit": "us/pose", "timing": t,
            "iterations": K.tool_poses(g, c.q, c.legs).iterations}


def row_fk_batch(quick):
    from iwr_calib.model import kinematics as K

    n = 1000
    c = _poses(n)
    g = robot("iwr").geometry
    t = _median_time(lambda: K.tool_poses(g, c.q, c.legs), 3 if quick else 9)
    res = K.tool_poses(g, c.q, c.legs)
    err = float(abs(res.T_M_T - c.T_M_T).max())
    return {"value": t["median"] / n * 1e6, "unit": "us/pose", "timing": t, "n_poses": n,
            "iterations": res.iterations, "max_abs_error_vs_sampled_pose": err}


def row_fk_closure(quick):
    from iwr_calib.model import closure as C

    n = 5 if quick else 20
    c = _poses(n)
    rd = c.readings()
    rb = robot("iwr")
    t = _median_time(lambda: [C.close_loops(rb, rd[k]) for k in range(n)], 3 if quick else 5)
    return {"value": t["median"] / n * 1e6, "unit": "us/pose", "timing": t, "n_poses": n}


def row_ik_batch(quick):
    from iwr_calib.model import kinematics as K

    n = 1000
    c = _poses(n)
    g = robot("iwr").geometry
    t = _median_time(lambda: K.leg_lengths(g, c.q, c.T_M_T), 5 if quick else 15, inner=5)
    return {"value": t["median"] / n * 1e6, "unit": "us/pose", "timing": t, "n_poses": n}


def _objective_row(kind, quick):
    from iwr_calib.calibrate.objectives import Objective
    from iwr_calib.iwr.simulation import simulate

    rb = robot("iwr")
    ex = simulate(rb, model="full", errors="random", n_identification=100, n_validation=1, seed=0)
    obj = Objective(ex.identification, kind)
    g = ex.true_geometry
    t = _median_time(lambda: obj.residuals(g), 5 if quick else 15, inner=3 if kind == "forward" else 10)
    tj = _median_time(lambda: obj.tangent_jacobian(g), 3 if quick else 7)
    return {"value": t["median"] * 1e3, "unit": "ms/eval", "timing": t, "n_poses": 100,
            "jacobian_ms": tj["median"] * 1e3, "m": obj.m}


def row_obj_inverse(quick):
    return _objective_row("inverse", quick)


def row_obj_forward(quick):
    return _objective_row("forward", quick)


def _lm(model, n, config, repeats, errors):
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.iwr.simulation import simulate

    rb = robot(config)
    ex = simulate(rb, model=model, errors=errors, n_identification=n, n_validation=1, seed=0)
    out = {}

    def once():
        out["cal"] = calibrate(rb, ex.identification, model=model, method="lm")

    t0 = time.perf_counter()
    once()
    first = time.perf_counter() - t0
    times = [first]
    for _ in range(repeats - 1):
        t0 = time.perf_counter()
        once()
        times.append(time.perf_counter() - t0)
    cal = out["cal"]
    return {"value": statistics.median(times), "unit": "s", "times": times, "n_poses": n, "model": model,
            "n_parameters": len(cal.parameters), "n_identifiable": len(cal.identifiability.identifiable),
            "function_evaluations": cal.fit["function_evaluations"], "chi2": cal.fit["chi2"],
            "dof": cal.fit["dof"], "config": config}


def _lm_full(n):
    def fn(quick):
        reps = 1 if n >= 1000 else (2 if quick else 5)
        return _lm("full", n, "iwr", reps, "random")
    return fn


def _lm_model(model):
    def fn(quick):
        return _lm(model, 100, "thesis_dh", 1 if quick else 3, "random" if model == "full" else "thesis")
    return fn


def _budget(quick, full_s, quick_s):
    scale = float(os.environ.get("IWR_BENCH_BUDGET_SCALE", "1"))
    return (quick_s if quick else full_s) * scale


def _de_row(model, n, noisy, which):
    """DE rows.  ``which``: thesis (DEOptions.thesis()), default (DEOptions()), recommended
    (DEOptions(**RECOMMENDED)), whitened (RECOMMENDED + the whitening proposal), de+lm."""
    def fn(quick):
        from iwr_calib.calibrate.identify import DEOptions

        note = patch_de_if_broken()
        p = de_problem(model, n, noisy)
        long_budget = _budget(quick, 60.0 if n >= 100 else 30.0, 3.0)
        if which == "thesis":
            opts = DEOptions.thesis()
            res = run_de(p, opts, "de", _budget(quick, 15.0, 2.0), stop_at=p.target)
            res["seconds_for_6000_generations"] = res["sec_per_generation"] * THESIS_GENERATIONS
            if res["reached"]:
                res["value"], res["value_kind"] = res["time_to_target_s"], "time to LM optimum"
            else:
                res["value"] = res["seconds_for_6000_generations"]
                res["value_kind"] = f"6000 generations, projected from {res['generations']}"
        elif which in ("default", "recommended"):
            opts = DEOptions() if which == "default" else DEOptions(**RECOMMENDED)
            res = run_de(p, opts, "de", long_budget, stop_at=p.target)
            res["value"] = res["time_to_target_s"] if res["reached"] else res["wall_s"]
            res["value_kind"] = ("time to LM optimum" if res["reached"] else
                                 f"stopped at maxiter={opts.maxiter}, optimum NOT reached"
                                 if res["generations"] >= opts.maxiter else "budget used, optimum NOT reached")
        elif which == "whitened":
            opts = DEOptions(**RECOMMENDED)
            stop = p.target if noisy else p.target_thesis
            res = run_de_whitened(p, opts, long_budget, stop_at=stop)
            if not noisy and res["reached_thesis_level"]:
                res["value"], res["value_kind"] = res["time_to_thesis_level_s"], "time to the thesis' 1e-22 mm^2"
            elif res["reached"]:
                res["value"], res["value_kind"] = res["time_to_target_s"], "time to LM optimum"
            else:
                res["value"], res["value_kind"] = res["wall_s"], "budget used, optimum NOT reached"
        elif which == "de+lm":
            gens = 10 if quick else 50
            opts = DEOptions(**{**RECOMMENDED, "maxiter": gens})
            res = run_de(p, opts, "de+lm", budget=_budget(quick, 120.0, 20.0), stop_at=None)
            res["value"] = res["wall_s"]
            res["value_kind"] = f"{gens} DE generations + LM (whole calibrate)"
        else:  # pragma: no cover
            raise ValueError(which)
        res["unit"] = "s"
        res["problem"] = p.key
        if note:
            res["patch"] = note
        return res
    return fn


class _ForkMap:
    """A map-like for ``DEOptions.workers``: a fork pool that never pickles the function.

    The function given to ``__call__`` is stored in a module global before the pool forks, so
    the children inherit it (the library's own ``workers=int`` path pickles a local closure).
    """

    def __init__(self, processes: int):
        self.processes, self.pool, self.func = processes, None, None

    def __call__(self, func, iterable):
        import multiprocessing as mp

        global _FORK_FUNC
        if self.pool is None or func is not self.func:
            self.close()
            _FORK_FUNC, self.func = func, func
            self.pool = mp.get_context("fork").Pool(self.processes)
        return self.pool.map(_fork_call, list(iterable))

    def close(self):
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
            self.pool = None


_FORK_FUNC = None


def _fork_call(x):
    return _FORK_FUNC(x)


def _busy(n: int = 2_000_000) -> int:
    s = 0
    for i in range(n):
        s += i
    return s


def parallel_capacity() -> float:
    """How many cores two processes get right now: time of 2 busy tasks serially / on a 2-process pool."""
    import multiprocessing as mp

    t0 = time.perf_counter()
    _busy()
    _busy()
    serial = time.perf_counter() - t0
    with mp.get_context("fork").Pool(2) as pool:
        pool.map(_busy, [10, 10])  # start-up outside the timing
        t0 = time.perf_counter()
        pool.map(_busy, [2_000_000, 2_000_000])
        par = time.perf_counter() - t0
    return serial / par


def row_de_workers(quick):
    """Per-generation time of DE (poe60, 100 noisy poses, default settings) vs ``workers``.

    Variants are interleaved over ``rounds`` and the best round is kept (the machine is shared);
    ``parallel_capacity`` (measured before and after) says how much of a second core was free.
    """
    from concurrent.futures import ThreadPoolExecutor

    from iwr_calib.calibrate.identify import DEOptions

    note = patch_de_if_broken()
    p = de_problem("poe60", 100 if not quick else 25, True)
    gens = 4 if quick else 10
    rounds = 1 if quick else 3
    cap_before = parallel_capacity()
    variants = [("1", lambda: 1), ("2 (int: library fork pool)", lambda: 2),
                ("fork map-like, no pickling (2 processes)", lambda: _ForkMap(2)),
                ("ThreadPoolExecutor(2).map", lambda: ThreadPoolExecutor(2))]
    out = {name: {"rounds": []} for name, _ in variants}
    for _ in range(rounds):
        for name, make in variants:
            w = make()
            opts = DEOptions(maxiter=gens, workers=w.map if isinstance(w, ThreadPoolExecutor) else w)
            try:
                r = run_de(p, opts, "de", budget=1e9)
                out[name]["rounds"].append(r["sec_per_generation"])
                out[name]["f_de"] = r["f_de"]
                out[name]["ok"] = True
            except Exception as e:  # noqa: BLE001 - report, do not hide
                out[name]["ok"] = False
                out[name]["error"] = f"{type(e).__name__}: {e}"[:300]
            finally:
                if isinstance(w, ThreadPoolExecutor):
                    w.shutdown()
                elif isinstance(w, _ForkMap):
                    w.close()
    cap_after = parallel_capacity()
    for v in out.values():
        if v.get("ok"):
            v["sec_per_generation"] = min(v["rounds"])
    base = out["1"]["sec_per_generation"]
    for v in out.values():
        if v.get("ok"):
            v["speedup"] = base / v["sec_per_generation"]
    res = {"value": base, "unit": "s/generation", "variants": out, "generations": gens, "rounds": rounds,
           "problem": p.key, "population": 10 * p.n_identifiable,
           "parallel_capacity_before": cap_before, "parallel_capacity_after": cap_after,
           "same_result_all_ok": len({round(v["f_de"], 6) for v in out.values() if v.get("ok")}) <= 1}
    if note:
        res["patch"] = note
    return res


def row_de_generation_scaling(quick):
    """DE generation time vs population (poe60, 100 noisy poses)."""
    from iwr_calib.calibrate.identify import DEOptions

    patch_de_if_broken()
    p = de_problem("poe60", 100, True)
    pops = (30, 120, 540) if quick else (30, 60, 120, 240, 540, 600)
    gens = 3 if quick else 6
    table = {}
    for P in pops:
        r = run_de(p, DEOptions(population=P, maxiter=gens), "de", budget=1e9)
        table[str(P)] = {"sec_per_generation": r["sec_per_generation"],
                         "us_per_member_pose": r["sec_per_generation"] / P / p.n * 1e6}
    return {"value": table[str(pops[-1])]["sec_per_generation"], "unit": "s/generation", "by_population": table,
            "n_poses": p.n, "problem": p.key}


def row_mcmc(quick):
    try:
        from iwr_calib.bayes import pipeline as bayes
    except Exception as e:  # noqa: BLE001 - the row says "not available"
        return {"value": None, "unit": "s", "available": False, "reason": f"{type(e).__name__}: {e}"[:200]}
    import inspect

    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.iwr.simulation import simulate

    rb = robot("thesis_dh")
    ex = simulate(rb, model="dh36", errors="thesis", n_identification=100, n_validation=1, seed=0)
    cal = calibrate(rb, ex.identification, model="dh36", method="lm")
    n_samples = 20_000 if quick else 200_000
    n_chains = inspect.signature(bayes.run_mcmc).parameters["n_chains"].default
    n_chains = n_chains if isinstance(n_chains, int) else 4
    t0 = time.perf_counter()
    out = bayes.run_mcmc(rb, ex.identification, cal, n_samples=n_samples, n_chains=n_chains, seed=0)
    wall = time.perf_counter() - t0
    res = {"value": wall, "unit": "s", "available": True, "n_samples": n_samples, "n_chains": n_chains,
           "n_parameters": len(cal.identifiability.identifiable)}
    post = getattr(out, "posterior", None)
    diag = post.get("diagnostics", {}) if isinstance(post, dict) else {}
    for k in ("acceptance_rate_mean", "max_rhat", "min_ess", "converged"):
        if k in diag:
            res[k] = diag[k]
    if isinstance(post, dict) and "seconds" in post:
        res["sampler_seconds"] = post["seconds"]
    return res


# ---------------------------------------------------------------------------- row table
@dataclass
class Row:
    key: str
    label: str
    fn: object
    thesis: str = "-"               # text shown in the table
    thesis_value: float | None = None  # same unit as ours, for the ratio
    target: float | None = None     # ours must be below this (same unit)
    group: str = "main"
    quick: bool = True              # run with --quick


ROWS = [
    Row("fk_single", "Hybrid FK, single pose (kinematics.tool_poses, N=1)", row_fk_single, "DE, minutes"),
    Row("fk_batch", "Hybrid FK, batched (N=1000), per pose", row_fk_batch, "DE, minutes", target=50.0),
    Row("fk_closure", "Hybrid FK, Pinocchio loop closure (closure.close_loops), per pose", row_fk_closure,
        quick=False),
    Row("ik_batch", "Hybrid IK, batched (N=1000), per pose (kinematics.leg_lengths)", row_ik_batch),
    Row("obj_inverse", "Objective, inverse (legs), 100 poses, one evaluation", row_obj_inverse),
    Row("obj_forward", "Objective, forward (poses), 100 poses, one evaluation", row_obj_forward),
    Row("lm_full_25", "LM calibration, full model, 25 poses (whole calibrate)", _lm_full(25)),
    Row("lm_full_100", "LM calibration, full model, 100 poses", _lm_full(100), target=2.0),
    Row("lm_full_1000", "LM calibration, full model, 1000 poses", _lm_full(1000), quick=False),
    Row("lm_full_100_blas_threaded", "LM, full, 100 poses, multi-threaded BLAS (all CPUs)", _lm_full(100),
        quick=False),
    # DE, dh54, 15 noise-free poses (thesis Ch. 4.1: 8.05 h to ~1e-22)
    Row("de_dh54_15_thesis", "DE thesis preset, dh54, 15 noise-free poses", _de_row("dh54", 15, False, "thesis"),
        "8.05 h (to 1e-22, gen. ?)", quick=False),
    Row("de_dh54_15_default", "DE default, dh54, 15 noise-free poses", _de_row("dh54", 15, False, "default"),
        "8.05 h", THESIS_DH54_15, quick=False),
    Row("de_dh54_15_recommended", "DE recommended, dh54, 15 noise-free poses",
        _de_row("dh54", 15, False, "recommended"), "8.05 h", THESIS_DH54_15, quick=False),
    Row("de_dh54_15_whitened", "DE recommended + whitening (proposal), dh54, 15 noise-free",
        _de_row("dh54", 15, False, "whitened"), "8.05 h", THESIS_DH54_15, quick=False),
    Row("de_dh54_15_delm", "DE+LM (50 gen.), dh54, 15 noise-free poses", _de_row("dh54", 15, False, "de+lm"),
        "8.05 h", THESIS_DH54_15, quick=False),
    # DE, poe60, 25 noisy poses (thesis Ch. 4.3: 7.3 h at generation 6000)
    Row("de_poe60_25_thesis", "DE thesis preset, poe60, 25 noisy poses", _de_row("poe60", 25, True, "thesis"),
        "7.3 h (6000 gen.)", THESIS_POE_25),
    Row("de_poe60_25_default", "DE default, poe60, 25 noisy poses", _de_row("poe60", 25, True, "default"),
        "7.3 h", THESIS_POE_25),
    Row("de_poe60_25_recommended", "DE recommended, poe60, 25 noisy poses",
        _de_row("poe60", 25, True, "recommended"), "7.3 h", THESIS_POE_25, quick=False),
    Row("de_poe60_25_whitened", "DE recommended + whitening (proposal), poe60, 25 noisy",
        _de_row("poe60", 25, True, "whitened"), "7.3 h", THESIS_POE_25),
    Row("de_poe60_25_delm", "DE+LM (50 gen.), poe60, 25 noisy poses", _de_row("poe60", 25, True, "de+lm"),
        "7.3 h", THESIS_POE_25),
    # DE, poe60, 100 noisy poses (thesis Ch. 4.3: 29 h at generation 6000); target < 60 s
    Row("de_poe60_100_thesis", "DE thesis preset, poe60, 100 noisy poses", _de_row("poe60", 100, True, "thesis"),
        "29 h (6000 gen.)", THESIS_POE_100, quick=False),
    Row("de_poe60_100_default", "DE default, poe60, 100 noisy poses", _de_row("poe60", 100, True, "default"),
        "29 h", THESIS_POE_100, target=60.0, quick=False),
    Row("de_poe60_100_recommended", "DE recommended, poe60, 100 noisy poses",
        _de_row("poe60", 100, True, "recommended"), "29 h", THESIS_POE_100, target=60.0, quick=False),
    Row("de_poe60_100_whitened", "DE recommended + whitening (proposal), poe60, 100 noisy",
        _de_row("poe60", 100, True, "whitened"), "29 h", THESIS_POE_100, target=60.0, quick=False),
    Row("de_poe60_100_delm", "DE+LM (50 gen.), poe60, 100 noisy poses", _de_row("poe60", 100, True, "de+lm"),
        "29 h", THESIS_POE_100, target=60.0, quick=False),
    Row("de_workers", "DE generation, poe60 100 noisy, default DE, workers=1", row_de_workers, quick=False),
    Row("mcmc_dh36_100", "MCMC 200k samples, dh36, 100 poses (bayes.run_mcmc)", row_mcmc, target=60.0),
    Row("scale_lm_dh36", "LM, dh36, 100 poses", _lm_model("dh36"), group="scaling", quick=False),
    Row("scale_lm_dh54", "LM, dh54, 100 poses", _lm_model("dh54"), group="scaling", quick=False),
    Row("scale_lm_poe60", "LM, poe60, 100 poses", _lm_model("poe60"), group="scaling", quick=False),
    Row("scale_lm_full", "LM, full, 100 poses (thesis_dh robot)", _lm_model("full"), group="scaling", quick=False),
    Row("scale_de_population", "DE generation time vs population (poe60, 100 noisy)", row_de_generation_scaling,
        group="scaling", quick=False),
]
BY_KEY = {r.key: r for r in ROWS}


# ============================================================================ parent side
def child_main(key: str, quick: bool) -> int:
    """Run one row in this (fresh) process and print its JSON on the last stdout line."""
    import importlib

    import numpy  # noqa: F401  - import cost and memory outside the row
    import pinocchio  # noqa: F401

    import iwr_calib.calibrate.identify  # noqa: F401

    for mod in ("iwr_calib.model.fastkin", "iwr_calib.bayes.pipeline"):  # optional modules (numba, samplers)
        try:
            importlib.import_module(mod)
        except Exception:  # noqa: BLE001
            pass
    for cfg in ("iwr", "thesis_dh"):
        robot(cfg)
    row = BY_KEY[key]
    base = _rss_mb()
    t0 = time.perf_counter()
    try:
        res = row.fn(quick)
        res["ok"] = True
    except Exception as e:  # noqa: BLE001 - the table shows it
        import traceback

        res = {"ok": False, "value": None, "error": f"{type(e).__name__}: {e}"[:400],
               "traceback": traceback.format_exc()[-2000:]}
    res["row_seconds"] = time.perf_counter() - t0
    res["peak_rss_mb"] = _rss_mb()
    res["baseline_rss_mb"] = base
    res["blas_threads"] = {v: os.environ.get(v) for v in BLAS_VARS}
    print("\n" + json.dumps(res, default=_json_default))
    return 0


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    return str(o)


def run_child(key: str, quick: bool, blas_threads: str, budget_scale: float, timeout: float) -> dict:
    env = dict(os.environ)
    if key == "lm_full_100_blas_threaded":
        for v in BLAS_VARS:
            env[v] = str(os.cpu_count() or 2)
    elif blas_threads != "env":
        for v in BLAS_VARS:
            env[v] = blas_threads
    env["IWR_BENCH_BUDGET_SCALE"] = str(budget_scale)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--row", key] + (["--quick"] if quick else [])
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=str(ROOT))
    except subprocess.TimeoutExpired:
        return {"ok": False, "value": None, "error": f"timeout after {timeout:.0f} s"}
    res = None
    for line in reversed(p.stdout.strip().splitlines()):
        if line.startswith("{"):
            try:
                res = json.loads(line)
                break
            except json.JSONDecodeError:
                pass
    if res is None:
        res = {"ok": False, "value": None, "error": f"child exited {p.returncode}: {p.stderr.strip()[-600:]}"}
    res["process_seconds"] = time.perf_counter() - t0
    res["measured_at"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    res["load_average_before"] = load0
    res["load_average_after"] = os.getloadavg()[0]
    return res


def _fmt(v, unit):
    if v is None:
        return "-"
    if unit == "s" and v >= HOUR:
        return f"{v / HOUR:.2f} h"
    if unit == "s" and v >= 600:
        return f"{v / 60:.1f} min"
    if abs(v) >= 100:
        return f"{v:,.0f} {unit}"
    if abs(v) >= 1:
        return f"{v:.2f} {unit}"
    return f"{v:.3g} {unit}"


def _met(row: Row, res: dict) -> str:
    v = res.get("value")
    if row.target is None or v is None or not res.get("ok"):
        return "-"
    return "yes" if (v < row.target and res.get("reached", True)) else "NO"


def _ratio(row: Row, res: dict) -> str:
    v = res.get("value")
    if row.thesis_value is None or not v or not res.get("ok"):
        return "-"
    if not res.get("reached", True) and not str(res.get("value_kind", "")).startswith("6000 generations"):
        return "not reached"    # our run did not get to the LM optimum: no like-for-like time
    r = row.thesis_value / v
    return f"{r:,.0f}x" if r >= 10 else f"{r:.1f}x"


def _g(x, fmt=".3g"):
    return "-" if x is None else format(x, fmt)


def _note(row: Row, res: dict) -> str:
    if not res.get("ok", False):
        return "FAILED: " + res.get("error", "?")
    if row.key == "mcmc_dh36_100":
        if not res.get("available", True):
            return "not available (" + res.get("reason", "") + ")"
        return (f"{res['n_samples']:,} samples, {res['n_chains']} chains, {res['n_parameters']} parameters; "
                f"acceptance {_g(res.get('acceptance_rate_mean'))}, max R-hat {_g(res.get('max_rhat'), '.4g')}, "
                f"min ESS {_g(res.get('min_ess'), '.0f')}")
    k = row.key
    if k.startswith("fk_batch"):
        return f"{res.get('iterations')} Newton iterations"
    if k.startswith("obj_"):
        return f"its Jacobian (m x 82): {res['jacobian_ms']:.2f} ms"
    if k.startswith("lm_") or k.startswith("scale_lm"):
        s = (f"{res['n_identifiable']}/{res['n_parameters']} identifiable, {res['function_evaluations']} fev, "
             f"chi2/dof {res['chi2'] / max(res['dof'], 1):.3g}")
        if k == "lm_full_100_blas_threaded":
            s += f"; BLAS threads {res.get('blas_threads', {}).get('OPENBLAS_NUM_THREADS')}"
        return s
    if k.startswith("de_") and k != "de_workers":
        s = (f"{res['value_kind']}; {res['generations']} gen. x {res['sec_per_generation'] * 1e3:.1f} ms "
             f"(NP={res['population']}, {res['strategy']}, bound {_bound(res['bound'])}); ")
        if k.endswith("_delm") and res.get("target_thesis") is None:
            s += f"cost after DE/LM opt. {res['f_de_over_lm']:.3g}, final/LM opt. {res['f_final'] / res['f_lm']:.6f}"
        elif k.endswith("_delm"):
            s += (f"final cost {res['f_final']:.2g} (LM alone {res['f_lm']:.2g}; thesis level "
                  f"{res['target_thesis']:.2g}: {'reached' if res.get('reached_thesis_level') else 'NOT reached'})")
        else:
            s += f"best cost/LM opt. {res['f_de_over_lm']:.3g}"
            if res["reached"] and res.get("time_to_target_s") is not None and res["value_kind"] != "time to LM optimum":
                s += f"; LM optimum (1e-6 gap) at {res['time_to_target_s']:.1f} s"
            if not res["reached"] and "maxiter" not in res["value_kind"]:
                s += f"; NOT at the LM optimum after {res['budget_s']:.0f} s"
            if res.get("target_thesis") is not None and k.endswith("_whitened") and not res.get("reached_thesis_level"):
                s += "; thesis level 1e-22 mm^2 not reached"
        if k.endswith("_thesis"):
            s += f"; 6000 gen. = {res['seconds_for_6000_generations'] / 60:.1f} min"
        if "patch" in res:
            s += " [DE patched, see JSON]"
        return s
    if k == "de_workers":
        parts = []
        for name, v in res["variants"].items():
            parts.append(f"{name}: " + (f"{v['sec_per_generation'] * 1e3:.1f} ms ({v['speedup']:.2f}x)" if v.get("ok")
                                        else "FAILS (" + v["error"][:70] + ")"))
        return (f"NP={res['population']}, free cores for 2 processes {res['parallel_capacity_before']:.2f}/"
                f"{res['parallel_capacity_after']:.2f} (before/after): " + "; ".join(parts)
                + ("; same DE result in all" if res.get("same_result_all_ok") else "; RESULTS DIFFER"))
    if k == "scale_de_population":
        return ", ".join(f"NP={P}: {v['sec_per_generation'] * 1e3:.1f} ms" for P, v in res["by_population"].items())
    return ""


def _scaling_tables(results) -> list[tuple[str, list[str], list[list[str]]]]:
    """Small scaling tables (title, header, rows) from the rows' results."""
    out = []
    lm_n = [(n, results.get(f"lm_full_{n}")) for n in (25, 100, 1000)]
    lm_n = [(n, r) for n, r in lm_n if r and r.get("ok")]
    if lm_n:
        out.append(("LM calibration time vs number of poses (full model, iwr robot)",
                    ["poses", "residuals", "seconds", "s per pose"],
                    [[str(n), str(6 * n), f"{r['value']:.3f}", f"{r['value'] / n * 1e3:.2f} ms"] for n, r in lm_n]))
    lm_p = [(m, results.get(f"scale_lm_{m}")) for m in ("dh36", "dh54", "poe60", "full")]
    lm_p = [(m, r) for m, r in lm_p if r and r.get("ok")]
    if lm_p:
        out.append(("LM calibration time vs number of parameters (100 poses, thesis_dh robot)",
                    ["model", "parameters", "identifiable", "seconds", "function evaluations"],
                    [[m, str(r["n_parameters"]), str(r["n_identifiable"]), f"{r['value']:.3f}",
                      str(r["function_evaluations"])] for m, r in lm_p]))
    de = results.get("scale_de_population")
    if de and de.get("ok"):
        out.append((f"DE generation time vs population (poe60, {de['n_poses']} noisy poses, default strategy)",
                    ["population", "s per generation", "us per member-pose"],
                    [[P, f"{v['sec_per_generation']:.4f}", f"{v['us_per_member_pose']:.2f}"]
                     for P, v in de["by_population"].items()]))
    return out


def _bound(b) -> str:
    """A DE box as printed: a number (scale units) or the name of a box (``DEOptions.thesis()``: 'thesis')."""
    return b if isinstance(b, str) else f"{b:g}"


def render(rows, results, meta) -> tuple[str, str]:
    head = ["Benchmark", "Thesis", "Ours", "Thesis/ours", "Target", "Met", "Peak RSS MB (+row)", "Notes"]
    lines = []
    for r in rows:
        if r.group != "main":
            continue
        res = results[r.key]
        unit = res.get("unit", "")
        v = res.get("value")
        tgt = "-" if r.target is None else f"< {_fmt(r.target, unit)}"
        mem = (f"{res['peak_rss_mb']:.0f} (+{res['peak_rss_mb'] - res['baseline_rss_mb']:.0f})"
               if "peak_rss_mb" in res else "-")
        ours = "FAILED" if not res.get("ok") else ("n/a" if v is None else _fmt(v, unit))
        lines.append([r.label, r.thesis, ours, _ratio(r, res), tgt, _met(r, res), mem, _note(r, res)])
    scal = _scaling_tables(results)
    # plain text: the notes go on their own line under each row (they are long)
    widths = [max([len(head[i])] + [len(l[i]) for l in lines]) for i in range(len(head) - 1)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    txt = [fmt.format(*head[:-1]), "-" * (sum(widths) + 2 * (len(widths) - 1))]
    for l in lines:
        txt.append(fmt.format(*l[:-1]))
        if l[-1]:
            txt.append("    " + l[-1])
    for title, h, rr in scal:
        w = [max([len(h[i])] + [len(x[i]) for x in rr]) for i in range(len(h))]
        f = "  ".join(f"{{:>{x}}}" for x in w)
        txt += ["", title, f.format(*h)] + [f.format(*x) for x in rr]
    md = ["# iwr-calib benchmark results", "", meta["summary"], "",
          "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    md += ["| " + " | ".join(x.replace("|", "/") for x in l) + " |" for l in lines]
    for title, h, rr in scal:
        md += ["", f"**{title}**", "", "| " + " | ".join(h) + " |", "|" + "---:|" * len(h)]
        md += ["| " + " | ".join(x) + " |" for x in rr]
    return "\n".join(txt), "\n".join(md) + "\n"


FINDINGS_BEGIN = "<!-- findings: generated by `benchmarks/run.py --findings` from results/results.json -->"
FINDINGS_END = "<!-- end of findings -->"


def findings(payload: dict) -> str:
    """The block ``benchmarks/README.md`` quotes, rendered from a ``results.json`` payload (``--findings``)."""
    m = payload["meta"]
    lines = [FINDINGS_BEGIN, "", f"Run of {m['date']} ({m['mode']}, {m['total_seconds']:.0f} s, commit "
             f"{m['git']['commit']}; 1-min load average during the rows "
             f"{min(r['load_average_before'] for r in payload['rows']):.1f}-"
             f"{max(r['load_average_before'] for r in payload['rows']):.1f} on {m['cpu_count']} CPUs).", "",
             "| row | thesis | ours | thesis/ours | target | met |", "|---|---|---|---|---|---|"]
    for r in payload["rows"]:
        if r.get("group") != "main":
            continue
        unit = r.get("unit", "")
        ours = "FAILED" if not r.get("ok") else _fmt(r.get("value"), unit)
        tgt = "-" if r.get("target") is None else f"< {_fmt(r['target'], unit)}"
        lines.append(f"| {r['label']} | {r['thesis']} | {ours} | {r['thesis_over_ours']} | {tgt} | {r['met']} |")
    return "\n".join(lines + ["", FINDINGS_END])


def _git_state() -> dict:
    def git(*a):
        try:
            return subprocess.run(["git", *a], cwd=str(ROOT), capture_output=True, text=True, timeout=10).stdout.strip()
        except Exception:  # noqa: BLE001
            return None
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": git("rev-parse", "--short", "HEAD"),
            "modified_files": [line[3:] for line in (status or "").splitlines()]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="< 1 minute: fewer repeats, short DE budgets, 20k MCMC")
    ap.add_argument("--only", default=None, help="comma-separated row keys (see --list)")
    ap.add_argument("--list", action="store_true", help="list the row keys and exit")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads in each row's process, or 'env' (default 1)")
    ap.add_argument("--budget-scale", type=float, default=1.0, help="multiply the DE time budgets")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--findings", action="store_true",
                    help="print the findings block of benchmarks/README.md from OUT/results.json and exit")
    ap.add_argument("--row", default=None, help=argparse.SUPPRESS)  # child mode
    args = ap.parse_args(argv)
    if args.findings:
        print(findings(json.loads((args.out / "results.json").read_text())))
        return 0
    if args.row:
        return child_main(args.row, args.quick)
    if args.list:
        for r in ROWS:
            print(f"{r.key:<28s} {r.label}")
        return 0
    keys = args.only.split(",") if args.only else [r.key for r in ROWS if r.quick or not args.quick]
    unknown = [k for k in keys if k not in BY_KEY]
    if unknown:
        ap.error(f"unknown rows {unknown}; see --list")
    rows = [BY_KEY[k] for k in keys]
    t_start = time.perf_counter()
    print(f"iwr-calib benchmark ({'quick' if args.quick else 'full'}): {len(rows)} rows, one subprocess each, "
          f"BLAS threads {args.blas_threads}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}", flush=True)
    if args.quick:
        print("  --quick: fewer repeats, 2-3 s DE budgets, 20,000 MCMC samples; the slow rows are skipped", flush=True)
    results = {}
    for r in rows:
        res = run_child(r.key, args.quick, args.blas_threads, args.budget_scale, timeout=900)
        results[r.key] = res
        shown = ("FAILED" if not res.get("ok") else "n/a" if res.get("value") is None
                 else _fmt(res.get("value"), res.get("unit", "")))
        print(f"  {r.key:<28s} {shown:>14s}  ({res.get('process_seconds', 0):.1f} s, load "
              f"{res.get('load_average_before', 0):.1f})" + ("" if res.get("ok") else f"  {res.get('error', '')[:160]}"),
              flush=True)
    total = time.perf_counter() - t_start
    merged_from = None
    if args.only and (args.out / "results.json").exists():  # partial run: update those rows only
        try:
            old = json.loads((args.out / "results.json").read_text())
            old_rows = {r["key"]: r for r in old.get("rows", []) if r.get("key") in BY_KEY}
            for k, v in old_rows.items():
                if k not in results:
                    results[k] = v
            merged_from = old.get("meta", {}).get("rows_merged_from_run_of") or old.get("meta", {}).get("date")
            rows = [r for r in ROWS if r.key in results]
        except (json.JSONDecodeError, KeyError):
            pass
    import numpy
    import scipy

    try:
        import pinocchio
        pin_version = pinocchio.__version__
    except Exception:  # noqa: BLE001
        pin_version = None
    meta = {"mode": "quick" if args.quick else "full", "total_seconds": total, "cpu_count": os.cpu_count(),
            "blas_threads": args.blas_threads, "budget_scale": args.budget_scale,
            "python": sys.version.split()[0], "numpy": numpy.__version__, "scipy": scipy.__version__,
            "pinocchio": pin_version, "machine": platform.machine(), "platform": platform.platform(),
            "load_average_end": os.getloadavg(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "git": _git_state(), "rows_merged_from_run_of": merged_from,
            "thesis_machine": "Matlab 7.0, Intel Core 2 Duo E8500 3.16 GHz, 3.25 GB RAM"}
    loads = [r.get("load_average_before") for r in results.values() if r.get("load_average_before") is not None]
    meta["summary"] = (
        f"{meta['date']}, {meta['mode']} run, {total:.0f} s total"
        + (f" (rows {args.only} re-run; others from {merged_from})" if merged_from else "")
        + f"; commit {meta['git']['commit']}"
        + (f" + {len(meta['git']['modified_files'])} modified files" if meta["git"]["modified_files"] else "")
        + f"; {platform.machine()}, {os.cpu_count()} CPUs, 1-min load average "
        + (f"{min(loads):.1f}-{max(loads):.1f} during the rows" if loads else "n/a")
        + f"; Python {meta['python']}, numpy {meta['numpy']}, scipy {meta['scipy']}, pinocchio {pin_version}; "
        f"BLAS threads per row: {args.blas_threads}. Thesis: {meta['thesis_machine']}. Thesis/ours = speed-up "
        "for the same work (the LM optimum, or the thesis' 6000 generations); 'not reached': our run did not get to "
        "the LM optimum within its budget. "
        "Peak RSS = ru_maxrss of the row's own process (+row: above that process after imports and robot loading).")
    txt, md = render(rows, results, meta)
    print()
    print(txt)
    print(f"\n{meta['summary']}")
    args.out.mkdir(parents=True, exist_ok=True)
    payload = {"meta": meta, "rows": []}
    for r in rows:
        item = {**results[r.key], "key": r.key, "label": r.label, "group": r.group, "thesis": r.thesis,
                "thesis_value_s": r.thesis_value, "target": r.target, "met": _met(r, results[r.key]),
                "thesis_over_ours": _ratio(r, results[r.key])}
        if item.get("ok"):
            item.pop("traceback", None)
        payload["rows"].append(item)
    (args.out / "results.json").write_text(json.dumps(payload, indent=2, default=str) + "\n")
    (args.out / "results.md").write_text(md)
    print(f"wrote {args.out / 'results.json'} and {args.out / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
