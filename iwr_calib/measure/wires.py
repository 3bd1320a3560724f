"""The 3-2-1 wire-based pose measurement system (thesis Ch. 5.1-5.3, eq. 44-67, Tables 10-12).

Six wires run from points ``P_w1..P_w6`` fixed in the wire frame {w} (the measurement frame ``M``
of the package) to three points ``P_e1..P_e3`` fixed in the tool frame ``T``.  In the thesis
setup three wires (r1, r2, r3) meet at ``P_e1``, two (r4, r5) at ``P_e2`` and one (r6) ends at
``P_e3``, so the pose follows from three consecutive trilaterations (three-sphere intersections):

1. ``P_e1`` from the spheres about ``P_w1, P_w2, P_w3`` with radii ``r1, r2, r3``;
2. ``P_e2`` from ``P_w4, P_w5, P_e1`` with ``r4, r5`` and the rigid edge ``|P_e1 P_e2|``;
3. ``P_e3`` from ``P_w6, P_e1, P_e2`` with ``r6`` and the rigid edges ``|P_e1 P_e3|``,
   ``|P_e2 P_e3|``;

then the pose ``T_w_T`` from the three points (eq. 63-66, done here as an SVD/Kabsch fit so that
the rotation is exactly orthonormal), optionally polished by Gauss-Newton on the six wires.

Mirror rule.  Three spheres meet in two points, mirror images of each other in the plane through
the three centres ``c1, c2, c3``.  Each trilateration step of a :class:`WireSystem` names its
centres in order and a ``side`` s in {+1, -1}: the solution is the point ``p`` with
``sign(det[c2 - c1, c3 - c1, p - c1]) = s``, i.e. on the side of the centre plane that its
oriented normal ``(c2 - c1) x (c3 - c1)`` points to (s = +1) or away from (s = -1).  That sign
is the chirality (oriented volume) of the tetrahedron ``c1 c2 c3 p``.  For the thesis setup the
Solidworks poses of Table 12 are reproduced by ``side = -1`` in all three steps (and by no other
of the 8 choices): ``P_e1`` below the wire base plane z_w = 0 (the thesis' negative sign in
eq. 60, z_-), ``P_e2`` behind the plane ``P_w4 P_w5 P_e1`` and ``P_e3`` behind the plane
``P_w6 P_e1 P_e2`` with respect to their oriented normals (for this geometry the thesis'
negative sign in eq. 52, the smaller y_w).  With that choice the tool z axis points up towards
the wire base (z_T . z_w >= 0.26 on all 45 Solidworks poses); see
``robots/config/wires_thesis.yaml``.

Units are SI (m, rad) throughout; wire frame {w}, tool frame T.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from iwr_calib.model import se3
from iwr_calib.errors import ConfigError, DataError, InputError

__all__ = [
    "TrilaterationStep",
    "WireSystem",
    "load_wire_system",
    "wire_lengths",
    "trilaterate",
    "trilaterate_thesis",
    "pose_from_wires",
    "pose_covariance",
    "pose_std",
    "euler_zyx_to_matrix",
    "matrix_to_euler_zyx",
]

FORMAT = "iwr-calib/wire-system"
VERSION = 1

#: Default tolerance (m) by which the three spheres of a trilateration may miss each other before
#: the wire lengths are declared inconsistent (twice the Solidworks rounding of 0.005 mm).
DEFAULT_INTERSECTION_TOL = 1.0e-5

_MM = 1.0e-3
_MAX_LENGTH = 1.0e3  # m; longer "wire lengths" are rejected (and would overflow r**2 sums)
# Thesis Table 10 with the errata of shared/data/README.md (P_e2 x = -103.92 mm, not -130.92; the
# three effector points 64.511 mm along +z of the tool frame).  Same content as
# robots/config/wires_thesis.yaml (a test checks that they agree).
_THESIS_DEFAULT: dict[str, Any] = {
    "format": FORMAT,
    "version": VERSION,
    "name": "thesis-solidworks-321",
    "base_points": {
        "P_w1": [130.0 * _MM, 0.0, 0.0],
        "P_w2": [65.0 * _MM, 112.58 * _MM, 0.0],
        "P_w3": [-65.0 * _MM, 112.58 * _MM, 0.0],
        "P_w4": [-130.0 * _MM, 0.0, 0.0],
        "P_w5": [-65.0 * _MM, -112.58 * _MM, 0.0],
        "P_w6": [65.0 * _MM, -112.58 * _MM, 0.0],
    },
    "effector_points": {
        "P_e1": [0.0, 120.0 * _MM, 64.511 * _MM],
        "P_e2": [-103.92 * _MM, -60.0 * _MM, 64.511 * _MM],
        "P_e3": [0.0, -120.0 * _MM, 64.511 * _MM],
    },
    "wires": {
        "r1": ["P_w1", "P_e1"],
        "r2": ["P_w2", "P_e1"],
        "r3": ["P_w3", "P_e1"],
        "r4": ["P_w4", "P_e2"],
        "r5": ["P_w5", "P_e2"],
        "r6": ["P_w6", "P_e3"],
    },
    "sequence": [
        {"solve": "P_e1", "centres": ["P_w1", "P_w2", "P_w3"], "side": -1},
        {"solve": "P_e2", "centres": ["P_w4", "P_w5", "P_e1"], "side": -1},
        {"solve": "P_e3", "centres": ["P_w6", "P_e1", "P_e2"], "side": -1},
    ],
    "wire_length_uncertainty": {
        "distribution": "uniform",
        "half_width": 0.005 * _MM,
        "sigma": 0.01 * _MM / np.sqrt(12.0),
    },
    "intersection_tolerance": DEFAULT_INTERSECTION_TOL,
}


# --------------------------------------------------------------------------------------------
# The wire system
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrilaterationStep:
    """One three-sphere intersection of the 3-2-1 solution sequence.

    ``solve`` is the index of the effector point found; ``centres`` are three ``(kind, index)``
    pairs, kind ``"base"`` (a point of {w}, the sphere radius is the wire joining it to the
    solved point) or ``"effector"`` (an already solved point, the radius is the rigid edge
    length in T); ``wires`` holds the wire index used for each centre (-1 for an effector
    centre); ``side`` (+1/-1) is the mirror rule, see the module docstring.
    """

    solve: int
    centres: tuple[tuple[str, int], tuple[str, int], tuple[str, int]]
    wires: tuple[int, int, int]
    side: int


@dataclass(frozen=True, eq=False)
class WireSystem:
    """Geometry of a 3-2-1 wire-based pose measurement system (SI units).

    Attributes
    ----------
    name : str
    base_points : (B, 3) array, m
        Wire exit points ``P_w*`` in the wire frame {w}.
    effector_points : (3, 3) array, m
        Wire attachment points ``P_e*`` in the tool frame T.
    base_names, effector_names, wire_names : tuple of str
    wire_base, wire_effector : tuple of int, length 6
        For wire k, the base point and the effector point it joins.
    steps : tuple of 3 :class:`TrilaterationStep`
        The solution sequence with its mirror rule.
    sigma_r : float, m
        Standard deviation of one wire length (for :func:`pose_covariance`).
    intersection_tol : float, m
        How far the spheres of a trilateration may miss each other (rounding) before the wire
        lengths are rejected as inconsistent.
    """

    name: str
    base_points: np.ndarray
    effector_points: np.ndarray
    base_names: tuple[str, ...]
    effector_names: tuple[str, ...]
    wire_names: tuple[str, ...]
    wire_base: tuple[int, ...]
    wire_effector: tuple[int, ...]
    steps: tuple[TrilaterationStep, ...]
    sigma_r: float
    intersection_tol: float

    @property
    def n_wires(self) -> int:
        return len(self.wire_names)


def _points(raw: Any, key: str, where: str) -> tuple[tuple[str, ...], np.ndarray]:
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"{where}: '{key}' must be a non-empty mapping name -> [x, y, z] (m)")
    names, pts = [], []
    for name, xyz in raw.items():
        try:
            p = np.asarray(xyz, dtype=float)
        except (TypeError, ValueError):
            p = np.empty(0)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"{where}: {key}.{name} must be three finite numbers (m), got {xyz!r}")
        if np.max(np.abs(p)) > 100.0:
            raise ConfigError(f"{where}: {key}.{name} = {xyz!r} is not in metres")
        names.append(str(name))
        pts.append(p)
    arr = np.array(pts)
    arr.setflags(write=False)
    return tuple(names), arr


def _build(doc: Any, where: str) -> WireSystem:
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level")
    if doc.get("format") != FORMAT:
        raise ConfigError(f"{where}: 'format' must be '{FORMAT}', got {doc.get('format')!r}")
    if doc.get("version") != VERSION:
        raise ConfigError(f"{where}: unsupported version {doc.get('version')!r} (expected {VERSION})")
    for key in ("base_points", "effector_points", "wires", "sequence"):
        if key not in doc:
            raise ConfigError(f"{where}: missing key '{key}'")
    base_names, base = _points(doc["base_points"], "base_points", where)
    eff_names, eff = _points(doc["effector_points"], "effector_points", where)
    if len(eff_names) != 3:
        raise ConfigError(f"{where}: a 3-2-1 system has 3 effector points, got {len(eff_names)}")
    e = eff
    if np.linalg.norm(np.cross(e[1] - e[0], e[2] - e[0])) < 1e-8:
        raise ConfigError(f"{where}: the effector points are collinear")
    bidx = {n: i for i, n in enumerate(base_names)}
    eidx = {n: i for i, n in enumerate(eff_names)}

    wires = doc["wires"]
    if not isinstance(wires, dict) or len(wires) != 6:
        raise ConfigError(f"{where}: 'wires' must map 6 wire names to [base point, effector point]")
    wire_names, wire_base, wire_eff = [], [], []
    for wname, ends in wires.items():
        if (not isinstance(ends, (list, tuple)) or len(ends) != 2 or ends[0] not in bidx
                or ends[1] not in eidx):
            raise ConfigError(f"{where}: wires.{wname} must be [base point, effector point] "
                              f"of the listed points, got {ends!r}")
        wire_names.append(str(wname))
        wire_base.append(bidx[ends[0]])
        wire_eff.append(eidx[ends[1]])

    seq = doc["sequence"]
    if not isinstance(seq, list) or len(seq) != 3:
        raise ConfigError(f"{where}: 'sequence' must list 3 trilateration steps")
    solved: list[int] = []
    used: set[int] = set()
    steps = []
    for k, st in enumerate(seq):
        tag = f"{where}: sequence[{k}]"
        if not isinstance(st, dict) or set(st) != {"solve", "centres", "side"}:
            raise ConfigError(f"{tag} must have exactly the keys solve, centres, side")
        if st["solve"] not in eidx or eidx[st["solve"]] in solved:
            raise ConfigError(f"{tag}: solve must be an effector point not solved yet, got {st['solve']!r}")
        target = eidx[st["solve"]]
        if st["side"] not in (1, -1) or isinstance(st["side"], bool):
            raise ConfigError(f"{tag}: side must be +1 or -1, got {st['side']!r}")
        cs = st["centres"]
        if not isinstance(cs, list) or len(cs) != 3 or len(set(map(str, cs))) != 3:
            raise ConfigError(f"{tag}: centres must be 3 distinct point names")
        centres, cw = [], []
        for c in cs:
            if c in bidx:
                ws_ = [w for w in range(6) if wire_base[w] == bidx[c] and wire_eff[w] == target]
                if len(ws_) != 1:
                    raise ConfigError(f"{tag}: centre {c} is not joined to {st['solve']} by exactly one wire")
                centres.append(("base", bidx[c]))
                cw.append(ws_[0])
                used.add(ws_[0])
            elif c in eidx and eidx[c] in solved:
                centres.append(("effector", eidx[c]))
                cw.append(-1)
            else:
                raise ConfigError(f"{tag}: centre {c!r} is neither a base point nor an effector "
                                  "point solved in an earlier step")
        steps.append(TrilaterationStep(target, tuple(centres), tuple(cw), int(st["side"])))  # type: ignore[arg-type]
        solved.append(target)
    if used != set(range(6)):
        raise ConfigError(f"{where}: the sequence does not use every wire exactly once")

    unc = doc.get("wire_length_uncertainty", {})
    if not isinstance(unc, dict):
        raise ConfigError(f"{where}: 'wire_length_uncertainty' must be a mapping")
    if "sigma" in unc:
        sigma = unc["sigma"]
    elif unc.get("distribution") == "uniform" and "half_width" in unc:
        sigma = 2.0 * float(unc["half_width"]) / np.sqrt(12.0)
    elif not unc:
        sigma = float(_THESIS_DEFAULT["wire_length_uncertainty"]["sigma"])
    else:
        raise ConfigError(f"{where}: wire_length_uncertainty needs 'sigma' or a uniform 'half_width' (m)")
    tol = doc.get("intersection_tolerance", DEFAULT_INTERSECTION_TOL)
    for label, val in (("wire_length_uncertainty.sigma", sigma), ("intersection_tolerance", tol)):
        if (isinstance(val, bool) or not isinstance(val, (int, float))
                or not np.isfinite(val) or not 0.0 <= val < 0.1):
            raise ConfigError(f"{where}: {label} must be a length in metres in [0, 0.1), got {val!r}")
    return WireSystem(
        name=str(doc.get("name", "")),
        base_points=base,
        effector_points=eff,
        base_names=base_names,
        effector_names=eff_names,
        wire_names=tuple(wire_names),
        wire_base=tuple(wire_base),
        wire_effector=tuple(wire_eff),
        steps=tuple(steps),
        sigma_r=float(sigma),
        intersection_tol=float(tol),
    )


def load_wire_system(path: str | Path | None = None) -> WireSystem:
    """Load a wire-system geometry from a YAML file (SI metres).

    ``path=None`` returns the thesis Solidworks setup (Table 10 with the data README's errata),
    identical to ``robots/config/wires_thesis.yaml``.  Malformed files raise
    :class:`~iwr_calib.errors.ConfigError`.
    """
    if path is None:
        return _build(_THESIS_DEFAULT, "<thesis default wire system>")
    import yaml

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read wire-system file ({exc.strerror or exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        at = f" (line {line + 1})" if line is not None else ""
        raise ConfigError(f"{p}: not valid YAML{at}") from None
    return _build(doc, str(p))


# --------------------------------------------------------------------------------------------
# Small geometry helpers
# --------------------------------------------------------------------------------------------


def _as_poses(T: Any, name: str = "T_w_T") -> tuple[np.ndarray, bool]:
    T = np.asarray(T, dtype=float)
    single = T.ndim == 2
    if single:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"{name} must have shape (N, 4, 4) or (4, 4), got {np.shape(T)}")
    if not np.all(np.isfinite(T)):
        raise DataError(f"{name} contains non-finite values at row(s) {_rows(~np.isfinite(T).all(axis=(1, 2)))}")
    return T, single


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


def _wire_vectors(ws: WireSystem, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World wire vectors (N, 6, 3) from base to effector point, and effector points in T (6, 3)."""
    e = ws.effector_points[list(ws.wire_effector)]
    b = ws.base_points[list(ws.wire_base)]
    p = np.einsum("nij,kj->nki", T[:, :3, :3], e) + T[:, None, :3, 3]
    return p - b, e


def wire_lengths(ws: WireSystem, T_w_T: Any) -> np.ndarray:
    """Wire lengths (m) for tool poses ``T_w_T`` (N, 4, 4) in the wire frame {w}: (N, 6).

    A single pose (4, 4) gives (6,).  Wire k is ``|T_w_T @ P_e(k) - P_w(k)|``.
    """
    T, single = _as_poses(T_w_T)
    d, _ = _wire_vectors(ws, T)
    L = np.linalg.norm(d, axis=-1)
    return L[0] if single else L


def _wire_jacobian(ws: WireSystem, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths (N, 6) and d lengths / d xi (N, 6, 6), ``xi = [v, omega]`` a tool-frame twist
    (right perturbation ``T @ exp(xi)``)."""
    d, e = _wire_vectors(ws, T)
    L = np.linalg.norm(d, axis=-1)
    u = d / np.where(L > 0.0, L, 1.0)[..., None]
    a = np.einsum("nji,nkj->nki", T[:, :3, :3], u)  # R^T u, in T
    J = np.concatenate([a, np.cross(e[None], a)], axis=-1)
    return L, J


# --------------------------------------------------------------------------------------------
# Trilateration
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


def pose_from_wires(ws: WireSystem, r: Any, refine: bool = True) -> np.ndarray:
    """Tool poses ``T_w_T`` (N, 4, 4) in the wire frame {w} from wire lengths ``r`` (N, 6), m.

    A single (6,) vector gives (4, 4).  The closed form of the thesis (Ch. 5.2): three
    consecutive trilaterations along ``ws.steps`` (for the thesis setup P_e1 from r1..r3, P_e2
    from P_w4, P_w5, P_e1 with r4, r5, |P_e1 P_e2|, P_e3 from P_w6, P_e1, P_e2 with r6,
    |P_e1 P_e3|, |P_e2 P_e3|), each with the mirror rule of its step (``side``: the sign of the
    oriented volume det[c2-c1, c3-c1, p-c1]; for the thesis setup P_e1 below the wire base plane,
    the thesis' "negative sign in eq. (52) and (60)"), then the proper rigid transform of the
    three points (SVD/Kabsch, eq. 63-66 with an exactly orthonormal rotation).  Because the
    triangle P_e1 P_e2 P_e3 is built with the model's edge lengths, the fit is exact and the
    tool frame has the chirality of the model (the tool origin on the correct side of the
    triangle) by construction.

    ``refine=True`` then runs Gauss-Newton on the six wire lengths from that start (it only
    changes the result at the rounding level, or when sphere misses were clamped).

    Raises :class:`~iwr_calib.errors.DataError` naming the rows whose wire lengths are not
    finite and positive, or are inconsistent (spheres missing each other by more than
    ``ws.intersection_tol``), or put three sphere centres on a line.
    """
    R_ = np.asarray(r, dtype=float)
    single = R_.ndim == 1
    if single:
        R_ = R_[None]
    if R_.ndim != 2 or R_.shape[1] != ws.n_wires:
        raise InputError(f"r must have shape (N, {ws.n_wires}) or ({ws.n_wires},), got {np.shape(r)}")
    bad = ~(np.isfinite(R_) & (R_ > 0.0) & (R_ < _MAX_LENGTH)).all(axis=1)
    if np.any(bad):
        raise DataError(f"wire lengths must be finite, positive and below {_MAX_LENGTH:g} m; "
                        f"row(s) {_rows(bad)} are not")
    n = len(R_)
    E = ws.effector_points
    pts = np.full((n, 3, 3), np.nan)
    for st in ws.steps:
        C = np.empty((n, 3, 3))
        rad = np.empty((n, 3))
        for k, ((kind, idx), w) in enumerate(zip(st.centres, st.wires)):
            if kind == "base":
                C[:, k] = ws.base_points[idx]
                rad[:, k] = R_[:, w]
            else:
                C[:, k] = pts[:, idx]
                rad[:, k] = np.linalg.norm(E[idx] - E[st.solve])
        p, miss, degenerate = _trilaterate(C, rad, np.full(n, float(st.side)))
        label = f"{ws.effector_names[st.solve]} (centres " + ", ".join(
            (ws.base_names[i] if kd == "base" else ws.effector_names[i]) for kd, i in st.centres) + ")"
        if np.any(degenerate):
            raise DataError(f"wire lengths at row(s) {_rows(degenerate)} put the centres for {label} on a line")
        if np.any(miss > ws.intersection_tol):
            m = miss > ws.intersection_tol
            raise DataError(f"inconsistent wire lengths at row(s) {_rows(m)}: the spheres for {label} "
                            f"miss each other by up to {np.max(miss[m]) * 1e3:.4g} mm "
                            f"(tolerance {ws.intersection_tol * 1e3:.4g} mm)")
        pts[:, st.solve] = p
    T = se3.rigid_fit(E, pts)
    if refine:
        T = _refine(ws, T, R_)
    if not np.all(np.isfinite(T)):  # pragma: no cover - defensive
        raise DataError(f"no finite pose for row(s) {_rows(~np.isfinite(T).all(axis=(1, 2)))}")
    return T[0] if single else T


def _refine(ws: WireSystem, T: np.ndarray, r: np.ndarray, iters: int = 8) -> np.ndarray:
    """Gauss-Newton on the wire residuals, per pose; only accepts steps that reduce them."""
    L, J = _wire_jacobian(ws, T)
    res = L - r
    cost = np.sum(res * res, axis=1)
    active = np.ones(len(T), dtype=bool)
    for _ in range(iters):
        if not np.any(active):
            break
        U, S, Vt = np.linalg.svd(J[active])
        Sinv = np.where(S > 1e-10 * S[:, :1], 1.0 / np.where(S > 0, S, 1.0), 0.0)
        step = -np.einsum("nji,nj,nkj,nk->ni", Vt, Sinv, U, res[active])
        Tn = T[active] @ se3.exp6(step)
        Ln, Jn = _wire_jacobian(ws, Tn)
        resn = Ln - r[active]
        costn = np.sum(resn * resn, axis=1)
        ok = np.isfinite(costn) & (costn < cost[active])
        idx = np.flatnonzero(active)
        acc = idx[ok]
        T[acc], J[acc], res[acc], cost[acc] = Tn[ok], Jn[ok], resn[ok], costn[ok]
        small = np.max(np.abs(step), axis=1) < 1e-13
        active[idx[~ok | small]] = False
    return T


# --------------------------------------------------------------------------------------------
# Uncertainty
# --------------------------------------------------------------------------------------------


def pose_covariance(ws: WireSystem, T_w_T: Any, sigma_r: Any = None) -> np.ndarray:
    """First-order covariance (N, 6, 6) of the pose measured by the wires at poses ``T_w_T``.

    Coordinates are the tool-frame twist ``xi = [v, omega]`` (m, rad) of the right
    perturbation ``T_w_T @ exp(xi)``: v is the position error along the tool axes, omega the
    rotation error about the tool axes.  ``sigma_r`` is the wire-length standard deviation (m),
    a scalar or one per wire (6,) (default ``ws.sigma_r``); wire errors are independent.
    ``Cov = J^-1 diag(sigma_r^2) J^-T`` with ``J = d r / d xi``.  A single pose gives (6, 6).
    Raises DataError at (near-)singular configurations, where the pose is not determined.
    """
    T, single = _as_poses(T_w_T)
    s = np.broadcast_to(np.asarray(ws.sigma_r if sigma_r is None else sigma_r, dtype=float), (ws.n_wires,))
    if not np.all(np.isfinite(s) & (s >= 0)):
        raise InputError("sigma_r must be finite and non-negative (m)")
    _, J = _wire_jacobian(ws, T)
    cond = np.linalg.cond(J)
    if np.any(~np.isfinite(cond) | (cond > 1e10)):
        raise DataError(f"the wire system is singular at pose row(s) {_rows(~np.isfinite(cond) | (cond > 1e10))}")
    Jinv = np.linalg.inv(J)
    cov = (Jinv * (s * s)[None, None, :]) @ np.swapaxes(Jinv, -1, -2)
    return cov[0] if single else cov


def pose_std(cov: Any) -> tuple[np.ndarray, np.ndarray]:
    """Standard deviations from :func:`pose_covariance`: position (..., 3) in m along the tool
    axes, and rotation (..., 3) in rad about the tool axes."""
    c = np.asarray(cov, dtype=float)
    if c.shape[-2:] != (6, 6):
        raise InputError(f"cov must have shape (..., 6, 6), got {c.shape}")
    sd = np.sqrt(np.maximum(np.diagonal(c, axis1=-2, axis2=-1), 0.0))
    return sd[..., :3], sd[..., 3:]
