"""ISO 9283 figures predicted before any measurement: from the calibration's uncertainty and a repeatability.

Numpy only.  The model of a test of ``n`` cycles (the definitions are :mod:`iwr_calib.metrology.iso9283`):
cycle j attains position k at ``c_k + e_k + r_kj`` (m, in M), where

* ``e_k`` is the calibrated robot's error at position k: the true robot minus the calibrated model's
  prediction at the plan's readings, the same in every cycle.  Before the test it is unknown; the
  calibration's parameter covariance gives its distribution to first order, jointly for all
  positions: ``e = (e_1..e_K) ~ N(0, S)``, ``S (K, 3, K, 3)`` with ``S[k, :, l, :]`` the
  cross-covariance of positions k and l (``RobotFamily.prediction_joint_covariance``).  Two
  positions share the parameters' errors, so their errors are correlated: the distance figures
  need the cross-covariance, not only each position's own;
* ``r_kj ~ N(0, sigma^2 I)`` is the repeatability: ``sigma`` (m) the per-axis standard deviation of
  repeated attained positions (independent between cycles and positions; whatever scatters from
  cycle to cycle, the measuring instrument's noise included).  Orientations likewise with a
  rotation vector ``N(0, sigma_rot^2 I)`` (rad) and the calibration's rotation covariance.

Then, with ``C_k = S_kk + sigma^2 / n I`` the covariance of ``e_k + mean_j r_kj`` (the attained mean
minus the commanded position):

* ``AP_p = |e_k + mean_j r_kj|`` is a random figure: the norm of a zero-mean Gaussian of covariance
  ``C_k``.  Its mean :func:`expected_norm` (exact up to a 1-D quadrature) is ``AP_p``, its 95 %
  quantile :func:`norm_quantile` (seeded Monte Carlo of :data:`QUANTILE_SAMPLES` draws, relative
  standard error about 1e-3) is ``AP_p_95``; ``AP_p_rms = sqrt(trace C_k)``.  A signed component
  (``AP_x``: ``N(0, C_k,xx)``) has the expected magnitude ``s sqrt(2/pi)`` (``AP_x``) and the 95 %
  quantile ``1.95996 s`` of its magnitude (``AP_x_95``); its expected signed value is 0;
* ``l_j = |r_kj - mean_i r_ki|`` is ``sigma sqrt(1 - 1/n)`` times a chi variable with 3 degrees of
  freedom (mean ``2 sqrt(2/pi)``, standard deviation ``sqrt(3 - 8/pi)``): ``RP_l = mean(l) + 3 std(l) =
  sigma sqrt(1 - 1/n) (2 sqrt(2/pi) + 3 sqrt(3 - 8/pi))``, about 3.56 sigma for n = 30 (the population
  value; the sample figure over 30 cycles is about 0.6 % smaller on average);
* distance of the pair (A, B), to first order in the errors along ``u = (c_A - c_B) / |c_A - c_B|``:
  ``AD_p ~ N(0, s^2)`` with ``s^2 = u^T (S_AA + S_BB - S_AB - S_BA) u + 2 sigma^2 / n`` (``AD_p`` its
  expected magnitude ``s sqrt(2/pi)``, ``AD_p_95 = 1.95996 s``, ``AD_p_std = s``; the second-order
  bias ``E|d_perp|^2 / (2 D_c)`` is below 1e-9 m for errors of tens of micrometres over 0.1 m and is
  left out); ``RD_p = 3 S_D`` with ``S_D = sqrt(2) sigma`` (the cycle scatter of ``D_j``: ``u^T (r_A -
  r_B)``); per axis ``AD_x`` from ``(S_AA + S_BB - S_AB - S_BA)_xx + 2 sigma^2 / n`` and ``RD_x = 3 sqrt(2)
  sigma``;
* orientation (with ``sigma_rot``): ``RP_a = 3 sigma_rot``; with the rotation covariance ``W_k`` (rad^2, in
  the tool frame) also ``AP_a`` (expected magnitude of ``N(0, W_k,aa + sigma_rot^2 / n)``) and ``AP_a_95``.

A datasheet's repeatability is usually a stated RP_l: :func:`repeatability_sigma` gives sigma back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from iwr_calib.metrology.iso9283 import DEFAULT_PAIR, ISO_CYCLES

__all__ = ["expected_norm", "norm_quantile", "chi3_mean", "chi3_std", "chi3_rp_factor", "repeatability_sigma",
           "predict_figures", "QUANTILE_SAMPLES", "Z95", "MODEL"]

#: Draws of the Monte Carlo behind :func:`norm_quantile`.
QUANTILE_SAMPLES = 1 << 20
#: 95 % quantile of |N(0, 1)| (the two-sided 97.5 % point of the standard normal).
Z95 = 1.959963984540054
#: The model in words (written into a prediction's ``assumptions``).
MODEL = ("cycle j attains position k at c_k + e_k + r_kj: e ~ N(0, S) the calibrated robot's error, the same in every "
         "cycle, S the joint covariance of the predicted positions from the calibration's parameter covariance (first "
         "order); r_kj ~ N(0, sigma^2 I) the repeatability, independent between cycles and positions")

_CHI3_MEAN = 2.0 * math.sqrt(2.0 / math.pi)           # mean of a chi distribution with 3 degrees of freedom
_CHI3_STD = math.sqrt(3.0 - 8.0 / math.pi)            # its standard deviation
_HALF_NORMAL = math.sqrt(2.0 / math.pi)               # E|N(0, 1)|


def chi3_mean(sigma: float = 1.0) -> float:
    """``E|x|`` (m) for ``x ~ N(0, sigma^2 I)`` in 3-D: ``2 sigma sqrt(2/pi)``."""
    return _CHI3_MEAN * float(sigma)


def chi3_std(sigma: float = 1.0) -> float:
    """The standard deviation of ``|x|`` (m) for ``x ~ N(0, sigma^2 I)`` in 3-D: ``sigma sqrt(3 - 8/pi)``."""
    return _CHI3_STD * float(sigma)


def expected_norm(C: np.ndarray) -> float:
    """``E|x|`` (m) for ``x ~ N(0, C)`` in 3-D, exact up to a 1-D quadrature:

    ``E|x| = 1 / (2 sqrt(pi)) * int_0^inf (1 - prod_i (1 + 2 t lambda_i)^(-1/2)) t^(-3/2) dt``
    (from ``r = 1 / (2 sqrt(pi)) int (1 - exp(-t r^2)) t^(-3/2) dt`` and the Gaussian's moment generating
    function; ``lambda_i`` the eigenvalues of C), by the trapezoidal rule in ``log t`` (step 0.02 over
    ``|log t| <= 60``; the integrand is analytic and decays exponentially at both ends, so the error is
    far below 1e-10 relative).
    """
    lam = np.clip(np.linalg.eigvalsh(np.asarray(C, dtype=float).reshape(3, 3)), 0.0, None)
    top = float(lam.max())
    if top <= 0:
        return 0.0
    h = 0.02
    s = np.arange(-60.0, 60.0 + h / 2, h)
    t = np.exp(s)
    one_minus = -np.expm1(-0.5 * np.sum(np.log1p(2.0 * t[:, None] * (lam / top)[None, :]), axis=1))
    return math.sqrt(top) * float(np.sum(one_minus * np.exp(-0.5 * s)) * h) / (2.0 * math.sqrt(math.pi))


def norm_quantile(C: np.ndarray, p: float = 0.95, *, samples: int = QUANTILE_SAMPLES, seed: int = 0) -> float:
    """The ``p`` quantile of ``|x|`` (m) for ``x ~ N(0, C)`` in 3-D, by a seeded Monte Carlo.

    ``|x|^2 = sum_i lambda_i z_i^2`` (``lambda_i`` the eigenvalues of C, ``z ~ N(0, I)``): ``samples`` draws
    of z from ``numpy.random.default_rng(seed)``, the empirical quantile of the sums.  With the default
    2^20 draws the relative standard error at p = 0.95 is about 1e-3 (the isotropic case, whose exact
    value is ``sqrt(chi2_3(0.95)) sigma = 2.7955 sigma``, checks it in tests/test_iso_predict.py); the same
    seed gives the same number.
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p!r}")
    lam = np.clip(np.linalg.eigvalsh(np.asarray(C, dtype=float).reshape(3, 3)), 0.0, None)
    if lam.max() <= 0:
        return 0.0
    z = np.random.default_rng(seed).standard_normal((int(samples), 3))
    return float(math.sqrt(np.quantile((z * z) @ lam, p)))


def chi3_rp_factor(n_cycles: int) -> float:
    """``RP_l / sigma`` of a repeatability sigma (m, per axis, isotropic) over ``n_cycles`` cycles:
    ``l_j`` is ``sigma sqrt(1 - 1/n)`` times a chi variable with 3 degrees of freedom, so
    ``mean(l) + 3 std(l) = sigma sqrt(1 - 1/n) (2 sqrt(2/pi) + 3 sqrt(3 - 8/pi))`` (about 3.56 sigma for n = 30)."""
    if n_cycles < 2:
        raise ValueError("n_cycles must be at least 2")
    return math.sqrt(1.0 - 1.0 / n_cycles) * (_CHI3_MEAN + 3.0 * _CHI3_STD)


def repeatability_sigma(rp_l: float, n_cycles: int = ISO_CYCLES) -> float:
    """The per-axis repeatability sigma (m) of a stated RP_l (m, e.g. a datasheet's "repeatability")."""
    return float(rp_l) / chi3_rp_factor(n_cycles)


def _signed(s2: float, key: str) -> dict:
    """A signed zero-mean Gaussian figure of variance ``s2``: its expected magnitude and 95 % quantile."""
    s = math.sqrt(max(float(s2), 0.0))
    return {key: s * _HALF_NORMAL, f"{key}_95": Z95 * s}


def _check_sigma(value, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be a finite value >= 0, got {value!r}")
    return v


def predict_figures(commanded: Mapping[int, np.ndarray], covariance: np.ndarray, repeatability: float, *,
                    repeatability_rot: float | None = None, rotation_covariances: Mapping[int, np.ndarray] | None = None,
                    n_cycles: int = ISO_CYCLES, pair: tuple[int, int] | None = DEFAULT_PAIR,
                    samples: int = QUANTILE_SAMPLES, seed: int = 0) -> dict:
    """The ISO 9283 figures expected before any measurement (module docstring), SI (m, rad).

    ``commanded``: ``{position: c (3,)}`` (m, in M); ``covariance (K, 3, K, 3)``: the joint covariance (m^2)
    of the calibrated robot's errors at the positions in numeric order (``sorted(commanded)``);
    ``repeatability``: sigma (m per axis); ``repeatability_rot``: sigma_rot (rad per axis) for the
    orientation figures, with ``rotation_covariances`` ``{position: (3, 3)}`` (rad^2, in the tool frame)
    also their accuracy.  ``pair``: the distance's positions (None or not commanded: no distance).
    Returns ``{"positions": {"1": {...}, ...}, "distance": {...} or None, "model": {...}}`` with the keys
    of ISO.json (``AP_p``, ``AP_x..``, ``RP_l``, ...) plus ``<key>_95`` quantiles (module docstring).
    """
    sigma = _check_sigma(repeatability, "repeatability")
    sigma_rot = None if repeatability_rot is None else _check_sigma(repeatability_rot, "repeatability_rot")
    labels = sorted(int(k) for k in commanded)
    K = len(labels)
    S = np.asarray(covariance, dtype=float)
    if S.shape != (K, 3, K, 3):
        raise ValueError(f"covariance must be ({K}, 3, {K}, 3) for {K} positions, got {S.shape}")
    at = {k: i for i, k in enumerate(labels)}
    shrink = math.sqrt(1.0 - 1.0 / n_cycles)
    rp = chi3_rp_factor(n_cycles) * sigma
    positions = {}
    for k in labels:
        Sk = S[at[k], :, at[k], :]
        C = Sk + (sigma ** 2 / n_cycles) * np.eye(3)
        f: dict = {"n_cycles": int(n_cycles), "commanded": np.asarray(commanded[k], dtype=float).reshape(3).tolist(),
                   "covariance": Sk.tolist(), "AP_p": expected_norm(C),
                   "AP_p_95": norm_quantile(C, 0.95, samples=samples, seed=seed),
                   "AP_p_rms": float(math.sqrt(max(float(np.trace(C)), 0.0)))}
        for i, axis in enumerate("xyz"):
            f.update(_signed(C[i, i], f"AP_{axis}"))
        f.update({"RP_l": rp, "l_mean": shrink * chi3_mean(sigma), "S_l": shrink * chi3_std(sigma)})
        if sigma_rot is not None:
            W = None if rotation_covariances is None else rotation_covariances.get(k)
            for i, name in enumerate("abc"):
                if W is not None:
                    f.update(_signed(float(np.asarray(W)[i, i]) + sigma_rot ** 2 / n_cycles, f"AP_{name}"))
                f[f"RP_{name}"] = 3.0 * sigma_rot
                f[f"S_{name}"] = sigma_rot
        positions[str(k)] = f
    distance = None
    if pair is not None and pair[0] in at and pair[1] in at:
        a, b = pair
        ia, ib = at[a], at[b]
        d = np.asarray(commanded[a], dtype=float).reshape(3) - np.asarray(commanded[b], dtype=float).reshape(3)
        Dc = float(np.linalg.norm(d))
        u = d / Dc
        V = S[ia, :, ia, :] + S[ib, :, ib, :] - S[ia, :, ib, :] - S[ib, :, ia, :]
        s2 = float(u @ V @ u) + 2.0 * sigma ** 2 / n_cycles
        distance = {"pair": [int(a), int(b)], "n_cycles": int(n_cycles), "D_c": Dc, **_signed(s2, "AD_p"),
                    "AD_p_std": math.sqrt(max(s2, 0.0)), "RD_p": 3.0 * math.sqrt(2.0) * sigma,
                    "S_D": math.sqrt(2.0) * sigma}
        for i, axis in enumerate("xyz"):
            distance.update(_signed(V[i, i] + 2.0 * sigma ** 2 / n_cycles, f"AD_{axis}"))
            distance[f"RD_{axis}"] = 3.0 * math.sqrt(2.0) * sigma
    return {"positions": positions, "distance": distance,
            "model": {"text": MODEL, "repeatability_m": sigma, "repeatability_rad": sigma_rot,
                      "n_cycles": int(n_cycles), "quantile_samples": int(samples), "quantile_seed": int(seed)}}
