"""ISO 9283 pose and distance characteristics: accuracy and repeatability (numpy only).

For one test position, commanded at ``c`` (m) and attained at ``p_j`` in cycles ``j = 1..n``:

* ``AP_p = |mean_j p_j - c|`` and its components ``AP_x, AP_y, AP_z = mean_j p_j - c``
  (pose accuracy, position);
* ``RP_l = mean_j l_j + 3 S_l`` with ``l_j = |p_j - mean_j p_j|`` and ``S_l`` their sample standard
  deviation (divisor n - 1) (pose repeatability, position).

Orientation, when the attained and commanded orientations ``R_j``, ``R_c`` are given: the angles
``(a_j, b_j, c_j)`` of cycle j are the components of the rotation vector
``log(R_c^T R_j)`` (rad): the rotation from the commanded to the attained orientation, about the
x, y, z axes of the commanded tool frame (the project's right-perturbation convention, as in
``validate``).  For the small deviations of a robot they equal, to first order, the differences of
ISO 9283's angles about x, y, z.  Then ``AP_a = mean_j a_j`` (so ``AP_a, AP_b, AP_c`` is the rotation
vector of ``R_c^T R_mean`` to second order) and ``RP_a = 3 S_a`` with ``S_a`` the sample standard
deviation (n - 1) of the ``a_j``; likewise b and c.

Distance between positions A and B (default P2 and P4), over the cycles that attained both:
``D_j = |p_A,j - p_B,j|``, ``D_c = |c_A - c_B|``; ``AD_p = mean_j D_j - D_c`` and ``RD_p = 3 S_D``
(``S_D`` the sample standard deviation of the ``D_j``); per axis ``AD_x = mean_j (x_A,j - x_B,j) -
(x_A,c - x_B,c)`` and ``RD_x = 3 S_Dx``.

Before any measurement, :func:`iwr_calib.metrology.iso_prediction.predict_figures` gives the same
figures expected from the calibration's uncertainty and a stated repeatability.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from iwr_calib.model import se3

__all__ = ["pose_characteristics", "distance_characteristics", "iso9283", "DEFAULT_PAIR", "ISO_CYCLES",
           "ORIENTATION_CONVENTION"]

#: The pair of positions whose distance ISO 9283 characterises by default.
DEFAULT_PAIR = (2, 4)
#: Cycles ISO 9283 asks for (pose characteristics).
ISO_CYCLES = 30
ORIENTATION_CONVENTION = ("a, b, c = components of the rotation vector log(R_c^T R_j) (rad): about the x, y, z axes "
                          "of the commanded tool frame; AP_a = mean(a_j), RP_a = 3 S_a (sample std, n - 1)")

def _std(x: np.ndarray) -> np.ndarray:
    """Sample standard deviation (divisor n - 1) along axis 0."""
    return np.std(x, axis=0, ddof=1)


def pose_characteristics(commanded: np.ndarray, attained: np.ndarray, commanded_R: np.ndarray | None = None,
                         attained_R: np.ndarray | None = None) -> dict:
    """ISO 9283 figures of one position (module docstring), SI (m, rad).

    ``commanded (3,)``, ``attained (n, 3)`` in one frame (n >= 2); ``commanded_R (3, 3)`` and
    ``attained_R (n, 3, 3)`` for the orientation figures.  Returns ``{"n_cycles", "commanded",
    "mean", "AP_p", "AP_x", "AP_y", "AP_z", "RP_l", "l_mean", "S_l"}`` (and ``AP_a/b/c``, ``RP_a/b/c``,
    ``S_a/b/c`` with orientations).
    """
    c = np.asarray(commanded, dtype=float).reshape(3)
    p = np.asarray(attained, dtype=float).reshape(-1, 3)
    n = len(p)
    if n < 2:
        raise ValueError(f"ISO 9283 repeatability needs at least 2 cycles, got {n}")
    mean = p.mean(axis=0)
    ap = mean - c
    dist = np.linalg.norm(p - mean, axis=1)           # l_j
    s_l = float(_std(dist))
    out = {"n_cycles": n, "commanded": c.tolist(), "mean": mean.tolist(), "AP_p": float(np.linalg.norm(ap)),
           "AP_x": float(ap[0]), "AP_y": float(ap[1]), "AP_z": float(ap[2]),
           "RP_l": float(dist.mean() + 3.0 * s_l), "l_mean": float(dist.mean()), "S_l": s_l}
    if commanded_R is not None and attained_R is not None:
        Rc = np.asarray(commanded_R, dtype=float).reshape(3, 3)
        R = np.asarray(attained_R, dtype=float).reshape(n, 3, 3)
        abc = se3.log3(np.einsum("ji,njk->nik", Rc, R))           # log(R_c^T R_j), (n, 3)
        m, s = abc.mean(axis=0), _std(abc)
        for k, name in enumerate("abc"):
            out[f"AP_{name}"] = float(m[k])
            out[f"RP_{name}"] = float(3.0 * s[k])
            out[f"S_{name}"] = float(s[k])
    return out


def distance_characteristics(commanded_A: np.ndarray, commanded_B: np.ndarray, attained_A: np.ndarray,
                             attained_B: np.ndarray) -> dict:
    """ISO 9283 distance accuracy and repeatability (module docstring) from cycle-paired ``(n, 3)`` arrays.

    Returns ``{"n_cycles", "D_c", "D_mean", "AD_p", "RD_p", "S_D", "AD_x", "AD_y", "AD_z", "RD_x",
    "RD_y", "RD_z"}`` (m).
    """
    cA, cB = (np.asarray(v, dtype=float).reshape(3) for v in (commanded_A, commanded_B))
    pA, pB = (np.asarray(v, dtype=float).reshape(-1, 3) for v in (attained_A, attained_B))
    if len(pA) != len(pB):
        raise ValueError(f"{len(pA)} and {len(pB)} cycles: the distance needs cycle-paired positions")
    if len(pA) < 2:
        raise ValueError(f"ISO 9283 distance repeatability needs at least 2 cycles, got {len(pA)}")
    Dv = pA - pB
    D = np.linalg.norm(Dv, axis=1)
    Dc_v = cA - cB
    Dc = float(np.linalg.norm(Dc_v))
    s_D = float(_std(D))
    ad = Dv.mean(axis=0) - Dc_v
    rd = 3.0 * _std(Dv)
    return {"n_cycles": len(D), "D_c": Dc, "D_mean": float(D.mean()), "AD_p": float(D.mean() - Dc),
            "RD_p": 3.0 * s_D, "S_D": s_D, "AD_x": float(ad[0]), "AD_y": float(ad[1]), "AD_z": float(ad[2]),
            "RD_x": float(rd[0]), "RD_y": float(rd[1]), "RD_z": float(rd[2])}


def iso9283(commanded: Mapping[int, tuple], attained: Mapping[int, tuple], pair: tuple[int, int] | None = DEFAULT_PAIR
            ) -> dict:
    """The figures of every position and of the distance of ``pair``.

    ``commanded``: ``{position: (c (3,), R_c (3, 3) or None)}``; ``attained``: ``{position: (cycles (n,),
    p (n, 3), R (n, 3, 3) or None)}`` (every attained position must be commanded).  The distance pairs
    the cycles that attained both positions; ``pair=None`` leaves it out.  Returns ``{"positions":
    {"1": {...}, ...}, "distance": {...} or None}`` (keys as text, positions in numeric order).
    """
    positions = {}
    for k in sorted(attained):
        cycles, p, R = attained[k]
        c, Rc = commanded[k]
        positions[str(k)] = pose_characteristics(c, p, Rc if R is not None else None, R if Rc is not None else None)
    distance = None
    if pair is not None:
        a, b = pair
        ca, pa, _ = attained[a]
        cb, pb, _ = attained[b]
        common, ia, ib = np.intersect1d(np.asarray(ca), np.asarray(cb), return_indices=True)
        distance = distance_characteristics(commanded[a][0], commanded[b][0], np.asarray(pa)[ia], np.asarray(pb)[ib])
        distance = {"pair": [int(a), int(b)], **distance}
    return {"positions": positions, "distance": distance}
