"""Thesis Table 13 (the 60 POE parameters identified on the Solidworks poses 1-25) side by side
with ours, and the thesis' own "before" frame of Tables 14-15.

:func:`thesis_frame` recovers the measurement frame the thesis used for its "before" (it is
printed nowhere): the pose of {w} in S that makes the NOMINAL robot reproduce Table 14's
"before" leg lengths ``d_b`` from the Table 12 poses.  It reproduces them at the wire-rounding
noise floor, so the thesis' "before" is the nominal CAD robot in that fixed frame;
:func:`nominal_frame_before` gives our errors in that definition next to the registered one.

:func:`table13` calibrates ``poe60`` (the thesis' 60 parameters, Eq. 35) on poses 1-25 (LM,
outlier rejection, the tolerance prior as in :func:`iwr_calib.thesis.solidworks.reproduce`) and
puts each row next to the thesis' value: thesis nominal, thesis identified, ours (absolute, in
the thesis' units: mm for points, moments and leg offsets, unitless for axis components), the
difference, and a status computed from the data: ``unidentifiable`` (the identifiability
analysis of poe60 on these 25 poses names the direction), ``at box`` (the thesis' value sits on
its DE box +/-0.5 around the nominal: the optimum is outside the box, the value is
meaningless) or ``identifiable``.  Table 13 uses Table 8's leg numbering; Table 11's (ours)
leg i is Table 8's leg i+2 (data README).  All returned values SI unless a key says mm.
"""

from __future__ import annotations

import numpy as np

__all__ = ["THESIS_TABLE13", "thesis_frame", "nominal_frame_before", "table13"]

#: Thesis Table 13 as printed: (No., symbol, nominal, identified); mm or unitless.
THESIS_TABLE13 = (
    (1, "v1x", 1, 0.6043), (2, "v1y", 0, 0.3021), (3, "v1z", 0, 0.333), (4, "v2x", 0, -0.0002),
    (5, "v2y", 0, 0), (6, "v2z", 1, 1.0003), (7, "w3x", 0, 0.3064), (8, "w3y", 1, 0.7216),
    (9, "w3z", 0, -0.4503), (10, "v3x", 628, 627.5154), (11, "v3y", 0, 0.2527), (12, "v3z", 0, -0.4971),
    (13, "w4x", 1, 1.0007), (14, "w4y", 0, 0.001), (15, "w4z", 0, 0.0006), (16, "v4x", 0, -0.1154),
    (17, "v4y", -376, -376.466), (18, "v4z", 0, -0.5),
    (19, "a51x", 231.6, 231.6594), (20, "a51y", -231.9, -232.4), (21, "a51z", 0, -0.5),
    (22, "a52x", 316.6, 316.1), (23, "a52y", -84.67, -85.17), (24, "a52z", 0, -0.5),
    (25, "a53x", 85, 85.4793), (26, "a53y", 316.58, 316.4412), (27, "a53z", 0, -0.5),
    (28, "a54x", -85, -84.6441), (29, "a54y", 316.58, 316.1839), (30, "a54z", 0, -0.5),
    (31, "a55x", -316.6, -317.1), (32, "a55y", -84.67, -85.17), (33, "a55z", 0, -0.36),
    (34, "a56x", -231.6, -232.1), (35, "a56y", -231.9, -232.4), (36, "a56z", 0, -0.5),
    (37, "bt1x", 32.5, 32.5363), (38, "bt1y", -125.9, -126.066), (39, "bt1z", 0, 0.3286),
    (40, "bt2x", 125.3, 125.2117), (41, "bt2y", 34.8, 34.6732), (42, "bt2z", 0, 0.4921),
    (43, "bt3x", 92.8, 92.9497), (44, "bt3y", 91.1, 91.3804), (45, "bt3z", 0, 0.2824),
    (46, "bt4x", -92.8, -92.7342), (47, "bt4y", 91.1, 91.1808), (48, "bt4z", 0, 0.0575),
    (49, "bt5x", -125.3, -125.374), (50, "bt5y", 34.8, 34.8061), (51, "bt5z", 0, -0.225),
    (52, "bt6x", -32.5, -32.631), (53, "bt6y", -125.9, -125.857), (54, "bt6z", 231.6, 231.4647),
    (55, "dd1", 0, 0.0235), (56, "dd2", 0, -0.0201), (57, "dd3", 0, -0.5), (58, "dd4", 0, -0.5),
    (59, "dd5", 0, -0.5), (60, "dd6", 0, -0.2872),
)
#: Printing errors of Table 13 (No. -> note); the values are used as printed.
TABLE13_ERRATA = {18: "printed as omega4z with nominal 0: it is v4z, nominal 313 mm (Table 7); -0.5 read as its error",
                  54: "nominal 231.6 is a copy error for 0 (Table 8 erratum)"}
BOX = 0.5   # the thesis' DE box, +/-0.5 around the nominal (mm, unitless)
STATUSES = ("identifiable", "outside box", "at box", "unidentifiable")


def _our_leg(k: int) -> int:
    """0-based index of our (Table 11) leg for Table 8's leg ``k`` (1-based): leg i of Table 11 is k = i + 2."""
    return (k - 3) % 6


def _index(no: int) -> tuple[int, float]:
    """Our poe60 parameter index for Table 13 row ``no`` and the factor thesis-unit -> SI."""
    if no <= 18:   # q1 v(3), q2 v(3), q3 w(3) v(3), q4 w(3) v(3): the same order as ours
        moment = no in (10, 11, 12, 16, 17, 18)
        return no - 1, 1e-3 if moment else 1.0
    if no <= 54:
        block, rel = (18, no - 19) if no <= 36 else (36, no - 37)
        return block + 3 * _our_leg(rel // 3 + 1) + rel % 3, 1e-3
    return 54 + _our_leg(no - 54), 1e-3


def _base_of(x: np.ndarray) -> np.ndarray:
    from iwr_calib.model import se3

    T = np.eye(4)
    T[:3, :3] = se3.exp3(x[3:])
    T[:3, 3] = x[:3]
    return T


def thesis_frame(robot, data, thesis: dict) -> dict:
    """The frame {w} in S of the thesis' "before": fitted to Table 14's ``d_b`` with the nominal robot.

    ``thesis`` is :func:`iwr_calib.thesis.solidworks.thesis_errors` (``legs_b_m`` and ``poses``).
    Returns ``base`` (4x4, m), ``xyz_m``, ``rotation_rad`` and the fit residual ``d_b_rms_m``/``d_b_max_m``.
    """
    from scipy.optimize import least_squares

    from iwr_calib.model import kinematics as K

    idx = np.array([int(np.nonzero(data.extra["pose"] == p)[0][0]) for p in thesis["poses"]])
    q, T, db = data.q[idx], data.T_M_T[idx], np.asarray(thesis["legs_b_m"])
    g = robot.geometry

    def f(x):
        return (K.leg_lengths(g.copy(base=_base_of(x)), q, T) - db).ravel()

    x0 = np.concatenate([g.base[:3, 3], np.zeros(3)]) if np.any(g.base[:3, 3]) else np.array(
        [0.0, 0.643, -0.488, 0.0, 0.0, 0.0])
    s = least_squares(f, x0, x_scale=np.array([1e-3] * 3 + [1e-3] * 3))
    return {"base": _base_of(s.x), "xyz_m": s.x[:3].tolist(), "rotation_rad": float(np.linalg.norm(s.x[3:])),
            "d_b_rms_m": float(np.sqrt(np.mean(s.fun ** 2))), "d_b_max_m": float(np.max(np.abs(s.fun)))}


def nominal_frame_before(robot, data, base: np.ndarray) -> dict:
    """Errors of the nominal robot in the fixed frame ``base`` on the verification poses (summarize keys)."""
    from iwr_calib.calibrate.validate import pose_errors, summarize

    dv = data.subset(np.nonzero(data.extra["set"] == "verification")[0])
    return summarize(pose_errors(robot.geometry.copy(base=base), dv))


def table13(robot, data, noise, prior="tolerances") -> dict:
    """The 60 rows of Table 13 next to ours (poe60 on poses 1-25) with the identifiable directions named."""
    from iwr_calib.calibrate.errormodels import make_error_model
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.calibrate.thesis_models import POEModel

    sub = data.subset(np.nonzero(data.extra["set"] == "identification")[0])
    cal = calibrate(robot, sub, model="poe60", noise=noise, prior=prior)
    em = make_error_model("poe60", cal.nominal, robot.config)
    assert isinstance(em, POEModel)
    nominal = np.concatenate([em.twists[0, :3], em.twists[1, :3], em.twists[2, 3:], em.twists[2, :3],
                              em.twists[3, 3:], em.twists[3, :3], em.nominal.A.ravel(), em.nominal.B.ravel(),
                              em.nominal.leg_offsets])
    ours = nominal + cal.theta[:60]
    idl = cal.identifiability
    lost = set(idl.dropped)
    words = {idl.parameters[d].name: s for d, s in zip(idl.dropped, idl.descriptions())}
    rows = []
    for no, sym, nom, ident in THESIS_TABLE13:
        i, f = _index(no)
        p = em.parameters[i]
        thesis_nom = {54: 0.0, 18: 313.0}.get(no, float(nom))     # errata: the nominal the thesis meant
        thesis_id = float(ident) + thesis_nom - float(nom)        # its identified value on that nominal
        ours_v, cad_v = float(ours[i] / f), float(nominal[i] / f)
        off = cad_v - thesis_nom
        if i in lost:
            status, why = "unidentifiable", words[p.name]
        elif abs(abs(ident - nom) - BOX) < 1e-9:
            status = "at box"
            why = (f"the thesis' DE stopped on its +/-{BOX} bound: meaningless (CAD - Table 8 nominal "
                   f"{off:+.3f})")
        elif abs(off) > BOX:
            status = "outside box"
            why = (f"the CAD value is {off:+.3f} from Table 8's nominal, outside the thesis' +/-{BOX} box: no value "
                   f"the thesis could find is right (its error {ident - nom:+.4f})")
        else:
            status, why = "identifiable", f"CAD - Table 8 nominal {off:+.3f}, thesis error {ident - nom:+.4f}"
        if no in TABLE13_ERRATA:
            why += "; erratum: " + TABLE13_ERRATA[no] + f" (compared as {thesis_id:g})"
        rows.append({"no": no, "symbol": sym, "ours_parameter": p.name, "unit": "mm" if f == 1e-3 else "",
                     "thesis_nominal": float(nom), "thesis_identified": float(ident), "thesis_compared": thesis_id,
                     "cad_nominal": cad_v, "ours": ours_v, "difference": ours_v - thesis_id, "status": status,
                     "reason": why})
    norms = {k: float(np.linalg.norm([THESIS_TABLE13[j][3] for j in rng])) for k, rng in
             (("v1", range(0, 3)), ("v2", range(3, 6)), ("w3", range(6, 9)), ("w4", range(12, 15)))}
    count = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    return {"rows": rows, "rank": int(idl.rank), "n_parameters": int(idl.n_parameters),
            "unidentifiable": idl.descriptions(), "counts": count, "thesis_axis_norms": norms,
            "outlier_poses": [int(sub.extra["pose"][int(np.nonzero(sub.rows == o["row"])[0][0])]) for o in cal.outliers],
            "legs_rms_m": cal.fit.get("legs_rms_m")}
