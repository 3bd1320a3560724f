"""``iwr-calib report`` of a serial calibration (CAL.json with ``robot: "serial"``).

:func:`write_serial_report` writes ``OUT/report.html`` with the machinery of the IWR report
(:mod:`~iwr_calib.present.report`, :mod:`~iwr_calib.present.report_sections`,
:mod:`~iwr_calib.present.report_html`) and the sections that apply to a serial robot (``id`` of
each ``<section>``, :data:`SERIAL_SECTIONS`): ``summary`` (robot, tip, joints, targets, model,
method, prior, fit statistics), ``validation`` (before/after position and orientation errors
pooled over the targets, on ``data``, else on the identification data when the file named in
the provenance is still there with the same SHA-256, labelled as a fit), ``pose-errors``
(per-pose charts of target 1, a table per target and per pose), ``parameters`` (identified
errors and standard deviations in mm / mdeg, structured identities ``joint.kind.axis``),
``prior`` (none, or its scale and the cross-validated held-out errors of CAL.json's ``prior``),
``compensation`` (nominal vs calibrated joint commands for the measured poses of target 1 and the
predicted error of sending the nominal ones, :mod:`~iwr_calib.deploy.compensation_report`),
``identifiability``, ``outliers``, ``view`` (the 3-D view of :mod:`~iwr_calib.present.serial_view`)
and ``provenance``.  The IWR's leg, DE and MCMC sections have no serial meaning and are left out.

"Before" is the nominal robot with its base registered to the data in closed form, "after" the
calibrated one, exactly as ``iwr-calib validate`` (:func:`iwr_calib.serial.validation.target_before_after`).
SI inside; mm and degrees in the page.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.errors import ConfigError
from iwr_calib.files import atomic_write_text, file_sha256
from iwr_calib.present import report_html as H
from iwr_calib.present import report_sections as S
from iwr_calib.present.scene import DEFAULT_ERROR_SCALE

__all__ = ["write_serial_report", "SERIAL_SECTIONS"]

SERIAL_SECTIONS = ("summary", "validation", "pose-errors", "compensation", "parameters", "prior", "identifiability", "outliers",
                   "view", "provenance")


# ----------------------------------------------------------------------------- inputs
def _read(cal, path, units: str):
    """The serial CSV ``path`` for the calibration's robot; its targets must be the calibration's."""
    from iwr_calib.serial.csvdata import read_serial_csv

    data = read_serial_csv(path, cal.robot, units)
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


def outliers(d: dict) -> str:
    """Rows excluded from the fit, their scores and residuals (per seen target: mm, and deg for frames)."""
    outs = d.get("outliers") or []
    if not outs:
        return H.p("No pose was rejected as an outlier.")
    kinds = {t.get("kind") for t in d.get("targets") or []}
    per = 6 if kinds == {"frame"} else 3 if kinds == {"point"} else 0
    rows = []
    for o in outs:
        r = np.array(o.get("residuals") or [], float)
        if per and len(r) % per == 0:
            groups = r.reshape(-1, per)
            res = "; ".join(", ".join(f"{v * 1e3:.4f}" for v in g[:3]) + " mm"
                            + ("" if per == 3 else " / " + ", ".join(f"{np.degrees(v):.5f}" for v in g[3:]) + " deg")
                            for g in groups)
        else:
            res = ", ".join(f"{v:.4g}" for v in r) + f" ({o.get('units', 'SI')})"
        rows.append((o.get("row"), H.num(o.get("score"), ".1f"), res))
    return (H.p("Data rows (1-based, the header not counted) excluded from the fit; score = largest residual in "
                "robust standard deviations; residuals predicted - measured per seen target.")
            + H.table(("data row", "score", "residuals"), rows, left=(2,)))


def compensation(cal, dataset) -> str:
    """Nominal vs calibrated joint commands for the measured poses of target 1 (desired = measured)."""
    if dataset is None:
        return H.p("No data: no compensation table.")
    from iwr_calib.deploy.compensation_report import compensation_summary
    from iwr_calib.family.protocol import DesiredPoses
    from iwr_calib.family.registry import family_named

    rob = cal.robot
    seen = np.all(np.isfinite(dataset.p[:, 0]), axis=1)
    if dataset.kinds[0] == "frame" and dataset.R is not None:
        seen &= np.all(np.isfinite(dataset.R[:, 0]), axis=(1, 2))
    if not seen.any():
        return H.p("Target 1 is not seen in any pose: no compensation table.")
    fam = family_named("serial")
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


# ----------------------------------------------------------------------------- entry point
def write_serial_report(calibration_path, *, data=None, out_dir, force: bool = False, units: str = "si",
                        truth=None, view: bool = True, error_scale: float = DEFAULT_ERROR_SCALE) -> Path:
    """Write ``out_dir/report.html`` (and ``out_dir/view.html``) for a serial CAL.json; returns the report's path.

    ``data``: a serial measurement CSV (``units`` si | mm-deg) with the calibration's joints and
    targets to validate on.  ``truth``: a ``truth.json`` of ``iwr-calib simulate`` (or its dict)
    to compare the parameters with.  ``view=False`` skips the 3-D view; ``error_scale``: its error
    vectors are drawn this many times their length.  Raises :class:`~iwr_calib.errors.UserError` subclasses.
    """
    from iwr_calib.present.animation import Target
    from iwr_calib.present.report_files import VIEW_NAME, heading, identification_data, prepare_outputs, view_section
    from iwr_calib.serial.calfile import load_serial_calibration
    from iwr_calib.serial.validation import target_before_after

    cal_path, truth_d, inputs, report_path, view_path = prepare_outputs(
        calibration_path, data=data, out_dir=out_dir, force=force, units=units, truth=truth, view=view)
    cal = load_serial_calibration(cal_path)
    d = cal.data
    dataset, what, label, ident_path = None, "", "", None
    if data is not None:
        dataset = _read(cal, data, units)
        what, label = f"validation on {dataset.n} poses of {Path(data).name}", "validation data"
    else:
        dataset, ident_path = identification_data(cal_path, d.get("provenance") or {},
                                                  lambda path, u: _read(cal, path, u))
        if dataset is not None:
            what = f"fit on the {dataset.n} identification poses of {ident_path.name} (not a validation)"
            label = "identification data"
    parts = heading(d, cal_path, SERIAL_SECTIONS)
    parts.append(H.section("summary", "Summary", summary(d, cal_path)))
    names = [t["name"] for t in d["targets"]]
    errors = None
    if dataset is not None:
        ba, errors = target_before_after(cal.robot, dataset.q, dataset.p, dataset.R, calibration=cal, names=names)
        rot = ""
        if "frame" in dataset.kinds:
            rot = (" Orientation error = angle between predicted and measured frames of frame targets"
                   + (" (after: not fitted, the calibration measured points only)." if cal.position_only else "."))
        body = H.p(f"{what.capitalize()}. Before: the nominal robot with its base registered to these data in "
                   "closed form; after: the calibrated robot. Position error = |predicted - measured| of every "
                   "seen target (pooled)." + rot) + S.ba_table(ba, "serial")
        parts.append(H.section("validation", f"Before / after calibration ({label})", body))
        before, after = _tool_errors(errors["before"], dataset), _tool_errors(errors["after"], dataset)
        if cal.position_only:
            after["rotation"] = np.full(dataset.n, np.nan)
            after.pop("rotation_vectors", None)
        frame = dataset.kinds[0] == "frame"
        labels = [int(r) for r in dataset.rows]
        targets = [Target(nm, dataset.p[:, k], errors["before"]["predicted"][:, k, :3, 3],
                          errors["after"]["predicted"][:, k, :3, 3]) for k, nm in enumerate(names)]
        href = f"{VIEW_NAME}#pose={{}}" if view else "#pose-{}"
        parts.append(H.section(
            "pose-errors", "Errors per pose",
            H.p(f"Errors of {names[0]}: one bar group per pose, labelled with its number in the data file; before "
                "above, after below, each on its own scale. "
                + ("Click a bar group (or a pose number in the table) to open the 3-D view at that pose."
                   if view else "Each bar group links to its row of the table below."))
            + S.pose_error_plots(before, after, labels, frame, label, href=href, legs=False)
            + "<h3>Errors per measured target</h3>" + S.target_table(targets)
            + f"<h3>Errors of each pose ({H.esc(names[0])})</h3>"
            + S.pose_table(labels, before, after, frame, href if view else None)))
    else:
        parts.append(H.section("validation", "Before / after calibration", H.p(
            "No data given (iwr-calib report CAL.json --data DATA.csv), and the identification data named in the "
            "calibration's provenance were not found with the same SHA-256: no before/after table.")))
        parts.append(H.section("pose-errors", "Errors per pose", H.p("No data: no per-pose errors.")))
    parts.append(H.section("compensation", "Compensation (commands for the measured poses)", compensation(cal, dataset)))
    parts.append(H.section("parameters", "Identified parameters", S.parameters(d, truth_d, None)))
    parts.append(H.section("prior", "Prior (MAP) and its cross-validation", prior_section(d)))
    parts.append(H.section("identifiability", "Identifiability", S.identifiability(d)))
    parts.append(H.section("outliers", "Outliers", outliers(d)))
    scene_html, text = None, ""
    if view_path is not None:
        from iwr_calib.present.serial_view import serial_view_html

        scene_html, text = serial_view_html(cal, dataset, errors, error_scale=error_scale)
    parts.append(H.section("view", "3-D view", view_section(scene_html, text, view_path, force=force, inputs=inputs)))
    data_sha = file_sha256(data) if data is not None else None
    parts.append(H.section("provenance", "Provenance", S.provenance(d, cal_path, data, data_sha, ident_path)))
    return atomic_write_text(report_path, H.document(f"iwr-calib report: {cal_path.name}", parts), force=force,
                             inputs=inputs)
