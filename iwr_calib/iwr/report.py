"""The IWR's parts of the calibration report (:mod:`iwr_calib.present.report`, written once for every family).

What only the IWR's page has: its summary (config, objective, leg noise), the per-pose leg errors,
measured targets drawn with the tool frame moved onto the first one, the compensation of the leg
commands (carriage held as measured), the stiffness and the deflection map, the 95 % radius map
of the predicted tool position, the outliers' leg residuals, and its robot drawn with meshes in
the 3-D view (:func:`iwr_calib.present.animation.draw_pose_robots`).  :class:`~iwr_calib.iwr.family.IWRFamily`
delegates its report methods here.

"Before" is the nominal robot of the calibration (``robot_config``) with its base frame registered
to the data in closed form, exactly as :func:`iwr_calib.calibrate.validate.before_after`.  SI inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.errors import DataError
from iwr_calib.present import report_html as H
from iwr_calib.present import report_sections as S
from iwr_calib.present.animation import Target
from iwr_calib.family.report_records import DrawnRobots, ReportErrors, ReportPage

CARRIAGE = ("q1", "q2", "q3", "q4")


@dataclass
class IWRView:
    """The IWR's drawing state of a report's view: the nominal ghost and the calibrated robot as drawn
    (their tool frame on the first measured target when the calibration has targets), the readings (N,10)."""

    ghost: object
    calibrated: object
    readings: np.ndarray | None = None


# ----------------------------------------------------------------------------- inputs
def _declared(cal):
    """The targets of a loaded calibration (None without targets)."""
    if not cal.geometry.n_targets:
        return None
    from iwr_calib.calibrate.calfile import calibration_targets

    return calibration_targets(cal)


def report_data(rob, cal, path, units: str):
    """The measurement CSV ``path`` for the report of ``cal`` (its declared targets); it must hold measured
    tool poses, positions, wire lengths or targets."""
    from iwr_calib.measure.load import load_dataset

    data = load_dataset(str(path), rob, units, targets=_declared(cal))
    if data.has_targets:
        return data
    if not (data.has_pose or data.has_position):
        raise DataError(f"{path}: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6) to "
                        "validate against")
    return data


def _pose_matrix(p: dict) -> np.ndarray:
    from iwr_calib.model import se3

    T = np.eye(4)
    T[:3, :3] = se3.quat_to_matrix(np.array(p["quat"], float))
    T[:3, 3] = p["xyz"]
    return T


def _target_views(robot, loaded, dataset):
    """For a calibration with targets: a dataset of target 1 (the drawn "tool"), the before/after
    statistics per target, the nominal (registered) and calibrated geometries with their tool frame
    on target 1, and :class:`~iwr_calib.present.animation.Target` series for the other targets."""
    from iwr_calib.calibrate.target_registration import register_targets, reexpress_tool
    from iwr_calib.calibrate.validate import before_after
    from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
    from iwr_calib.measure.targets import with_targets
    from iwr_calib.model import kinematics as K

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
    return tool_data, ba, reexpress_tool(g_nom, T1_nom), reexpress_tool(loaded.geometry, T1_cal), series


EXPLANATION = ("Before: the nominal robot with its base frame registered to these data in closed form; after: the "
               "calibrated robot. Position error = |predicted - measured| of the tool position; orientation error = "
               "angle of the rotation between predicted and measured tool frames; leg error = leg length predicted "
               "from the measured pose minus the reading.")


def report_errors(rob, cal, dataset) -> ReportErrors:
    """The report's errors of calibration ``cal`` on ``dataset``: before (the nominal robot ``rob``, base
    registered in closed form) and after; with measured targets the first is drawn as the tool (the robots'
    tool frames moved onto it) and every target gets its row in the per-target table."""
    from iwr_calib.calibrate.registration import register_base
    from iwr_calib.calibrate.validate import before_after, pose_errors

    series: list[Target] = []
    if cal.geometry.n_targets:
        dataset, ba, g0, g_cal, series = _target_views(rob, cal, dataset)
    else:
        ba = before_after(rob.geometry, cal.geometry, dataset)
        g0 = rob.geometry.copy(base=register_base(rob.geometry, dataset.q, dataset.legs, dataset.position))
        g_cal = cal.geometry
    before, after = pose_errors(g0, dataset), pose_errors(g_cal, dataset)
    if dataset.has_pose:
        from iwr_calib.present.plots import rotation_vectors

        before["rotation_vectors"] = rotation_vectors(before["predicted"], dataset.T_M_T)
        after["rotation_vectors"] = rotation_vectors(after["predicted"], dataset.T_M_T)
    tool = Target("tool", dataset.position, before["predicted"][:, :3, 3], after["predicted"][:, :3, 3])
    view = IWRView(rob.with_geometry(g0), rob.with_geometry(g_cal), np.column_stack([dataset.q, dataset.legs]))
    return ReportErrors(ba=ba, before=before, after=after, numbers=[int(r) for r in dataset.rows],
                        oriented=bool(dataset.has_pose), legs=bool(dataset.has_pose), targets=[tool, *series],
                        explanation=EXPLANATION, measured=dataset.T_M_T if dataset.has_pose else dataset.position,
                        view_targets=[tool, *series], rot_before=before["rotation"], rot_after=after["rotation"],
                        view=view)


# ----------------------------------------------------------------------------- sections
def summary(d: dict, cal_path: Path) -> str:
    """Robot (config), model, method, objective, poses used, noise (leg, position, rotation) and the fit."""
    fit = d.get("fit") or {}
    ident = d.get("identifiability") or {}
    cfg = d.get("robot_config") or {}
    noise = d.get("noise") or {}
    rows = [("robot", f"{d.get('robot_name')} (config '{cfg.get('name')}', family {d.get('robot')})"),
            ("calibration file", cal_path.name),
            ("error model", d.get("model")), ("method", d.get("method")),
            ("objective", {"inverse": "inverse (leg lengths from measured poses)",
                           "forward": "forward (tool poses from the ten readings)"}.get(d.get("objective", ""),
                                                                                      d.get("objective"))),
            ("poses used", f"{fit.get('n_used')} of {fit.get('n_poses')}"
             + (f" ({len(d.get('outliers') or [])} outlier(s) excluded)" if d.get("outliers") else "")),
            ("parameters", f"{ident.get('rank')} identifiable of {ident.get('n_parameters')}"),
            ("stated noise", f"leg {H.num(noise.get('leg_m'), '.4g', 1e3)} mm, position "
                             f"{H.num(noise.get('position_m'), '.4g', 1e3)} mm, rotation "
                             f"{H.num(noise.get('rotation_rad'), '.4g', 1e6)} urad")]
    rows += S.fit_rows(fit)
    rows += S.base_rows(d, "base S in M", "registered in closed form, then identified")
    return H.table(("item", "value"), rows, left=(0, 1)) + S.chi2_note(fit)


def outliers(d: dict) -> str:
    """Rows excluded from the fit, their scores and residuals (legs l1..l6 in mm, or the pose in mm and deg)."""
    outs = d.get("outliers") or []
    if not outs:
        return H.p("No pose was rejected as an outlier.")
    rows = []
    for o in outs:
        r = np.array(o.get("residuals") or [], float)
        units = str(o.get("units", ""))
        if "legs" in units or len(r) == 6 and "rx" not in units:
            res = ", ".join(f"{v * 1e3:.4f}" for v in r) + " mm (l1..l6)"
        else:
            res = ", ".join(f"{v * 1e3:.4f}" for v in r[:3]) + " mm"
            if len(r) > 3:
                res += "; " + ", ".join(f"{math.degrees(v):.5f}" for v in r[3:]) + " deg"
        rows.append((o.get("row"), H.num(o.get("score"), ".1f"), res))
    return (H.p("Data rows (1-based, the header not counted) excluded from the fit; score = largest residual in "
                "robust standard deviations; residuals in physical units.")
            + H.table(("data row", "score", "residuals"), rows, left=(2,)))


def compensation(fam, rob, cal, dataset) -> str:
    """Nominal vs calibrated leg commands for the measured poses, and the error of nominal commands."""
    if dataset is None or not dataset.has_pose or cal.geometry.n_targets:
        return H.p("Needs measured full tool poses (x,y,z,qx,qy,qz,qw) of the tool itself: not available here.")
    from iwr_calib.deploy.compensation_report import compensation_summary
    from iwr_calib.family.protocol import DesiredPoses

    readings = np.concatenate([dataset.q, dataset.legs], axis=1)
    desired = DesiredPoses(T=dataset.T_M_T, p=dataset.T_M_T[:, :3, 3], start=dataset.q, start_names=CARRIAGE,
                           kept=CARRIAGE)
    table, fig = compensation_summary(fam, rob, cal, fam.registered_nominal(rob, cal, readings, desired.p),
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


def _drawn_calibrated(page: ReportPage):
    """The calibrated robot as the view draws it (tool frame on target 1 with measured targets)."""
    return page.errors.view.calibrated if page.errors is not None else page.rob.with_geometry(page.cal.geometry)


def report_section(sid: str, page: ReportPage) -> tuple[str, str] | None:
    """``(title, HTML)`` of the IWR's own sections; None for the shared ones."""
    d, kinds = page.d, tuple(page.cal.geometry.kinds)
    if sid == "summary":
        return "Summary", summary(d, page.cal_path)
    if sid == "compensation":
        return "Compensation (commands for the measured poses)", compensation(page.family, page.rob, page.cal, page.data)
    if sid == "parameters":       # the carriage joints' kinds tell a twist's units
        return "Identified parameters", S.parameters(d, page.truth, kinds)
    if sid == "stiffness":        # the shared table and Publication 4's deflection map
        from iwr_calib.present.report_stiffness import deflection_section, stiffness_section

        body = [stiffness_section(d), deflection_section(d, _drawn_calibrated(page))]
        return "Stiffness (the robot under load)", "\n".join(b for b in body if b)
    if sid == "outliers":
        return "Outliers", outliers(d)
    if sid == "posterior":
        return "Posterior (MCMC)", S.posterior(d, page.cal_path, kinds)[0]
    return None


# ----------------------------------------------------------------------------- 3-D view
def draw_report_robots(scene, rob, cal, view: IWRView | None, idx, numbers) -> DrawnRobots:
    """The calibrated IWR (solid) and the nominal one (ghost) at rows ``idx`` of the view's readings, or,
    without data (``view`` None), at home (the ghost where the calibration registered it)."""
    from iwr_calib.present.animation import draw_pose_robots

    if view is None:
        g0 = rob.geometry.copy(base=_pose_matrix(cal.data["nominal_base"])) if cal.data.get("nominal_base") \
            else rob.geometry
        calibrated = rob.with_geometry(cal.geometry)
        drawn, groups, _, _ = draw_pose_robots(scene, calibrated, [calibrated.home_readings()], [0],
                                               nominal=rob.with_geometry(g0))
        return DrawnRobots(drawn, groups, "the calibrated robot (solid) and the nominal one (translucent ghost) at "
                                          "home", label="home configuration (no data)")
    assert view.readings is not None   # a view with data has its readings
    drawn, groups, _, _ = draw_pose_robots(scene, view.calibrated, view.readings[idx], numbers, nominal=view.ghost)
    return DrawnRobots(drawn, groups, "the calibrated robot (solid orange), the nominal one (grey ghost)")
