"""Gaussian priors on serial-robot parameters (MAP) and their scale chosen by cross-validation.

Real data carry unmodelled errors (compliance, backlash, marker wobble): with 20-30 poses a
complete model over-fits.  A prior ``theta_i ~ N(0, (scale * s_i)^2)`` on the joint parameters
shrinks the fit towards the nominal robot.  Default ``s_i`` (physical units, per joint):

* joint placement translations ``tx, ty, tz``: 1 mm;
* joint placement rotations ``rx, ry, rz``: 1 mrad (0.057 deg);
* joint offsets: 1 mrad (revolute/continuous), 1 mm (prismatic).

The base (where the tracker stood) and the targets (where the markers are mounted) get no prior.
:func:`cross_validate_prior` picks one ``scale`` on a grid by K-fold cross-validation of the pooled
held-out position error (``inf`` = no prior, plain least squares, is always a candidate); every
candidate is a full nonlinear fit per fold.

:func:`cross_validate_prior_groups` (the serial default, ``--prior cv``) picks one scale per group
(:data:`PRIOR_GROUPS`: placement translations, placement rotations, joint offsets) by coordinate
descent on the grid :data:`GROUP_SCALES`.  Its folds are refitted *linearised* at a MAP fit of
all the data (scale 1): one solve of the normal equations per fold and candidate, so trying a few
dozen candidates costs about one extra nonlinear fit.  A prior is kept only when it lowers the
cross-validated rms by at least :data:`MIN_GAIN` (1 %) against no prior: on clean data the
choice is no prior and the result is the plain least-squares fit on the identifiable set.
"""

from __future__ import annotations

import time

import numpy as np

from iwr_calib.serial.calibration import calibrate_serial, model_parameters
from iwr_calib.serial.robot import SerialRobot

#: Default prior standard deviations (SI): placement translation (m), rotation (rad), offset.
PRIOR_TRANSLATION = 1e-3
PRIOR_ROTATION = 1e-3
PRIOR_OFFSET_REVOLUTE = 1e-3
PRIOR_OFFSET_PRISMATIC = 1e-3
#: Candidate scales of the cross-validation (inf: no prior).
SCALES = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0, np.inf)
#: Prior groups of :func:`cross_validate_prior_groups` (one scale each).
PRIOR_GROUPS = ("translation", "rotation", "offset")
#: Candidate scales per group (0.01: held near nominal, 10 um / 10 urad; inf: no prior).
GROUP_SCALES = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, np.inf)
#: A prior must lower the cross-validated position rms by this fraction against no prior.
MIN_GAIN = 0.01


def default_prior_std(robot: SerialRobot, scale: float = 1.0) -> np.ndarray:
    """Prior std per parameter ``(n_parameters,)`` in SI, ``inf`` for base and targets."""
    s = np.full(robot.n_parameters, np.inf)
    for i, p in enumerate(robot.parameters):
        if p.element not in robot.joint_names:
            continue
        if p.kind == "offset":
            kind = robot.kinds[robot.joint_names.index(p.element)]
            s[i] = PRIOR_OFFSET_PRISMATIC if kind == "prismatic" else PRIOR_OFFSET_REVOLUTE
        else:
            s[i] = PRIOR_ROTATION if p.axis.startswith("r") else PRIOR_TRANSLATION
    return s * scale


def prior_group(robot: SerialRobot, i: int) -> str | None:
    """Group (:data:`PRIOR_GROUPS`) of parameter ``i`` of ``robot``; None for base and targets."""
    p = robot.parameters[i]
    if p.element not in robot.joint_names:
        return None
    if p.kind == "offset":
        return "offset"
    return "rotation" if p.axis.startswith("r") else "translation"


def grouped_prior_std(robot: SerialRobot, scales: dict) -> np.ndarray:
    """Prior std per parameter (SI, ``inf`` = none): the default std times the scale of its group.

    ``scales``: ``{group: scale}`` over :data:`PRIOR_GROUPS` (``inf`` = no prior on that group).
    """
    s1 = default_prior_std(robot, 1.0)
    out = np.full(robot.n_parameters, np.inf)
    for i in range(robot.n_parameters):
        g = prior_group(robot, i)
        if g is not None:
            out[i] = s1[i] * float(scales[g])
    return out


def heldout_position_errors(robot: SerialRobot, cal, q, p_targets) -> np.ndarray:
    """Position error norms (m) of every seen target of held-out poses ``(n_seen,)``."""
    T = robot.target_poses(q, model=cal.model)
    e = np.linalg.norm(T[..., :3, 3] - np.asarray(p_targets), axis=2)
    return e[np.isfinite(e)]


def cross_validate_prior(robot: SerialRobot, q, p_targets, R_targets=None, *, scales=SCALES, folds: int = 5,
                         seed: int = 0, extra_std=None, **kw) -> dict:
    """K-fold cross-validation of the prior scale: ``{"scale", "rms_m" per scale, "folds"}``.

    ``kw`` go to :func:`calibrate_serial` (noise, model, reject_outliers...); ``extra_std``: fixed
    prior std (e.g. of targets) combined with every candidate.  Returns the scale
    with the smallest pooled held-out position rms (``inf``: no prior).
    """
    q = np.asarray(q, dtype=float)
    n = len(q)
    folds = int(min(max(folds, 2), n))
    order = np.random.default_rng(seed).permutation(n)
    parts = np.array_split(order, folds)
    results = {}
    for s in scales:
        errs = []
        for test in parts:
            train = np.setdiff1d(order, test)
            prior = None if not np.isfinite(s) else default_prior_std(robot, s)
            if extra_std is not None and np.isfinite(extra_std).any():
                prior = np.minimum(extra_std, np.inf if prior is None else prior)
            cal = calibrate_serial(robot, q[train], p_targets=p_targets[train],
                                   R_targets=None if R_targets is None else R_targets[train], prior_std=prior, **kw)
            errs.append(heldout_position_errors(robot, cal, q[test], p_targets[test]))
        e = np.concatenate(errs)
        results[float(s)] = float(np.sqrt(np.mean(e ** 2)))
    best = min(results, key=lambda k: (results[k], -k))
    return {"scale": best, "rms_m": {("inf" if not np.isfinite(k) else repr(k)): v for k, v in results.items()},
            "folds": folds, "seed": seed}


def _combine(prior: np.ndarray | None, extra_std) -> np.ndarray | None:
    if extra_std is not None and np.isfinite(extra_std).any():
        return np.minimum(extra_std, np.inf if prior is None else prior)
    return prior


def cross_validate_prior_groups(robot: SerialRobot, q, p_targets, R_targets=None, *, scales=GROUP_SCALES,
                                folds: int = 5, seed: int = 0, extra_std=None, min_gain: float = MIN_GAIN,
                                **kw) -> dict:
    """Per-group prior scales by linearised K-fold cross-validation of the held-out position error.

    ``kw`` go to :func:`calibrate_serial` (noise, model, reject_outliers, fixed); ``extra_std``:
    fixed prior std (SI, e.g. of targets) combined with every candidate.  The folds are refitted
    linearised at the MAP fit of all poses with scale 1 (its outliers excluded): per fold and
    candidate, the Gauss-Newton step with the prior rows from that point (parameters held by the
    fit's error model stay held; directions without data nor prior take the minimum-norm step).
    Search: the common scale on ``scales``, then two sweeps of coordinate descent per group.
    Returns ``{"scales": {group: scale}, "scale": the common scale or None when the groups
    differ, "rms_m_chosen": held-out position rms of the choice (m), "rms_m_none", "rms_m":
    {common scale: rms} (keys as :func:`cross_validate_prior`'s), "candidates", "folds", "seed",
    "min_gain", "method", "seconds"}`` (``inf``: no prior).
    """
    t0 = time.perf_counter()
    from iwr_calib.serial.objective import SerialObjective

    q = np.asarray(q, dtype=float)
    p_targets = np.asarray(p_targets, dtype=float)
    one = {g: 1.0 for g in PRIOR_GROUPS}
    lin = calibrate_serial(robot, q, p_targets=p_targets, R_targets=R_targets,
                           prior_std=_combine(grouped_prior_std(robot, one), extra_std), **kw)
    keep = np.setdiff1d(np.arange(len(q)), [o["index"] for o in lin.outliers])
    obj = SerialObjective(robot, q[keep], noise=lin.noise, base=lin.base_registered, p_targets=p_targets[keep],
                          R_targets=None if R_targets is None else np.asarray(R_targets)[keep])
    active = model_parameters(robot, kw.get("model", "full"))
    fixed = kw.get("fixed")
    if fixed is not None and len(fixed):
        active = np.setdiff1d(active, np.asarray(fixed, dtype=int))
    theta = lin.theta[active]
    r = obj.residuals(lin.theta)
    J = obj.jacobian(lin.theta)[:, active]
    norms = np.linalg.norm(J, axis=0)
    D = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)    # column scaling
    Js = J * D
    n = len(keep)
    k = int(min(max(folds, 2), n))
    order = np.random.default_rng(seed).permutation(n)
    parts = np.array_split(order, k)
    A_all, b_all = Js.T @ Js, Js.T @ r
    fold_rows = [np.isin(obj.row_of, test) for test in parts]
    fold_ne = [(Js[te].T @ Js[te], Js[te].T @ r[te]) for te in fold_rows]
    pos = ~obj.is_rotation & obj.observed
    s1 = default_prior_std(robot, 1.0)[active]
    group = np.array([prior_group(robot, int(i)) or "" for i in active])
    extra = None if extra_std is None else np.asarray(extra_std, dtype=float)[active]

    def rms(sc: tuple) -> float:
        std = np.full(len(active), np.inf)
        for g, v in zip(PRIOR_GROUPS, sc):
            std[group == g] = s1[group == g] * v
        if extra is not None:
            std = np.minimum(std, extra)
        w = np.where(np.isfinite(std), 1.0 / std, 0.0)
        wd = w * D
        sq = []
        for te, (A_te, b_te) in zip(fold_rows, fold_ne):
            H = A_all - A_te + np.diag(wd ** 2)
            g_ = b_all - b_te + wd * (w * theta)
            ev, V = np.linalg.eigh(H)
            inv = np.where(ev > 1e-14 * max(ev.max(), 1e-300), 1.0 / np.where(ev > 0, ev, 1.0), 0.0)
            z = -(V @ (inv * (V.T @ g_)))
            rt = r[te] + Js[te] @ z
            e = rt[pos[te]].reshape(-1, 3) * lin.noise.position
            sq.append(np.sum(e ** 2, axis=1))
        return float(np.sqrt(np.mean(np.concatenate(sq))))

    cache: dict = {}

    def f(sc: tuple) -> tuple:
        if sc not in cache:
            cache[sc] = rms(sc)
        return cache[sc], -sum(min(v, 1e9) for v in sc)       # ties: the weaker prior

    best = min(((s,) * len(PRIOR_GROUPS) for s in scales), key=f)
    for _ in range(2):
        for j in range(len(PRIOR_GROUPS)):
            best = min((best[:j] + (s,) + best[j + 1:] for s in scales), key=f)
    none = (np.inf,) * len(PRIOR_GROUPS)
    f(none)
    if not cache[best] <= (1.0 - min_gain) * cache[none]:
        best = none
    key = lambda v: "inf" if not np.isfinite(v) else repr(float(v))  # noqa: E731
    return {"scales": dict(zip(PRIOR_GROUPS, best)), "scale": best[0] if len(set(best)) == 1 else None,
            "rms_m_chosen": cache[best], "rms_m_none": cache[none],
            "rms_m": {key(s): cache[(s,) * len(PRIOR_GROUPS)] for s in scales},
            "candidates": len(cache), "folds": k, "seed": seed, "min_gain": min_gain,
            "method": "linearised at the MAP fit of all poses (scale 1), coordinate descent per group",
            "seconds": time.perf_counter() - t0}


def _json_scale(v: float) -> float | None:
    return None if not np.isfinite(v) else float(v)


def choose_prior(robot: SerialRobot, q, p_targets, R_targets=None, *, prior="cv", extra_std=None, seed: int = 0,
                 **kw) -> tuple[np.ndarray | None, dict | None]:
    """The prior std of ``--prior`` and its CAL.json record: ``(prior_std or None, prior dict or None)``.

    ``prior``: ``"cv"`` (the serial default: per-group scales by
    :func:`cross_validate_prior_groups`), ``None``/``"none"`` (no prior on the joint parameters)
    or a positive common scale of the default std.  ``extra_std``: target priors (SI) kept in
    every case.  The record (CAL.json ``prior``): ``scale`` (the common scale, null when the
    groups differ or no prior is used), ``scales`` ({group: scale or null}), ``selected_by``
    ("cross-validation" | "user"), ``cv_rms_m`` (cross-validated held-out position rms, m),
    ``std`` (per parameter name, SI), ``cross_validation`` (the search, or null).
    """
    if prior is None or prior == "none":
        return _combine(None, extra_std), None
    if prior == "cv":
        cv = cross_validate_prior_groups(robot, q, p_targets, R_targets, extra_std=extra_std, seed=seed, **kw)
        sc = cv["scales"]
        record = dict(cv, scales={g: _json_scale(v) for g, v in sc.items()})
        info = {"selected_by": "cross-validation", "cv_rms_m": cv["rms_m_chosen"], "cross_validation": record}
    else:
        sc = {g: float(prior) for g in PRIOR_GROUPS}
        info = {"selected_by": "user", "cv_rms_m": None, "cross_validation": None}
    values = set(sc.values())
    info["scale"] = _json_scale(values.pop()) if len(values) == 1 else None
    info["scales"] = {g: _json_scale(v) for g, v in sc.items()}
    grouped = grouped_prior_std(robot, sc)
    std = _combine(grouped if np.isfinite(grouped).any() else None, extra_std)
    info["std"] = {} if std is None else {p.name: float(s) for p, s in zip(robot.parameters, std) if np.isfinite(s)}
    return std, info
