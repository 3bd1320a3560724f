"""Validation on held-out poses: before/after accuracy in the layout of thesis Table 9.

For each pose the tool pose predicted by forward kinematics from the ten readings is compared
with the measured one (position error norm in m, orientation error angle in rad), and the leg
readings predicted from the measured pose (inverse kinematics) with the measured ones.
"Before" uses the nominal geometry with its base frame registered to the data in closed form
(unless ``register=False``), so the figure measures the robot, not where the tracker stood.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry
from iwr_calib.calibrate.objectives import Dataset

KEYS = ("legs_rms_m", "legs_max_m", "pos_rms_m", "pos_max_m", "rot_rms_rad", "rot_max_rad")


def forward(geom: Geometry, data: Dataset, stiffness=None):
    """``(ForwardResult, loaded readings (q, legs) or None)`` of ``data``'s readings: the exact forward
    kinematics, under the rows' wrenches when the data carry loads (``stiffness``: ``(s, spec)``, the
    relative compliances and the robot's stiffness spec; default nominal)."""
    from iwr_calib.calibrate.loads import has_loads

    if not has_loads(data.wrench):
        return K.tool_poses(geom, data.q, data.legs, raise_on_failure=False), None
    from iwr_calib.model.elastostatics import loaded_readings, loaded_tool_poses

    assert data.wrench is not None   # has_loads
    s, spec = stiffness if stiffness is not None else (None, None)
    state = loaded_readings(geom, data.q, data.legs, data.wrench, s, spec)
    fk = loaded_tool_poses(geom, data.q, data.legs, data.wrench, s, spec, state=state, raise_on_failure=False)
    return fk, (state.q, state.legs)


def target_errors(geom: Geometry, data: Dataset, stiffness=None) -> dict:
    """Per-target errors of ``geom`` (carrying the targets of ``data``) on measured targets.

    Returns ``converged (N,)`` and ``targets``: name -> ``position (N,)`` m (NaN where unseen or
    unclosed), ``position_vectors (N, 3)`` (predicted minus measured, in M), ``rotation (N,)``
    rad (frame targets; NaN otherwise).
    """
    td = data.targets
    assert td is not None  # called only for measured targets
    names = list(geom.target_names)
    fk, _ = forward(geom, data, stiffness)
    out: dict = {"converged": fk.converged, "targets": {}, "predicted": fk.T_M_T}
    for k, tg in enumerate(td.targets):
        j = names.index(tg.name)
        Tk = fk.T_M_T @ geom.targets[j]
        dp = Tk[:, :3, 3] - td.position[:, k]
        ok = fk.converged & td.seen[:, k]
        dp[~ok] = np.nan
        rot = np.full(data.n, np.nan)
        if tg.kind == "frame":
            Rm = np.where(ok[:, None, None], td.rotation[:, k], np.eye(3))
            rot = np.where(ok, se3.rotation_error(Tk[:, :3, :3], Rm), np.nan)
        out["targets"][tg.name] = {"position": np.linalg.norm(dp, axis=1), "position_vectors": dp, "rotation": rot}
    return out


def summarize_targets(err: dict) -> dict:
    """Pooled statistics (the keys of :func:`summarize`) and ``targets``: name -> the same per target."""
    ok = err["converged"]
    rms, mx = finite_rms, finite_max
    per = {}
    for name, e in err["targets"].items():
        per[name] = {"pos_rms_m": rms(e["position"]), "pos_max_m": mx(e["position"]),
                     "rot_rms_rad": rms(e["rotation"]), "rot_max_rad": mx(e["rotation"]),
                     "n_seen": int(np.isfinite(e["position"]).sum())}
    pos = np.concatenate([e["position"] for e in err["targets"].values()])
    rot = np.concatenate([e["rotation"] for e in err["targets"].values()])
    return {"legs_rms_m": None, "legs_max_m": None, "pos_rms_m": rms(pos), "pos_max_m": mx(pos),
            "rot_rms_rad": rms(rot), "rot_max_rad": mx(rot), "n_poses": int(len(ok)), "n_closed": int(ok.sum()),
            "targets": per}


def pose_errors(geom: Geometry, data: Dataset, reference: np.ndarray | None = None, stiffness=None) -> dict:
    """Per-pose errors of ``geom`` on ``data`` (reference poses default to the measured ones).

    Returns arrays ``position (N,)`` m, ``rotation (N,)`` rad (nan for position-only data),
    ``legs (N, 6)`` m (nan without full poses), ``position_vectors (N, 3)`` (predicted minus
    measured, in M), ``converged (N,)``.
    """
    T_ref = data.T_M_T if reference is None else reference
    # closed from the home pose, as predict and closable_subset do (the robot's assembly mode):
    # warm-starting from the reference poses, in a frame far from the geometry's (register=False),
    # led Newton to another assembly mode
    fk, loaded = forward(geom, data, stiffness)
    q, legs = (data.q, data.legs) if loaded is None else loaded      # under load: the yielded readings
    p_ref = data.position if reference is None else reference[:, :3, 3]
    dp = fk.T_M_T[:, :3, 3] - p_ref
    out = {"position": np.linalg.norm(dp, axis=1), "position_vectors": dp, "converged": fk.converged,
           "predicted": fk.T_M_T}
    if T_ref is not None:
        out["rotation"] = se3.rotation_error(fk.T_M_T[:, :3, :3], T_ref[:, :3, :3])
        out["legs"] = K.leg_lengths(geom, q, T_ref) - legs
    else:
        out["rotation"] = np.full(data.n, np.nan)
        out["legs"] = np.full((data.n, 6), np.nan)
    return out


def finite_rms(x: np.ndarray) -> float | None:
    """Root mean square of the finite entries of ``x`` (None when there are none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def finite_max(x: np.ndarray) -> float | None:
    """Largest absolute finite entry of ``x`` (None when there are none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if x.size else None


def summarize(err: dict) -> dict:
    """rms/max statistics with the JSON keys of ``iwr-calib validate --json``."""
    ok = err["converged"]
    rms, mx = finite_rms, finite_max
    legs = err["legs"][ok].ravel()
    return {"legs_rms_m": rms(legs), "legs_max_m": mx(legs), "pos_rms_m": rms(err["position"][ok]),
            "pos_max_m": mx(err["position"][ok]), "rot_rms_rad": rms(err["rotation"][ok]),
            "rot_max_rad": mx(err["rotation"][ok]), "n_poses": int(len(ok)), "n_closed": int(ok.sum())}


def before_after(nominal: Geometry, calibrated: Geometry | None, data: Dataset, *, register: bool = True,
                 reference: np.ndarray | None = None, spec=None, stiffness: np.ndarray | None = None,
                 stations: dict | None = None) -> dict:
    """``{"before": stats, "after": stats}`` (after is None without a calibrated geometry).

    With measured targets (``data.targets``) "before" is the nominal robot with the measurement
    frame and the target placements registered in closed form, and the statistics are those
    of :func:`summarize_targets`.  Under load (``data.wrench``) both robots deflect: "before" with
    the nominal stiffness of ``spec``, "after" with the calibrated ``stiffness`` (s; None: nominal).
    Rows from several stations (``data.station``) are carried into M first: "after" by the
    calibration's ``stations`` frames (label -> T_M_s; a station it does not know by closed form),
    "before" by closed-form frames of the registered nominal robot.
    """
    before_k, after_k = (None, spec), (stiffness, spec)
    from iwr_calib.calibrate.stations import has_stations

    if has_stations(data):
        return _before_after_stations(nominal, calibrated, data, register, reference, before_k, after_k, stations)
    if data.targets is not None:
        from iwr_calib.calibrate.target_registration import register_targets
        from iwr_calib.measure.dataset import LASER_TRACKER
        from iwr_calib.measure.targets import with_targets

        g0 = with_targets(nominal, data.targets.targets)
        if register:
            base, P = register_targets(g0, data, LASER_TRACKER)
            g0 = g0.copy(base=base, targets=P)
        out = {"before": summarize_targets(target_errors(g0, data, before_k)), "after": None}
        if calibrated is not None:
            out["after"] = summarize_targets(target_errors(calibrated, data, after_k))
        return out
    g0 = nominal
    if register and (data.has_position or data.has_pose):
        # the measured frame is the tool: "before" registers the measurement frame only
        from iwr_calib.calibrate.registration import register_base

        assert data.position is not None
        g0 = nominal.copy(base=register_base(nominal, data.q, data.legs, data.position))
    out = {"before": summarize(pose_errors(g0, data, reference, before_k)), "after": None}
    if calibrated is not None:
        out["after"] = summarize(pose_errors(calibrated, data, reference, after_k))
    return out


def _predicted_points(geom: Geometry, data: Dataset, stiffness) -> np.ndarray:
    """Predicted points in M ``(N, K, 3)`` of the data's targets (or ``(N, 1, 3)`` of the tool)."""
    fk, _ = forward(geom, data, stiffness)
    if data.targets is not None:
        return (fk.T_M_T[:, None] @ np.asarray(geom.targets)[None])[..., :3, 3]
    return fk.T_M_T[:, None, :3, 3]


def _before_after_stations(nominal, calibrated, data, register, reference, before_k, after_k, stations) -> dict:
    from iwr_calib.calibrate.stations import closed_form_frames, express_in_m, station_names
    from iwr_calib.measure.targets import with_targets

    labels = np.array([str(s) for s in data.station], dtype=object)
    ref = station_names(labels)[0]
    g0 = nominal if data.targets is None else with_targets(nominal, data.targets.targets)
    # "before": the nominal robot registered on the first station's rows, then every station in closed form
    sub = data.subset(np.nonzero(labels == ref)[0])
    g_ref = _registered(g0, express_in_m(sub, {ref: np.eye(4)}), register)
    frames0 = closed_form_frames(data, _predicted_points(g_ref, data, before_k), reference=ref)
    out = before_after(nominal, None, express_in_m(data, frames0), register=register, reference=reference,
                       spec=before_k[1])
    if calibrated is not None:
        frames1 = closed_form_frames(data, _predicted_points(calibrated, data, after_k), known=stations)
        d1 = express_in_m(data, frames1)
        out["after"] = summarize_targets(target_errors(calibrated, d1, after_k)) if d1.targets is not None else \
            summarize(pose_errors(calibrated, d1, reference, after_k))
    return out


def _registered(g0: Geometry, data: Dataset, register: bool) -> Geometry:
    """``g0`` with the measurement frame (and target placements) registered to ``data`` in closed form."""
    if not register:
        return g0
    if data.targets is not None:
        from iwr_calib.calibrate.target_registration import register_targets
        from iwr_calib.measure.dataset import LASER_TRACKER

        base, P = register_targets(g0, data, LASER_TRACKER)
        return g0.copy(base=base, targets=P)
    from iwr_calib.calibrate.registration import register_base

    assert data.position is not None
    return g0.copy(base=register_base(g0, data.q, data.legs, data.position))
