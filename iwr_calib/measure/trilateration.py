"""Three-sphere intersections (trilateration) and the thesis' ZYX Euler angles (thesis eq. 44-62, 67).

The mirror rule (which of the two intersection points) is explained in :mod:`iwr_calib.measure.wires`.
Units are SI (m, rad)."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from iwr_calib.errors import DataError, InputError

__all__ = [
    "DEFAULT_INTERSECTION_TOL",
    "euler_zyx_to_matrix",
    "matrix_to_euler_zyx",
    "trilaterate",
    "trilaterate_thesis",
]

#: Default tolerance (m) by which the three spheres of a trilateration may miss each other before
#: the wire lengths are declared inconsistent (twice the Solidworks rounding of 0.005 mm).
DEFAULT_INTERSECTION_TOL = 1.0e-5

_MAX_LENGTH = 1.0e3  # m; longer "wire lengths" are rejected (and would overflow r**2 sums)


def _rows(mask: np.ndarray, limit: int = 8) -> str:
    idx = np.flatnonzero(np.asarray(mask).ravel())
    s = ", ".join(str(i) for i in idx[:limit])
    return s + (f", ... ({idx.size} in all)" if idx.size > limit else "")


def euler_zyx_to_matrix(angles: Any) -> np.ndarray:
    """Rotation ``R = Rz(phi) Ry(theta) Rx(psi)`` from ``angles = [phi, theta, psi]`` (..., 3), rad.

    This is the convention of the thesis' Table 12 (eq. 67).  Returns (..., 3, 3).
    """
    a = np.asarray(angles, dtype=float)
    if a.shape[-1:] != (3,):
        raise InputError(f"angles must have shape (..., 3), got {a.shape}")
    cf, sf = np.cos(a[..., 0]), np.sin(a[..., 0])
    ct, st = np.cos(a[..., 1]), np.sin(a[..., 1])
    cp, sp = np.cos(a[..., 2]), np.sin(a[..., 2])
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., 0, 0] = cf * ct
    R[..., 0, 1] = cf * st * sp - sf * cp
    R[..., 0, 2] = cf * st * cp + sf * sp
    R[..., 1, 0] = sf * ct
    R[..., 1, 1] = sf * st * sp + cf * cp
    R[..., 1, 2] = sf * st * cp - cf * sp
    R[..., 2, 0] = -st
    R[..., 2, 1] = ct * sp
    R[..., 2, 2] = ct * cp
    return R


def matrix_to_euler_zyx(R: Any) -> np.ndarray:
    """ZYX Euler angles ``[phi, theta, psi]`` (rad) of rotations (..., 3, 3), thesis eq. (67).

    ``phi = atan2(r21, r11)``, ``theta = atan2(-r31, r11 cos phi + r21 sin phi)`` and
    ``psi = atan2(r13 sin phi - r23 cos phi, -r12 sin phi + r22 cos phi)``; phi, psi in
    (-pi, pi], theta in [-pi/2, pi/2].  At theta = +-pi/2 phi is taken from (r21, r11) as
    printed, which is then arbitrary but finite.
    """
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise InputError(f"R must have shape (..., 3, 3), got {R.shape}")
    phi = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    c, s = np.cos(phi), np.sin(phi)
    theta = np.arctan2(-R[..., 2, 0], R[..., 0, 0] * c + R[..., 1, 0] * s)
    psi = np.arctan2(R[..., 0, 2] * s - R[..., 1, 2] * c, -R[..., 0, 1] * s + R[..., 1, 1] * c)
    return np.stack([phi, theta, psi], axis=-1)


# --------------------------------------------------------------------------------------------
# Forward model
# --------------------------------------------------------------------------------------------


def _trilaterate(centers: np.ndarray, radii: np.ndarray, side: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Core, no checks.  Returns points (..., 3), the miss (...,) in m (> 0 where the spheres do
    not meet, see :func:`trilaterate`) and a mask of degenerate (collinear) centres."""
    c1, c2, c3 = centers[..., 0, :], centers[..., 1, :], centers[..., 2, :]
    r1, r2, r3 = radii[..., 0], radii[..., 1], radii[..., 2]
    u = c2 - c1
    d = np.linalg.norm(u, axis=-1)
    scale = np.maximum(np.maximum(d, np.linalg.norm(c3 - c1, axis=-1)), 1e-300)
    ds = np.where(d > 0.0, d, 1.0)
    ex = u / ds[..., None]
    w3 = c3 - c1
    i = np.sum(ex * w3, axis=-1)
    vy = w3 - i[..., None] * ex
    j = np.linalg.norm(vy, axis=-1)
    degenerate = (d <= 1e-9 * scale) | (j <= 1e-9 * scale)
    js = np.where(degenerate, 1.0, j)
    ey = vy / js[..., None]
    ez = np.cross(ex, ey)
    x = (r1 * r1 - r2 * r2 + ds * ds) / (2.0 * ds)
    y = (r1 * r1 - r3 * r3 + i * i + j * j - 2.0 * i * x) / (2.0 * js)
    z2 = r1 * r1 - x * x - y * y
    # z2 < 0: the spheres do not meet.  The foot q = c1 + x ex + y ey has the same power -z2 with
    # respect to all three spheres and lies |q - ck| - rk = -z2 / (|q - ck| + rk) outside sphere
    # k; the largest of the three is the miss reported (it bounds the common growth of the radii
    # that would make the spheres meet).
    q_loc = np.stack([x, y], axis=-1)
    c_loc = np.stack([np.zeros_like(x), np.zeros_like(x), ds, np.zeros_like(x), i, j], axis=-1)
    rho_k = np.linalg.norm(q_loc[..., None, :] - c_loc.reshape(c_loc.shape[:-1] + (3, 2)), axis=-1)
    miss = np.where(z2 < 0.0, np.max(-z2[..., None] / (rho_k + radii + 1e-300), axis=-1), 0.0)
    z = np.sqrt(np.maximum(z2, 0.0)) * side
    p = c1 + x[..., None] * ex + y[..., None] * ey + z[..., None] * ez
    return p, miss, degenerate


def trilaterate(centers: Any, radii: Any, side: Any, tol: float = DEFAULT_INTERSECTION_TOL
                ) -> np.ndarray:
    """Intersection of three spheres, vectorized: centres (..., 3, 3) [m], radii (..., 3) [m].

    The spheres are intersected in a local orthonormal frame built on the centres
    (``ex`` along c1->c2, ``ey`` in the centre plane towards c3, ``ez = ex x ey``), so there is
    no singularity for any orientation of the centre plane (in particular z1 = z2 = z3); only
    collinear centres are degenerate.  ``side`` (+1/-1, scalar or (...,)) picks the mirror
    solution: the returned p has ``sign(det[c2-c1, c3-c1, p-c1]) = side`` (p on the side of
    ``(c2-c1) x (c3-c1)`` for +1).

    Rounding can make nearly tangent spheres miss each other slightly; misses up to ``tol``
    metres are clamped (the solution is put in the centre plane).  The miss is the distance by
    which the point of the centre plane with equal power to the three spheres lies outside the
    farthest of them, a bound on how much all radii would have to grow for the spheres to meet.
    Larger misses, collinear centres or non-finite input raise
    :class:`~iwr_calib.errors.DataError` naming the rows (flat indices of the leading dims).
    Returns (..., 3), m.
    """
    C = np.asarray(centers, dtype=float)
    r = np.asarray(radii, dtype=float)
    if C.shape[-2:] != (3, 3) or r.shape != C.shape[:-1]:
        raise InputError(f"centers must be (..., 3, 3) and radii (..., 3); got {C.shape} and {r.shape}")
    s = np.broadcast_to(np.asarray(side), C.shape[:-2])
    if not np.all(np.isin(s, (-1, 1))):
        raise InputError("side must be +1 or -1")
    bad = ~((np.abs(C) < _MAX_LENGTH).all(axis=(-1, -2)) & (r >= 0).all(axis=-1) & (r < _MAX_LENGTH).all(axis=-1))
    if np.any(bad):
        raise DataError(f"trilaterate: non-finite, negative or huge (>= {_MAX_LENGTH:g} m) centres/radii "
                        f"at row(s) {_rows(bad)}")
    p, miss, degenerate = _trilaterate(C, r, s.astype(float))
    if np.any(degenerate):
        raise DataError(f"trilaterate: sphere centres coincide or are collinear at row(s) {_rows(degenerate)}")
    if np.any(miss > tol):
        raise DataError(f"trilaterate: the spheres do not intersect at row(s) {_rows(miss > tol)} "
                        f"(miss up to {np.max(miss):.3g} m, tolerance {tol:.3g} m)")
    return p


def trilaterate_thesis(centers: Any, radii: Any, sign: int,
                       method: Literal["eq47", "eq55"]) -> np.ndarray:
    """The thesis' three-sphere intersection, as printed (a reference for :func:`trilaterate`).

    ``method="eq47"``: eq. (47)-(54), eliminating x and z and solving the quadratic (51) in y;
    ``sign`` picks ``y_+`` or ``y_-`` of eq. (52).  Singular when z1 = z3 or z2 = z3.
    ``method="eq55"``: eq. (55)-(62), eliminating x and y and solving the quadratic (59) in z;
    ``sign`` picks ``z_+`` or ``z_-`` of eq. (60).  Meant for z1 = z2 = z3 (P_e1).

    Two typos of the text are corrected: ``c23 = 2(z3 - z2)`` (printed ``2(z3 - y2)``) and
    ``a23 = 2(z2 - z3)`` (printed ``2(z2 - y3)``).  Centres (..., 3, 3), radii (..., 3), m;
    returns (..., 3).  Singular denominators or a negative discriminant raise DataError.
    """
    C = np.asarray(centers, dtype=float)
    r = np.asarray(radii, dtype=float)
    if C.shape[-2:] != (3, 3) or r.shape != C.shape[:-1]:
        raise InputError(f"centers must be (..., 3, 3) and radii (..., 3); got {C.shape} and {r.shape}")
    if sign not in (1, -1):
        raise InputError("sign must be +1 or -1")
    x1, y1, z1 = C[..., 0, 0], C[..., 0, 1], C[..., 0, 2]
    x2, y2, z2 = C[..., 1, 0], C[..., 1, 1], C[..., 1, 2]
    x3, y3, z3 = C[..., 2, 0], C[..., 2, 1], C[..., 2, 2]
    r1, r2, r3 = r[..., 0], r[..., 1], r[..., 2]
    n1, n2, n3 = x1**2 + y1**2 + z1**2, x2**2 + y2**2 + z2**2, x3**2 + y3**2 + z3**2
    with np.errstate(divide="ignore", invalid="ignore"):
        if method == "eq47":
            c11, c12, c13 = 2 * (x3 - x1), 2 * (y3 - y1), 2 * (z3 - z1)
            c21, c22, c23 = 2 * (x3 - x2), 2 * (y3 - y2), 2 * (z3 - z2)
            b1 = r1**2 - r3**2 - n1 + n3
            b2 = r2**2 - r3**2 - n2 + n3
            den = c11 * c23 - c21 * c13
            c1 = (c22 * c13 - c12 * c23) / den
            c2 = (b1 * c23 - b2 * c13) / den
            c3 = (-c11 * c1 - c12) / c13
            c4 = (b1 - c11 * c2) / c13
            a = c1**2 + c3**2 + 1
            b = 2 * c1 * (c2 - x1) - 2 * y1 + 2 * c3 * (c4 - z1)
            c = (c2 - x1) ** 2 + (c4 - z1) ** 2 + y1**2 - r1**2
            disc = b * b - 4 * a * c
            yy = (-b + sign * np.sqrt(disc)) / (2 * a)
            out = np.stack([c1 * yy + c2, yy, c3 * yy + c4], axis=-1)
        elif method == "eq55":
            a11, a12, a13 = 2 * (x1 - x2), 2 * (y1 - y2), 2 * (z1 - z2)
            a21, a22, a23 = 2 * (x2 - x3), 2 * (y2 - y3), 2 * (z2 - z3)
            t1 = r2**2 - r1**2 + n1 - n2
            t2 = r3**2 - r2**2 + n2 - n3
            den = a12 * a21 - a22 * a11
            a1 = (a23 * a11 - a13 * a21) / den
            a2 = (a21 * t1 - a11 * t2) / den
            a3 = (-a12 * a1 - a13) / a11
            a4 = (t1 - a12 * a2) / a11
            A = a3**2 + a1**2 + 1
            B = 2 * (a1 * a2 + a3 * a4 - a3 * x3 - a1 * y3 - z3)
            Cc = (a4 - x3) ** 2 + (a2 - y3) ** 2 + z3**2 - r3**2
            disc = B * B - 4 * A * Cc
            zz = (-B + sign * np.sqrt(disc)) / (2 * A)
            out = np.stack([a3 * zz + a4, a1 * zz + a2, zz], axis=-1)
        else:
            raise InputError(f"method must be 'eq47' or 'eq55', got {method!r}")
    bad = ~np.isfinite(out).all(axis=-1)
    if np.any(bad):
        raise DataError(f"trilaterate_thesis ({method}): singular or non-intersecting at row(s) {_rows(bad)}")
    return out


# --------------------------------------------------------------------------------------------
# Pose from wires
# --------------------------------------------------------------------------------------------
