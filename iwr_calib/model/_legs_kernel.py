"""The numba kernel of :func:`iwr_calib.model.fastkin.leg_lengths_population` (imported only when it wins).

Compiled once per signature and cached on disk (``cache=True``); the caller passes C-contiguous,
writable float64 arrays (and int64 codes), so one signature serves every call.
"""

import numba
import numpy as np

_njit = numba.njit(cache=True, fastmath=False)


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
                    a = (
                        tmp[i, 0] * A[p, leg, 0]
                        + tmp[i, 1] * A[p, leg, 1]
                        + tmp[i, 2] * A[p, leg, 2]
                        + tmp[i, 3]
                    )
                    b = (
                        T[n, i, 0] * B[p, leg, 0]
                        + T[n, i, 1] * B[p, leg, 1]
                        + T[n, i, 2] * B[p, leg, 2]
                        + T[n, i, 3]
                    )
                    d2 += (b - a) * (b - a)
                out[p, n, leg] = np.sqrt(d2) - leg_off[p, leg]
