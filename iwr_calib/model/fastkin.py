"""Compiled inverse kinematics for populations of geometries (numba), the hot path of DE and MCMC.

:func:`leg_lengths_population` computes exactly what :func:`iwr_calib.model.kinematics.leg_lengths`
computes for a population geometry (leading dimension P) and N measured poses, in one compiled
loop instead of a few dozen numpy calls on small 4x4 stacks -- the difference between minutes
and seconds for 200,000 MCMC samples or a DE run.  Tests check it against the numpy version to
round-off.  If numba is unavailable the numpy version is used.
"""

from __future__ import annotations

import functools

import numpy as np

from iwr_calib.model.geometry import Geometry

try:  # pragma: no cover - exercised when numba is installed (it is a dependency)
    import numba

    _njit = numba.njit(cache=True, fastmath=False)
except ImportError:  # pragma: no cover
    numba = None


if numba is not None:

    @_njit
    def _compose(out, A, B):
        for i in range(3):
            for j in range(4):
                s = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
                if j == 3:
                    s += A[i, 3]
                out[i, j] = s
        out[3, 0] = 0.0
        out[3, 1] = 0.0
        out[3, 2] = 0.0
        out[3, 3] = 1.0

    @_njit
    def _motion(out, kind, axis, value):
        for i in range(4):
            for j in range(4):
                out[i, j] = 1.0 if i == j else 0.0
        if kind == 0:  # prismatic
            out[axis, 3] = value
        else:
            c = np.cos(value)
            s = np.sin(value)
            a = (axis + 1) % 3
            b = (axis + 2) % 3
            out[a, a] = c
            out[a, b] = -s
            out[b, a] = s
            out[b, b] = c

    @_njit
    def _legs_kernel(base, placements, kinds, axes, offsets, tip, A, B, leg_off, q, T, out):
        P = base.shape[0]
        N = q.shape[0]
        cur = np.empty((4, 4))
        tmp = np.empty((4, 4))
        mot = np.empty((4, 4))
        for p in range(P):
            for n in range(N):
                for i in range(4):
                    for j in range(4):
                        cur[i, j] = base[p, i, j]
                for k in range(4):
                    _compose(tmp, cur, placements[p, k])
                    _motion(mot, kinds[k], axes[k], q[n, k] + offsets[p, k])
                    _compose(cur, tmp, mot)
                _compose(tmp, cur, tip[p])
                for leg in range(6):
                    d2 = 0.0
                    for i in range(3):
                        a = tmp[i, 0] * A[p, leg, 0] + tmp[i, 1] * A[p, leg, 1] + tmp[i, 2] * A[p, leg, 2] + tmp[i, 3]
                        b = (T[n, i, 0] * B[p, leg, 0] + T[n, i, 1] * B[p, leg, 1] + T[n, i, 2] * B[p, leg, 2]
                             + T[n, i, 3])
                        d2 += (b - a) * (b - a)
                    out[p, n, leg] = np.sqrt(d2) - leg_off[p, leg]


@functools.lru_cache(maxsize=64)
def _joint_codes(kinds: tuple, axis_names: tuple, axes_bytes: bytes):
    """Integer joint kinds and axis indices for the kernel (None: an axis other than +x/+y/+z)."""
    axes = np.frombuffer(axes_bytes).reshape(4, 3)
    idx = np.array([int(np.argmax(np.abs(a))) for a in axes], dtype=np.int64)
    if not np.array_equal(axes, np.eye(3)[idx]):
        return None, None
    return np.array([0 if k == "prismatic" else 1 for k in kinds], dtype=np.int64), idx


def _stacked(x: np.ndarray, nd: int, P: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return np.ascontiguousarray(np.broadcast_to(x, (P,) + x.shape[-nd:]) if x.ndim == nd else x)


def leg_lengths_population(geom: Geometry, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
    """Leg readings ``(P, N, 6)`` for a geometry population ``(P, ...)`` (or ``(N, 6)`` unstacked)."""
    from iwr_calib.model import kinematics as K

    single = np.ndim(geom.base) == 2
    if numba is None:
        return K.leg_lengths(geom, q, T_M_T)
    P = 1 if single else np.shape(geom.base)[0]
    kinds, axes = _joint_codes(geom.kinds, geom.axis_names, geom.axes.tobytes())
    if axes is None:
        return K.leg_lengths(geom, q, T_M_T)   # only +x/+y/+z joint axes are compiled
    q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
    out = np.empty((P, q.shape[0], 6))
    _legs_kernel(_stacked(geom.base, 2, P), _stacked(geom.placements, 3, P), kinds, axes,
                 _stacked(geom.joint_offsets, 1, P), _stacked(geom.tip, 2, P), _stacked(geom.A, 2, P),
                 _stacked(geom.B, 2, P), _stacked(geom.leg_offsets, 1, P), q,
                 np.ascontiguousarray(T_M_T, dtype=float), out)
    return out[0] if single else out
