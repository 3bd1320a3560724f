"""Closed-form start for measured targets: the measurement frame and the target placements.

With the nominal robot, the tool poses ``A_i = T_S_T(q_i)`` are known and a point target p
(in T) is measured at ``y_i = R (R_Ai p + t_Ai) + t`` in M, with ``(R, t) = T_M_S`` unknown.
Writing ``Z_jk = R[:, j] p_k`` makes every measurement linear in ``(Z, R, t)``: a linear least
squares solve gives R (nearest rotation), t and p without any starting guess, so convergence
does not depend on where the tracker stands or how far the targets are from T.  A frame target
counts as four points (its origin and 0.1 m along its axes), after which its rotation follows
by Procrustes.  A small Gauss-Newton refinement (robust loss, nominal robot) then polishes the
frame and all placements together.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.errors import DataError
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3

_AXIS_POINTS = 0.1 * np.vstack([np.zeros(3), np.eye(3)])   # a frame target as 4 points (m)

#: The closed-form start uses at most this many (evenly spread) poses.
MAX_START_POSES = 1000


def _point_rows(targets):
    """(target k, point offset in the target frame) for every virtual point."""
    out = []
    for k, t in enumerate(targets.targets):
        for off in (_AXIS_POINTS if t.kind == "frame" else np.zeros((1, 3))):
            out.append((k, off))
    return out


def _measured_points(targets, k, off):
    """Measured position in M of the point ``off`` of target k ``(N, 3)`` (NaN where unseen)."""
    p = targets.position[:, k]
    if not np.any(off):
        return p
    return p + np.einsum("nij,j->ni", targets.rotation[:, k], off)


def _linear(A: np.ndarray, targets, rows) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Linear solve for (R, t) and one point per virtual point; None if under-determined."""
    R_A, t_A = A[:, :3, :3], A[:, :3, 3]
    n_pts = len(rows)
    n_unk = 27 * n_pts + 12
    eqs, rhs = [], []
    I3 = np.eye(3)
    for j, (k, off) in enumerate(rows):
        y = _measured_points(targets, k, off)
        ok = np.all(np.isfinite(y), axis=1)
        n_ok = int(ok.sum())
        if not n_ok:
            continue
        row = np.zeros((n_ok, 3, n_unk))
        # y = sum_ab R_A[a, b] Z_ab + sum_a t_A[a] R[:, a] + t, with Z_ab = R[:, a] p_b (3 unknowns each)
        row[:, :, 27 * j:27 * j + 27] = np.einsum("nab,ij->niabj", R_A[ok], I3).reshape(n_ok, 3, 27)
        row[:, :, 27 * n_pts:27 * n_pts + 9] = np.einsum("na,ij->niaj", t_A[ok], I3).reshape(n_ok, 3, 9)
        row[:, :, 27 * n_pts + 9:] = I3
        eqs.append(row.reshape(3 * n_ok, n_unk))
        rhs.append(y[ok].ravel())
    if not eqs:
        return None
    M, b = np.vstack(eqs), np.concatenate(rhs)
    x, _, rank, _ = np.linalg.lstsq(M, b, rcond=None)
    if rank < n_unk:
        return None
    R = x[27 * n_pts:27 * n_pts + 9].reshape(3, 3).T          # columns R[:, a]
    U, _, Vt = np.linalg.svd(R)
    R = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    t = x[27 * n_pts + 9:]
    pts = []
    for j in range(n_pts):
        Z = x[27 * j:27 * j + 27].reshape(3, 3, 3)               # Z[a, b] = R[:, a] p[b]
        pts.append(np.array([np.mean([R[:, a] @ Z[a, b] for a in range(3)]) for b in range(3)]))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T, pts


def _placements_from_points(targets, rows, pts, nominal: np.ndarray) -> np.ndarray:
    P = np.array(nominal, dtype=float)
    for k, t in enumerate(targets.targets):
        mine = [pts[j] for j, (kk, _) in enumerate(rows) if kk == k]
        if t.kind == "point":
            P[k, :3, 3] = mine[0]
        else:
            P[k] = se3.rigid_fit(_AXIS_POINTS, np.array(mine))
    return P


def _refine(A, targets, T0, P0, noise) -> tuple[np.ndarray, np.ndarray, float]:
    kinds = [t.kind for t in targets.targets]
    dims = [3 if k == "point" else 6 for k in kinds]

    def unpack(x):
        T = T0 @ se3.exp6(x[:6])
        P = np.array(P0)
        j = 6
        for k, d in enumerate(dims):
            if d == 3:
                P[k, :3, 3] = P0[k, :3, 3] + x[j:j + 3]
            else:
                P[k] = P0[k] @ se3.exp6(x[j:j + 6])
            j += d
        return T, P

    def fun(x):
        T, P = unpack(x)
        out = []
        for k, kind in enumerate(kinds):
            Tk = T @ A @ P[k]
            meas = targets.position[:, k]
            ok = np.all(np.isfinite(meas), axis=1)
            out.append(((Tk[ok, :3, 3] - meas[ok]) / noise.position).ravel())
            if kind == "frame":
                r = se3.log3(np.einsum("nji,njk->nik", targets.rotation[ok, k], Tk[ok, :3, :3]))
                out.append((r / noise.rotation).ravel())
        return np.concatenate(out)

    # robust: the nominal robot is wrong by millimetres, a gross reading by much more
    scale = max(1e-3 / noise.position, 1.0)
    from scipy.optimize import least_squares   # imported on need (start-up)

    res = least_squares(fun, np.zeros(6 + sum(dims)), loss="soft_l1", f_scale=scale, x_scale=1e-3,
                        max_nfev=200, method="trf")
    T, P = unpack(res.x)
    return T, P, float(res.cost)


def register_targets(geom, data, noise) -> tuple[np.ndarray, np.ndarray]:
    """``(T_M_S, placements (K, 4, 4))`` from the nominal ``geom`` and the measured targets of ``data``."""
    targets = data.targets
    fk = K.tool_poses(geom.copy(base=np.eye(4)), data.q, data.legs, raise_on_failure=False)
    ok = fk.converged
    if ok.sum() < 3:
        raise DataError(f"cannot register the measurement frame: only {int(ok.sum())} poses could be closed "
                        "with the nominal geometry (need 3)")
    closed = np.nonzero(ok)[0]
    for k, t in enumerate(targets.targets):
        if not targets.seen[closed, k].any():
            raise DataError(f"target {t.name} is never measured in these data (columns x{t.index},y{t.index},"
                            f"z{t.index} empty in every row): remove it from the targets file")
    use = closed
    if len(use) > MAX_START_POSES:      # a start needs a well-spread sample, not every pose
        use = use[np.linspace(0, len(use) - 1, MAX_START_POSES).astype(int)]
        for k in range(len(targets.targets)):   # and every target seen often enough in it
            seen_k = closed[targets.seen[closed, k]]
            if targets.seen[use, k].sum() < 50:
                use = np.union1d(use, seen_k[:200])
    A = fk.T_M_T[use]
    sub = targets.subset(use)
    rows = _point_rows(sub)
    starts = []
    lin = _linear(A, sub, rows)
    if lin is not None:
        T_lin, pts = lin
        starts.append((T_lin, _placements_from_points(sub, rows, pts, geom.targets)))
    # the nominal placements with a Kabsch frame: the fallback when the rotations vary too little
    P_nom = np.array(geom.targets, dtype=float)
    src_parts, dst_parts = [], []
    for k in range(len(sub.targets)):
        m = sub.seen[:, k]
        src_parts.append((A[m] @ P_nom[k])[:, :3, 3])
        dst_parts.append(sub.position[m, k])
    src, dst = np.vstack(src_parts), np.vstack(dst_parts)
    if len(src) >= 3:
        starts.append((se3.rigid_fit(src, dst), P_nom))
    best = None
    for T0, P0 in starts:
        T, P, cost = _refine(A, sub, T0, P0, noise)
        if best is None or cost < best[2]:
            best = (T, P, cost)
    if best is None:
        raise DataError("cannot register the measurement frame from these target readings (need 3 well-spread "
                        "poses)")
    return best[0], best[1]


#: A measured tool frame this far from the nominal T (m, rad) is re-expressed in the nominal
#: geometry before the fit; closer offsets are left to the fit (release 0.1's start).
OFFSET_LIMITS = (5e-3, 0.02)


def reexpress_tool(geom, P: np.ndarray):
    """The same robot with its tool frame moved to ``T P``: ``B_i -> P^-1 B_i``, ``home -> home P``.

    Every prediction of a point or frame fixed to the platform is unchanged; only what is
    called "the tool" moves (e.g. to the reflector or probe the instrument sees).
    """
    Pinv = se3.inv(P)
    B = geom.B @ Pinv[:3, :3].T + Pinv[:3, 3]
    return geom.copy(B=B, home=geom.home @ P)


def tool_offset(geom, data, noise) -> tuple[np.ndarray, np.ndarray]:
    """``(T_M_S, P)`` for data of the tool itself: where the measured frame (full poses) or point
    (positions) sits in the nominal T, with the measurement frame, in closed form."""
    from iwr_calib.measure.dataset import Dataset
    from iwr_calib.measure.targets import TargetData, default_target, with_targets

    kind = "frame" if data.has_pose else "point"
    tg = (default_target(1, kind),)
    rot = data.T_M_T[:, None, :3, :3] if data.has_pose else np.full((data.n, 1, 3, 3), np.nan)
    td = TargetData(tg, np.asarray(data.position)[:, None, :], np.array(rot))
    base, P = register_targets(with_targets(geom, tg), Dataset(q=data.q, legs=data.legs, targets=td), noise)
    return base, P[0]


def registered_nominal(geom, data, noise):
    """The nominal geometry with the measurement frame registered, and the tool re-expressed when
    the measured frame or point is far from the nominal T (:data:`OFFSET_LIMITS`)."""
    from iwr_calib.calibrate.registration import register_base

    base, P = tool_offset(geom, data, noise)
    far = (np.linalg.norm(P[:3, 3]) > OFFSET_LIMITS[0]
           or np.linalg.norm(se3.log3(P[:3, :3])) > OFFSET_LIMITS[1])
    if far:
        return reexpress_tool(geom, P).copy(base=base)
    return geom.copy(base=register_base(geom, data.q, data.legs, data.position))
