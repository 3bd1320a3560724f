"""``iwr-calib report``: a standalone HTML report of a calibration (CAL.json).

:func:`write_report` writes ``OUT/report.html`` (one file; figures embedded as base64 PNGs, CSS
inline, no script, no external URL: it opens offline) and ``OUT/view.html`` (the meshcat scene
of :mod:`iwr_calib.present.view`, offline too), shown in the report through ``<iframe src="view.html">``.

Sections (``id`` of each ``<section>``): ``summary`` (robot, model, method, objective, poses
used, fit statistics), ``validation`` (before/after table in the layout of thesis Table 9, mm
and degrees, on the ``data`` given; without ``data``, on the identification data when the file
named in the provenance is still there with the same SHA-256, labelled as a fit, not a
validation), ``pose-errors`` (per-pose bar charts and histograms), ``parameters`` (identified
errors and standard deviations in mm / mdeg, against the truth when one is given),
``identifiability`` (rank, condition number, O1..O5, singular values, unidentifiable directions
in words), ``outliers``, ``convergence`` (differential evolution, when used), ``posterior``
(MCMC summary and, when ``<CAL>.chain.npz`` exists, trace and corner plots), ``view`` and
``provenance`` (data file and SHA-256, versions, seed, creation time).

``pose-errors`` links every bar of the per-pose charts and every row of its per-pose table to
the 3-D view at that pose (``view.html#pose=N``, N the pose's number in the data file) and holds
the errors per measured target.  The 3-D view (:func:`iwr_calib.present.animation.pose_scene`)
steps through the poses one at a time, error vectors drawn x100 (``error_scale``).

The rooms: :mod:`~iwr_calib.present.report_html` (HTML blocks), :mod:`~iwr_calib.present.report_sections`
(the sections), this module (inputs, the 3-D view, assembly).

"Before" is the nominal robot of the calibration (``robot_config``) with its base frame
registered to the data in closed form, exactly as :func:`iwr_calib.calibrate.validate.before_after`.
Outputs are written atomically, never over an input, and over existing files only with ``force``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from iwr_calib.errors import ConfigError, DataError
from iwr_calib.files import atomic_write_text, file_sha256
from iwr_calib.present import report_html as H
from iwr_calib.present import report_sections as S
from iwr_calib.present.animation import Target
from iwr_calib.present.report_files import REPORT_NAME, VIEW_NAME, heading, identification_data, prepare_outputs, view_section
from iwr_calib.present.scene import DEFAULT_ERROR_SCALE

__all__ = ["write_report", "REPORT_NAME", "VIEW_NAME", "SECTIONS", "MAX_VIEW_POSES", "prepare_outputs",
           "identification_data", "view_section", "heading"]

SECTIONS = ("summary", "validation", "pose-errors", "compensation", "parameters", "stiffness", "uncertainty",
            "identifiability", "outliers", "convergence",
            "posterior", "view", "provenance")
MAX_VIEW_POSES = 60  # poses of the 3-D view (evenly spread when the data have more)


# ----------------------------------------------------------------------------- inputs
def _read_data(path, units: str, robot, targets=None):
    from iwr_calib.measure.load import load_dataset

    data = load_dataset(str(path), robot, units, targets=targets)
    if data.has_targets:
        return data
    if not (data.has_pose or data.has_position):
        raise DataError(f"{path}: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6) to "
                        "validate against")
    return data


def _target_views(robot, loaded, dataset, extra):
    """For a calibration with targets: a dataset of target 1 (the drawn "tool"), the before/after
    statistics per target, the nominal (registered) and calibrated geometries with their tool frame
    on target 1, and :class:`~iwr_calib.present.animation.Target` series for the other targets."""
    from iwr_calib.calibrate.target_registration import register_targets, reexpress_tool
    from iwr_calib.calibrate.validate import before_after
    from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
    from iwr_calib.measure.targets import with_targets
    from iwr_calib.model import kinematics as K
    from iwr_calib.present.animation import Target

    td = dataset.targets
    if td is None:
        raise DataError(f"{dataset.source}: the calibration has measured targets "
                        f"({', '.join(loaded.geometry.target_names)}); these data have no target columns")
    ba = before_after(robot.geometry, loaded.geometry, dataset)
    g_nom = with_targets(robot.geometry, td.targets)
    base, P = register_targets(g_nom, dataset, LASER_TRACKER)
    g_nom = g_nom.copy(base=base, targets=P)
    names = list(loaded.geometry.target_names)
    series = []
    fk_b = K.tool_poses(g_nom, dataset.q, dataset.legs, raise_on_failure=False).T_M_T
    fk_a = K.tool_poses(loaded.geometry, dataset.q, dataset.legs, raise_on_failure=False).T_M_T
    for k, t in enumerate(td.targets[1:], start=1):
        j = names.index(t.name)
        series.append(Target(t.name, td.position[:, k], (fk_b @ P[k])[:, :3, 3],
                             (fk_a @ loaded.geometry.targets[j])[:, :3, 3]))
    first = td.targets[0]
    T1_nom, T1_cal = P[0].copy(), loaded.geometry.targets[names.index(first.name)].copy()
    for T1 in (T1_nom, T1_cal):
        T1[:3, :3] = np.eye(3)        # the drawn tool takes the target's position only
    tool_data = Dataset(q=dataset.q, legs=dataset.legs, position=td.position[:, 0], rows=dataset.rows,
                        source=dataset.source, sha256=dataset.sha256)
    return (tool_data, ba, reexpress_tool(g_nom, T1_nom), reexpress_tool(loaded.geometry, T1_cal),
            series + list(extra))


def _compensation(robot, loaded, dataset) -> str:
    """Nominal vs calibrated leg commands for the measured poses, and the error of nominal commands."""
    if dataset is None or not dataset.has_pose or loaded.geometry.n_targets:
        return H.p("Needs measured full tool poses (x,y,z,qx,qy,qz,qw) of the tool itself: not available here.")
    from iwr_calib.deploy.compensation_report import compensation_summary
    from iwr_calib.family.protocol import DesiredPoses
    from iwr_calib.family.registry import family_named

    fam, carriage = family_named("iwr"), ("q1", "q2", "q3", "q4")
    readings = np.concatenate([dataset.q, dataset.legs], axis=1)
    desired = DesiredPoses(T=dataset.T_M_T, p=dataset.T_M_T[:, :3, 3], start=dataset.q, start_names=carriage,
                           kept=carriage)
    table, fig = compensation_summary(fam, robot, loaded, fam.registered_nominal(robot, loaded, readings, desired.p),
                                      desired)

    def mm(x):
        return "-" if x is None else f"{x * 1e3:.4f}"

    rows = [("leg correction (calibrated - nominal command)", mm(table["correction_rms_m"]),
             mm(table["correction_max_m"])),
            ("pose error of sending nominal commands: position", mm(table["nominal_commands_pos_rms_m"]),
             mm(table["nominal_commands_pos_max_m"]))]
    return (H.p("For each measured pose (carriage readings as measured, desired pose = the measured pose): the leg "
                "commands of the calibrated robot (iwr-calib compensate) against those of the nominal robot, and "
                "where the calibrated model says the nominal commands would put the tool.")
            + H.table(("quantity (mm)", "rms", "max"), rows) + H.img(fig, "compensation per pose"))


def _declared(loaded):
    """The targets of a loaded calibration (None without targets)."""
    if not loaded.geometry.n_targets:
        return None
    from iwr_calib.calibrate.calfile import calibration_targets

    return calibration_targets(loaded)


def _identification_data(cal_path: Path, prov: dict, robot, targets=None):
    """The identification data named in the provenance, if still there with the same hash."""
    return identification_data(cal_path, prov, lambda path, units: _read_data(path, units, robot, targets))


# ----------------------------------------------------------------------------- 3-D view
def _view_html(nominal_robot, cal_robot, ghost_geom, data, before, after, title: str, *, targets=(),
               error_scale: float = DEFAULT_ERROR_SCALE):
    """(HTML text of the pose-by-pose meshcat view, a sentence describing it)."""
    from iwr_calib.present.animation import pose_scene

    ghost = nominal_robot.with_geometry(ghost_geom)
    if data is None:
        scene = pose_scene(cal_robot, [cal_robot.home_readings()], nominal=ghost, pose_numbers=[0], title=title)
        scene.recorder.label = "home configuration (no data)"
        return scene.static_html(), "the calibrated robot (solid) and the nominal one (translucent ghost) at home."
    idx = np.arange(data.n)
    if data.n > MAX_VIEW_POSES:
        idx = np.unique(np.linspace(0, data.n - 1, MAX_VIEW_POSES).round().astype(int))
    R = np.column_stack([data.q, data.legs])[idx]
    meas = (data.T_M_T if data.has_pose else data.position)[idx]
    sub = [type(t)(t.name, np.asarray(t.measured, float)[idx],
                   None if t.before is None else np.asarray(t.before, float)[idx],
                   None if t.after is None else np.asarray(t.after, float)[idx]) for t in targets]
    scene = pose_scene(cal_robot, R, nominal=ghost, pose_numbers=[int(r) for r in np.asarray(data.rows)[idx]],
                       measured=meas, targets=sub, rot_before=before["rotation"][idx],
                       rot_after=after["rotation"][idx], error_scale=error_scale, title=title)
    text = (f"{len(idx)} of the {data.n} poses, one at a time (add #all to the view's address for all at once): "
            "the calibrated robot (solid orange), the nominal one (grey ghost), the measured tool position "
            f"(magenta) and the position errors predicted -> measured, drawn x{error_scale:g}, of the nominal "
            "robot (teal) and of the calibrated one (black); the label gives the pose number and its errors")
    return scene.static_html(), text + "."


# ----------------------------------------------------------------------------- entry point
def write_report(calibration_path, *, data=None, out_dir, force: bool = False, units: str = "si",
                 truth=None, view: bool = True, targets: Sequence = (),
                 error_scale: float = DEFAULT_ERROR_SCALE) -> Path:
    """Write ``out_dir/report.html`` (and ``out_dir/view.html``) for the calibration file
    ``calibration_path``; returns the report's path.

    ``data``: a measurement CSV (``units`` ``si`` or ``mm-deg``) to validate on (before/after
    table, per-pose errors, measured poses in the 3-D view).  ``truth``: a simulation truth
    (``truth.json`` of ``iwr-calib simulate`` or its dict) to compare the parameters with; a
    parameter entry's ``equivalent`` value, when present, is used instead of ``value``.
    ``view=False`` skips the 3-D view.  ``targets``: further measured targets
    (:class:`~iwr_calib.present.animation.Target`, one point per data row, NaN when unseen, with
    the positions the nominal and calibrated robots predict) for the per-target table and the
    view; the tool position is always the first target.  ``error_scale``: error vectors of the
    3-D view are drawn this many times their length (default 100).  Raises :class:`~iwr_calib.errors.UserError` subclasses
    (``OutputError`` for an existing output without ``force`` or an output that is an input).
    """
    import contextlib

    from iwr_calib.errors import about

    with about(data) if data is not None else contextlib.nullcontext():   # data errors name --data's file
        return _write_report(calibration_path, data=data, out_dir=out_dir, force=force, units=units, truth=truth,
                             view=view, targets=targets, error_scale=error_scale)


def _write_report(calibration_path, *, data, out_dir, force: bool, units: str, truth, view: bool,
                  targets: Sequence, error_scale: float) -> Path:
    """:func:`write_report` (its docstring)."""
    from iwr_calib.calibrate.calfile import load_calibration
    from iwr_calib.model.robot import load_robot_from_dict
    from iwr_calib.calibrate.validate import before_after, pose_errors
    from iwr_calib.calibrate.registration import register_base
    from iwr_calib.family.registry import calibration_family

    if not str(calibration_path).strip():      # Path('') is '.', which would name the directory
        raise ConfigError("calibration: empty path")
    if calibration_family(calibration_path) == "serial":      # a plain serial robot: present.serial_report
        from iwr_calib.present.serial_report import write_serial_report

        return write_serial_report(calibration_path, data=data, out_dir=out_dir, force=force, units=units,
                                   truth=truth, view=view, error_scale=error_scale)
    cal_path, truth_d, inputs, report_path, view_path = prepare_outputs(
        calibration_path, data=data, out_dir=out_dir, force=force, units=units, truth=truth, view=view,
        extra_inputs=[S.chain_path(Path(calibration_path))])
    loaded = load_calibration(cal_path)
    d = loaded.data
    nominal_robot = load_robot_from_dict(loaded.robot_config, f"{cal_path}: robot_config")
    cal_robot = nominal_robot.with_geometry(loaded.geometry)
    kinds = tuple(loaded.geometry.kinds)

    dataset, data_sha, what, data_label = None, None, "", ""
    if data is not None:
        dataset = _read_data(data, units, nominal_robot, _declared(loaded))
        data_sha = dataset.sha256 or file_sha256(data)
        what = f"validation on {dataset.n} poses of {Path(data).name}"
        data_label = "validation data"
    ident_data, ident_path = (None, None)
    if dataset is None:
        ident_data, ident_path = _identification_data(cal_path, d.get("provenance") or {}, nominal_robot,
                                                      _declared(loaded))
        if ident_data is not None:
            dataset = ident_data
            what = f"fit on the {dataset.n} identification poses of {ident_path.name} (not a validation)"
            data_label = "identification data"

    parts = heading(d, cal_path, SECTIONS)

    def section(sid: str, title: str, body: str) -> None:
        parts.append(H.section(sid, title, body))

    section("summary", "Summary", S.summary(d, cal_path))

    before = after = None
    # the ghost of the 3-D view without data: the nominal robot where the calibration registered it
    g0 = nominal_robot.geometry.copy(base=_pose_matrix(d["nominal_base"])) if d.get("nominal_base") \
        else nominal_robot.geometry
    cal_geometry = loaded.geometry
    if dataset is not None and loaded.geometry.n_targets:
        # measured targets: the first is drawn as "the tool" (the robots' tool frames moved onto it),
        # every target gets its row in the per-target table
        dataset, ba, g0, cal_geometry, targets = _target_views(nominal_robot, loaded, dataset, list(targets))
        cal_robot = nominal_robot.with_geometry(cal_geometry)
    if dataset is not None:
        if not loaded.geometry.n_targets:
            ba = before_after(nominal_robot.geometry, loaded.geometry, dataset)
            g0 = nominal_robot.geometry.copy(base=register_base(nominal_robot.geometry, dataset.q, dataset.legs,
                                                                dataset.position))
        before = pose_errors(g0, dataset)
        after = pose_errors(cal_geometry, dataset)
        if dataset.has_pose:
            from iwr_calib.present.plots import rotation_vectors

            before["rotation_vectors"] = rotation_vectors(before["predicted"], dataset.T_M_T)
            after["rotation_vectors"] = rotation_vectors(after["predicted"], dataset.T_M_T)
        body = [H.p(f"{what.capitalize()}. Before: the nominal robot with its base frame registered to these data in "
                   "closed form; after: the calibrated robot. Position error = |predicted - measured| of the tool "
                   "position; orientation error = angle of the rotation between predicted and measured tool "
                   "frames; leg error = leg length predicted from the measured pose minus the reading."),
                S.ba_table(ba)]
        nb, na = ba["before"], ba["after"]
        if nb.get("n_closed", dataset.n) < dataset.n or (na and na.get("n_closed", dataset.n) < dataset.n):
            body.append(H.p(f"Loops closed: before {nb.get('n_closed')}, after {na.get('n_closed')} of {dataset.n} "
                           "poses (the others are left out of the statistics).", "note warn"))
        section("validation", f"Before / after calibration ({data_label})", "\n".join(body))
        labels = [int(r) for r in dataset.rows]
        href = f"{VIEW_NAME}#pose={{}}" if view else "#pose-{}"
        tool = Target("tool", dataset.position, before["predicted"][:, :3, 3], after["predicted"][:, :3, 3])
        for t in targets:
            if np.shape(t.measured) != (dataset.n, 3):
                raise DataError(f"target {t.name!r}: {np.shape(t.measured)} points for the {dataset.n} data rows")
        section("pose-errors", "Errors per pose",
                H.p("One bar group per pose, labelled with its number in the data file; before above, after below, "
                    "each on its own scale. "
                    + ("Click a bar group (or a pose number in the table) to open the 3-D view at that pose."
                       if view else "Each bar group links to its row of the table below."))
                + S.pose_error_plots(before, after, labels, dataset.has_pose, data_label, href=href)
                + "<h3>Errors per measured target</h3>" + S.target_table([tool, *targets])
                + "<h3>Errors of each pose</h3>"
                + S.pose_table(labels, before, after, dataset.has_pose, href if view else None))
    else:
        section("validation", "Before / after calibration",
                H.p("No data given (iwr-calib report CAL.json --data DATA.csv), and the identification data named "
                   "in the calibration's provenance were not found with the same SHA-256: no before/after table."))
        section("pose-errors", "Errors per pose", H.p("No data: no per-pose errors."))

    section("compensation", "Compensation (commands for the measured poses)", _compensation(nominal_robot, loaded,
                                                                                        dataset))
    section("parameters", "Identified parameters", S.parameters(d, truth_d, kinds))
    from iwr_calib.present.report_stiffness import stiffness_section

    section("stiffness", "Stiffness (the robot under load)", stiffness_section(d, cal_robot))
    from iwr_calib.present.report_uncertainty import uncertainty_section

    section("uncertainty", "Predicted uncertainty over the workspace", uncertainty_section(loaded, cal_robot))
    section("identifiability", "Identifiability", S.identifiability(d))
    section("outliers", "Outliers", S.outliers(d))
    section("convergence", "Convergence (differential evolution)", S.convergence(d))
    post_html, _ = S.posterior(d, cal_path, kinds)
    section("posterior", "Posterior (MCMC)", post_html)

    scene_html, view_text = None, ""
    if view_path is not None:
        scene_html, view_text = _view_html(nominal_robot, cal_robot, g0, dataset, before, after,
                                           f"iwr-calib: {d.get('robot_name')} calibrated ({d.get('model')})",
                                           targets=targets, error_scale=error_scale)
    section("view", "3-D view", view_section(scene_html, view_text, view_path, force=force, inputs=inputs))
    section("provenance", "Provenance", S.provenance(d, cal_path, data, data_sha, ident_path))
    return atomic_write_text(report_path, H.document(f"iwr-calib report: {cal_path.name}", parts), force=force,
                             inputs=inputs)


def _pose_matrix(p: dict) -> np.ndarray:
    from iwr_calib.model import se3

    T = np.eye(4)
    T[:3, :3] = se3.quat_to_matrix(np.array(p["quat"], float))
    T[:3, 3] = p["xyz"]
    return T
