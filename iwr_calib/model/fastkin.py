"""Compiled inverse kinematics for populations of geometries (numba), the hot path of DE and MCMC.

:func:`leg_lengths_population` computes exactly what :func:`iwr_calib.model.kinematics.leg_lengths`
computes for a population geometry (leading dimension P) and N measured poses, in one compiled
loop instead of a few dozen numpy calls on small 4x4 stacks -- the difference between minutes
and seconds for 200,000 MCMC samples or a DE run.  Tests check it against the numpy version to
round-off.  If numba is unavailable, or the call is too small for the compiled kernel to pay off
(:data:`MIN_COMPILED_WORK`), the numpy version is used; numba is imported only when needed.
"""

from __future__ import annotations

import functools

import numpy as np

from iwr_calib.model.geometry import Geometry

#: Below this many pose evaluations (population size x poses) in a call the numpy version is used:
#: importing numba and loading the compiled kernel (~0.4 s) would not pay off (a 60-pose LM fit
#: makes ~30 calls of 0.6 ms each with numpy).
MIN_COMPILED_WORK = 2000


@functools.lru_cache(maxsize=1)
def _kernel():
    """The compiled kernel, or None when numba is not installed (imported on first need)."""
    try:
        from iwr_calib.model._legs_kernel import _legs_kernel
    except ImportError:  # pragma: no cover - numba is a dependency
        return None
    return _legs_kernel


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
    return _writable(np.broadcast_to(x, (P,) + x.shape[-nd:]) if x.ndim == nd else x)


def _writable(x) -> np.ndarray:
    """C-contiguous, writable float64 (numba compiles read-only arrays as another signature)."""
    return np.require(x, dtype=float, requirements=("C", "W"))


def leg_lengths_population(geom: Geometry, q: np.ndarray, T_M_T: np.ndarray, engine: str = "auto") -> np.ndarray:
    """Leg readings ``(P, N, 6)`` for a geometry population ``(P, ...)`` (or ``(N, 6)`` unstacked), m.

    ``engine``: ``"auto"`` (the compiled kernel from :data:`MIN_COMPILED_WORK` pose evaluations on,
    numpy below), ``"numba"`` or ``"numpy"``.  Both give the same numbers to round-off.
    """
    from iwr_calib.model import kinematics as K

    if engine not in ("auto", "numba", "numpy"):
        raise ValueError(f"engine must be 'auto', 'numba' or 'numpy', got {engine!r}")
    single = np.ndim(geom.base) == 2
    P = 1 if single else np.shape(geom.base)[0]
    n_poses = int(np.shape(np.atleast_2d(q))[0])
    if engine == "numpy" or (engine == "auto" and P * n_poses < MIN_COMPILED_WORK) \
            or getattr(geom, "dh_errors", None) is not None:      # the first-order model: numpy (Eq. 29)
        return K.leg_lengths(geom, q, T_M_T)
    kernel = _kernel()
    if kernel is None:  # pragma: no cover
        return K.leg_lengths(geom, q, T_M_T)
    kinds, axes = _joint_codes(geom.kinds, geom.axis_names, geom.axes.tobytes())
    if axes is None:
        return K.leg_lengths(geom, q, T_M_T)   # only +x/+y/+z joint axes are compiled
    q = _writable(np.atleast_2d(q))
    out = np.empty((P, q.shape[0], 6))
    kernel(_stacked(geom.base, 2, P), _stacked(geom.placements, 3, P), kinds, axes,
           _stacked(geom.joint_offsets, 1, P), _stacked(geom.tip, 2, P), _stacked(geom.A, 2, P),
           _stacked(geom.B, 2, P), _stacked(geom.leg_offsets, 1, P), q, _writable(T_M_T), out)
    return out[0] if single else out
