"""The serial family's parts of the calibration report (:mod:`iwr_calib.present.report`, written once for every family).

What only a serial robot's page has: its summary (URDF, tip, joints, targets, prior), errors pooled
over the measured targets with the first target charted per pose, its prior (none, or its scale
and the cross-validated held-out errors of CAL.json's ``prior``, section ``prior``),
the compensation of the joint commands for the measured poses of target 1 and its skeleton in the
3-D view (:mod:`iwr_calib.serial.view`).  The IWR's leg, DE and MCMC sections have no serial
meaning and are left out.  :class:`~iwr_calib.serial.family.SerialFamily` delegates its report
methods here; :func:`write_serial_report` is the release-0.x entry point (the shared writer).

"Before" is the nominal robot with its base registered to the data in closed form, "after" the
calibrated one, exactly as ``iwr-calib validate`` (:func:`iwr_calib.serial.validation.target_before_after`).
SI inside; mm and degrees in the page.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.errors import ConfigError
from iwr_calib.present import report_html as H
from iwr_calib.present import report_sections as S
from iwr_calib.present.animation import Target
from iwr_calib.family.report_records import ReportErrors, ReportPage
from iwr_calib.present.report_view import MAX_VIEW_POSES
from iwr_calib.present.scene import DEFAULT_ERROR_SCALE, RobotScene
from iwr_calib.serial.view import SerialView

__all__ = ["report_data", "report_errors", "report_section", "summary",
           "prior_words", "prior_section", "compensation", "write_serial_report",
           "serial_pose_scene", "serial_view_html"]

#: The sections of a serial robot's report, in order.


# ----------------------------------------------------------------------------- inputs
def report_data(rob, cal, path, units: str):
    """The serial CSV ``path`` for the report of ``cal`` (its robot ``rob``); its targets must be the calibration's."""
    from iwr_calib.serial.csvdata import read_serial_csv

    data = read_serial_csv(path, rob, units)
    if data.target_numbers != cal.target_numbers:
        raise ConfigError(f"{path}: targets {_targets(data.target_numbers, data.kinds)}, the calibration has "
                          f"{_targets(cal.target_numbers, cal.target_kinds)}")
    return data


def _targets(numbers, kinds) -> str:
    return ", ".join(f"{k} ({kind})" for k, kind in zip(numbers, kinds)) or "none"


def _tool_errors(err: dict, data) -> dict:
    """Per-pose errors of target 1 in the layout of :func:`iwr_calib.calibrate.validate.pose_errors`:
    ``position_vectors`` (N,3) and ``position`` (N,) m, ``rotation`` (N,) rad (NaN: unseen or a point),
    ``rotation_vectors`` (N,3) rad for a frame target, ``predicted`` (N,4,4)."""
    from iwr_calib.present.plots import rotation_vectors

    T = err["predicted"][:, 0]
    dp = T[:, :3, 3] - data.p[:, 0]
    out = {"position_vectors": dp, "position": err["position"][:, 0], "rotation": err["rotation"][:, 0],
           "predicted": T}
    if data.kinds[0] == "frame":
        assert data.R is not None   # a frame target has rotations
        rv = np.full((data.n, 3), np.nan)
        ok = np.all(np.isfinite(data.R[:, 0]), axis=(1, 2))
        ref = np.repeat(np.eye(4)[None], data.n, axis=0)
        ref[:, :3, :3] = np.where(ok[:, None, None], data.R[:, 0], np.eye(3))
        rv[ok] = rotation_vectors(T[ok], ref[ok])
        out["rotation_vectors"] = rv
    return out


# ----------------------------------------------------------------------------- errors
def report_errors(rob, cal, data) -> ReportErrors:
    """The report's errors of calibration ``cal`` on the serial data ``data`` (before: the nominal robot
    ``rob`` with its base registered in closed form; after: the calibrated one), pooled over the targets
    for the before/after table, of the first target per pose."""
    from iwr_calib.serial.validation import target_before_after

    names = [t["name"] for t in cal.data["targets"]]
    ba, errors = target_before_after(rob, data.q, data.p, data.R, calibration=cal, names=names)
    return report_errors_of(cal, data, ba, errors)


def report_errors_of(cal, data, ba: dict | None, errors: dict) -> ReportErrors:
    """:class:`ReportErrors` of the ``(ba, errors)`` of :func:`iwr_calib.serial.validation.target_before_after`."""
    rob = cal.robot
    names = [t["name"] for t in cal.data["targets"]]
    rot = ""
    if "frame" in data.kinds:
        rot = (" Orientation error = angle between predicted and measured frames of frame targets"
               + (" (after: not fitted, the calibration measured points only)." if cal.position_only else "."))
    before, after = _tool_errors(errors["before"], data), _tool_errors(errors["after"], data)
    if cal.position_only:
        after["rotation"] = np.full(data.n, np.nan)
        after.pop("rotation_vectors", None)
    targets = [Target(nm, data.p[:, k], errors["before"]["predicted"][:, k, :3, 3],
                      errors["after"]["predicted"][:, k, :3, 3]) for k, nm in enumerate(names)]
    return ReportErrors(
        ba=ba or {}, before=before, after=after, numbers=[int(r) for r in data.rows],
        oriented=data.kinds[0] == "frame", legs=False, targets=targets,
        explanation=("Before: the nominal robot with its base registered to these data in closed form; after: the "
                     "calibrated robot. Position error = |predicted - measured| of every seen target (pooled)." + rot),
        subject=names[0], view_targets=targets, rot_before=errors["before"]["rotation"][:, 0],
        rot_after=None if cal.position_only else errors["after"]["rotation"][:, 0],
        measured_words="the measured targets",
        view=SerialView(rob.perturbed_model(rob.zero(), errors["base"]), errors["base"], data.q))


# ----------------------------------------------------------------------------- sections
def summary(d: dict, cal_path: Path) -> str:
    """Robot, tip, joints, targets, model, method, prior and the fit statistics (both families' rows)."""
    fit, ident, noise = d.get("fit") or {}, d.get("identifiability") or {}, d.get("noise") or {}
    kinds = d.get("joint_kinds") or []
    joints = ", ".join(f"{j} ({k})" for j, k in zip(d.get("joints") or [], kinds))
    targets = ", ".join(f"{t.get('name')} ({t.get('kind')}, columns x{t.get('column')}..)" for t in d.get("targets")
                        or [])
    rows = [("robot", f"{d.get('robot_name')} (family serial, URDF {(d.get('urdf') or {}).get('source')})"),
            ("tip frame", d.get("tip")), ("moving joints", joints or "-"), ("measured targets", targets or "-"),
            ("calibration file", cal_path.name), ("error model", d.get("model")),
            ("method", {"lm": "lm (least squares on the identifiable parameters)",
                        "map": "map (least squares with a Gaussian prior)"}.get(d.get("method", ""), d.get("method"))),
            ("prior", prior_words(d.get("prior"))),
            ("poses used", f"{fit.get('n_used')} of {fit.get('n_poses')}"
             + (f" ({len(d.get('outliers') or [])} outlier(s) excluded)" if d.get("outliers") else "")),
            ("parameters", f"{len(d.get('identifiable') or [])} fitted of {ident.get('n_parameters')} (rank "
                           f"{ident.get('rank')})"),
            ("stated noise", f"position {H.num(noise.get('position_m'), '.4g', 1e3)} mm, rotation "
                             f"{H.num(noise.get('rotation_rad'), '.4g', 1e6)} urad")]
    rows += S.fit_rows(fit)
    rows += S.base_rows(d, "robot root W in M (calibrated)", "registered in closed form, then identified")
    return H.table(("item", "value"), rows, left=(0, 1)) + S.chi2_note(fit)


def prior_words(prior: dict | None) -> str:
    """Which prior was used, in words."""
    if not prior:
        return "none (--prior none)"
    cv = prior.get("cross_validation")
    scale = prior.get("scale")
    groups = prior.get("scales") or {}
    if len(set(groups.values())) > 1:         # per-group scales (the serial default, --prior cv)
        what = ", ".join(f"{g} {'none' if v is None else f'{v:g}'}" for g, v in groups.items()) + \
            " x the default std"
    else:
        what = "none: plain least squares" if scale is None else f"scale {scale:g} x the default std"
    return what + (f" (chosen by {cv.get('folds')}-fold cross-validation, --prior cv)" if cv else " (--prior SCALE)")


def prior_section(d: dict) -> str:
    """The prior of CAL.json's ``prior``: its scale, the std it put on the parameters, the CV table."""
    prior = d.get("prior")
    if not prior:
        return H.p("No prior (--prior none): the identifiable parameters are fitted by least squares, the others "
                   "held at nominal.")
    parts = [H.p(f"Prior: {prior_words(prior)}. A prior theta_i ~ N(0, (scale s_i)^2) on the joint parameters "
                 "(s_i = 1 mm for placement translations, 1 mrad for placement rotations and revolute offsets, "
                 "1 mm for prismatic offsets); base and targets are free.")]
    std = prior.get("std") or {}
    if std:
        units = {p.get("name"): p.get("unit") for p in d.get("parameters") or []}
        groups: dict = {}
        for name, s in std.items():
            groups.setdefault((units.get(name), float(s)), []).append(name)
        rows = [(f"{len(v)} parameter(s) in {u}", H.num(s, ".5g", 1e3), "mm" if u == "m" else "mrad")
                for (u, s), v in sorted(groups.items(), key=lambda kv: (str(kv[0][0]), kv[0][1]))]
        parts.append(H.table(("parameters with a prior", "std", "unit"), rows, left=(0, 2)))
    cv = prior.get("cross_validation")
    if cv and isinstance(cv.get("rms_m"), dict):
        rms = cv["rms_m"]
        best = min(rms, key=lambda k: rms[k])
        groups = prior.get("scales") or {}
        if "rms_m_chosen" in cv:                  # per-group search: the choice, common or not
            vals = set(groups.values())
            best = ("inf" if None in vals else repr(float(vals.pop()))) if len(vals) == 1 else ""
        rows = [("none (least squares)" if k == "inf" else k, H.mm(v), "chosen" if k == best else "")
                for k, v in rms.items()]
        if "rms_m_chosen" in cv and not best:
            rows.append((prior_words(prior).split(" (")[0], H.mm(cv["rms_m_chosen"]), "chosen"))
        parts.append(f"<h3>Cross-validation ({cv.get('folds')} folds, seed {cv.get('seed')})</h3>")
        parts.append(H.p("Pooled held-out position error (rms over every seen target of the held-out poses) of a "
                         "calibration on the other folds, per candidate scale."))
        parts.append(H.table(("prior scale", "held-out rms (mm)", ""), rows, left=(0, 2)))
    return "\n".join(parts)


def compensation(fam, cal, dataset) -> str:
    """Nominal vs calibrated joint commands for the measured poses of target 1 (desired = measured)."""
    if dataset is None:
        return H.p("No data: no compensation table.")
    from iwr_calib.deploy.compensation_report import compensation_summary
    from iwr_calib.family.protocol import DesiredPoses

    rob = cal.robot
    seen = np.all(np.isfinite(dataset.p[:, 0]), axis=1)
    if dataset.kinds[0] == "frame" and dataset.R is not None:
        seen &= np.all(np.isfinite(dataset.R[:, 0]), axis=(1, 2))
    if not seen.any():
        return H.p("Target 1 is not seen in any pose: no compensation table.")
    nominal = fam.registered_nominal(rob, cal, dataset.q, dataset.p)
    idx = np.flatnonzero(seen)
    T = None
    full = dataset.kinds[0] == "frame" and rob.n_joints >= 6     # fewer joints cannot reach a measured 6-D pose
    if full:
        T = np.repeat(np.eye(4)[None], len(idx), axis=0)
        T[:, :3, :3], T[:, :3, 3] = dataset.R[idx, 0], dataset.p[idx, 0]
    k = cal.target_numbers[0]
    desired = DesiredPoses(T=T, p=dataset.p[idx, 0], frame=k, slot=0, start=dataset.q[idx],
                           start_names=tuple(rob.joint_names), label=f"target {k}")
    table, fig = compensation_summary(fam, rob, cal, nominal, desired)

    def num(x, scale, fmt=".4f"):
        return "-" if x is None else f"{x * scale:{fmt}}"

    mdeg = np.rad2deg(1.0) * 1e3
    rows = [("position error of sending nominal commands (mm)", num(table["nominal_commands_pos_rms_m"], 1e3),
             num(table["nominal_commands_pos_max_m"], 1e3))]
    if table["nominal_commands_rot_rms_rad"] is not None:
        rows.append(("orientation error of sending nominal commands (deg)",
                     num(table["nominal_commands_rot_rms_rad"], np.rad2deg(1.0), ".5f"),
                     num(table["nominal_commands_rot_max_rad"], np.rad2deg(1.0), ".5f")))
    for nm, unit, rms, mx in zip(table["readings"], table["units"], table["correction_rms"],
                                 table["correction_max"]):
        scale, u = (mdeg, "mdeg") if unit == "rad" else (1e3, "mm")
        rows.append((f"correction of {nm} (calibrated - nominal command, {u})", num(rms, scale, ".3f"),
                     num(mx, scale, ".3f")))
    missed = table["n_poses"] - table["n_solved"]
    note = f" {missed} pose(s) had no inverse kinematics solution within the limits and are left out." if missed else ""
    what = "poses" if full else "positions"
    if dataset.kinds[0] == "frame" and not full:
        note += f" Positions only: {rob.n_joints} joints cannot reach an arbitrary measured orientation."
    return (H.p(f"For each of the {table['n_poses']} measured {what} of {cal.data['targets'][0]['name']} (desired = "
                "the measured one): the joint commands of the calibrated robot (iwr-calib compensate) against those of "
                "the nominal robot (its base registered to these data), both by inverse kinematics started at the "
                "measured readings, and where the calibrated model says the nominal commands would put the target."
                + note)
            + H.table(("quantity", "rms", "max"), rows) + H.img(fig, "compensation per pose"))


def report_section(sid: str, page: ReportPage) -> tuple[str, str] | None:
    """``(title, HTML)`` of a serial robot's own sections; None for the shared ones."""
    if sid == "summary":
        return "Summary", summary(page.d, page.cal_path)
    if sid == "compensation":
        return "Compensation (commands for the measured poses)", compensation(page.family, page.cal, page.data)
    if sid == "prior":
        return "Prior (MAP) and its cross-validation", prior_section(page.d)
    return None


# ----------------------------------------------------------------------------- entry point
def write_serial_report(calibration_path, *, data=None, out_dir, force: bool = False, units: str = "si",
                        truth=None, view: bool = True, error_scale: float = DEFAULT_ERROR_SCALE) -> Path:
    """Write ``out_dir/report.html`` (and ``out_dir/view.html``) for a serial CAL.json; returns the report's path
    (:func:`iwr_calib.present.report.write_report` with the serial family).

    ``data``: a serial measurement CSV (``units`` si | mm-deg) with the calibration's joints and
    targets to validate on.  ``truth``: a ``truth.json`` of ``iwr-calib simulate`` (or its dict)
    to compare the parameters with.  ``view=False`` skips the 3-D view; ``error_scale``: its error
    vectors are drawn this many times their length.  Raises :class:`~iwr_calib.errors.UserError` subclasses.
    """
    from iwr_calib.family.registry import family_named
    from iwr_calib.present.report import write_report

    return write_report(calibration_path, data=data, out_dir=out_dir, force=force, units=units, truth=truth,
                        view=view, error_scale=error_scale, family=family_named("serial"))


# ----------------------------------------------------------------------------- the view alone (release-0.x)
def serial_pose_scene(cal, data, errors: dict | None, *, error_scale: float = DEFAULT_ERROR_SCALE,
                      max_poses: int = MAX_VIEW_POSES) -> tuple[RobotScene, str]:
    """(the scene, a sentence describing it) of the report's view for a loaded serial calibration ``cal``.

    ``data``: the :class:`~iwr_calib.serial.csvdata.SerialData` shown (None: the calibrated robot
    at its zero readings); ``errors``: the ``{"before", "after", "base"}`` of
    :func:`iwr_calib.serial.validation.target_before_after` on them.
    """
    from iwr_calib.family.registry import family_named
    from iwr_calib.present.report_view import pose_view

    rep = None if data is None or errors is None else report_errors_of(cal, data, None, errors)
    return pose_view(family_named("serial"), cal.robot, cal, rep, title=f"iwr-calib: {cal.robot.name} calibrated "
                                                          f"({cal.data.get('model')})",
                     error_scale=error_scale, max_poses=max_poses)


def serial_view_html(cal, data, errors: dict | None, *, error_scale: float = DEFAULT_ERROR_SCALE,
                     max_poses: int = MAX_VIEW_POSES) -> tuple[str, str]:
    """(HTML of the view, a sentence describing it): :func:`serial_pose_scene` as one offline page."""
    scene, text = serial_pose_scene(cal, data, errors, error_scale=error_scale, max_poses=max_poses)
    return scene.static_html(), text


def __getattr__(name: str):
    if name in ("SERIAL_SECTIONS", "REPORT_SECTIONS"):    # release-0.x names: the serial family's sections
        from iwr_calib.family.registry import family_named

        return family_named("serial").report_sections
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
