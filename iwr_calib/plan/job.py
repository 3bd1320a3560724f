"""The ``iwr-calib plan`` job: options in, plan CSV, JSON, curve CSV and PNG out.

Files written (every one checked before anything is computed, atomically, never over an input):

* ``OUT`` (e.g. ``plan.csv``): columns ``q1..q4, l1..l6`` (SI: m, rad), the kept poses of
  ``--fixed`` first, then the planned ones in the order they were chosen;
* ``OUT.json`` beside it (``plan.json``): predicted accuracies, the curve, identifiable
  parameters, settings (:meth:`iwr_calib.plan.campaign.PlanResult.to_dict`);
* ``<stem>_curve.csv`` and ``<stem>_curve.png``: predicted accuracy against the number of poses;
* with ``view``: ``<stem>_view.html``, the planned and random tool poses in 3-D (meshcat, offline);
* with ``report``: ``<stem>_report.html`` (or the path given), one self-contained page with the
  summary, the curve and the 3-D scene (:mod:`iwr_calib.present.plan_report`).

Serial robots (``--robot`` an example-robot-data name or a URDF): :mod:`iwr_calib.plan.serial_job`
writes the same files, the plan's columns being the moving joints.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.model.workspace import Configurations


def output_paths(out: str, view: bool = False, report: str | bool | None = None) -> dict:
    """``{"plan", "json", "curve_csv", "curve_png"[, "view"][, "report"]}`` paths for ``--out``.

    ``report``: True for ``<stem>_report.html``, or the report's path.
    """
    p = Path(out)
    stem = p.with_suffix("") if p.suffix else p
    paths = {"plan": p, "json": stem.with_suffix(".json"), "curve_csv": Path(f"{stem}_curve.csv"),
             "curve_png": Path(f"{stem}_curve.png")}
    if view:
        paths["view"] = Path(f"{stem}_view.html")
    if report:
        paths["report"] = Path(f"{stem}_report.html") if report is True else Path(report)
    return paths


def check_outputs(out: str, paths: dict, inputs, force: bool) -> None:
    """Every output of a plan is writable, distinct and not an input (before anything is computed)."""
    from iwr_calib.files import check_output_path

    if str(paths["plan"]) in (str(paths["json"]), str(paths["curve_csv"])):
        raise UserError(f"--out {out}: give the plan a .csv name")
    names = [str(Path(p).resolve()) for p in paths.values()]
    if len(set(names)) != len(names):
        raise UserError(f"--report {paths.get('report')}: the report must not be another output of the plan")
    for p in paths.values():
        check_output_path(p, inputs=inputs, force=force)


def write_side_files(res, paths: dict, *, title: str, seed: int, settings: dict, force: bool, inputs) -> None:
    """Write everything beside the plan CSV: JSON, curve CSV and PNG, and the view / report asked for."""
    from iwr_calib.files import atomic_write_text
    from iwr_calib.present.plan_plots import plot_accuracy_curve

    d = res.to_dict()
    d["settings"].update(settings, files={k: str(v) for k, v in paths.items()})
    atomic_write_text(paths["json"], json.dumps(d, indent=1) + "\n", force=force, inputs=inputs)
    rows = [(e["n_poses"], e["n_new"], e["plan_rms_m"], e["random_median_rms_m"]) for e in res.curve]
    atomic_write_text(paths["curve_csv"], _csv_text(["n_poses", "n_new", "plan_rms_m", "random_median_rms_m"], rows),
                      force=force, inputs=inputs)
    plot_accuracy_curve(res.curve, planned=len(res.readings()), path=paths["curve_png"], force=force, inputs=inputs,
                        title=title)
    if "view" in paths:
        from iwr_calib.present.plan_view import plan_scene

        atomic_write_text(paths["view"], plan_scene(res, seed=seed).static_html(), force=force, inputs=inputs)
    if "report" in paths:
        from iwr_calib.present.plan_report import plan_report_html

        atomic_write_text(paths["report"], plan_report_html(res, seed=seed, plan_path=paths["plan"]),
                          force=force, inputs=inputs)


def load_fixed(path: str, robot, units: str = "si") -> Configurations:
    """Configurations of a measurement CSV (its ``q1..q4, l1..l6``) with their nominal tool poses.

    Rows whose loops cannot be closed are an error naming the rows.
    """
    from iwr_calib.measure.load import load_dataset
    from iwr_calib.model import kinematics as K

    data = load_dataset(path, robot, units)
    if data.legs is None:
        raise DataError(f"{path}: header: no leg readings l1..l6")
    fk = K.tool_poses(robot.geometry, data.q, data.legs, data.T_M_T if data.has_pose else None,
                      raise_on_failure=False)
    if not np.all(fk.converged):
        rows = [int(r) for r in data.rows[~fk.converged]]
        raise DataError(f"{path}: row(s) {', '.join(map(str, rows[:10]))}: the loops cannot be closed with the "
                        "nominal robot (outside the workspace or at a singularity?)")
    return Configurations(q=data.q, legs=data.legs, T_M_T=fk.T_M_T)


def _csv_text(header: list[str], rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if v is None else repr(float(v)) if isinstance(v, float) else v for v in r])
    return buf.getvalue()


def plan_file(out: str, n: int, *, robot: str | None = None, criterion: str = "d", candidates: int = 2000,
              seed: int = 0, fixed: str | None = None, exclude: str | None = None, model: str = "full",
              position_only: bool = False, noise: Noise = LASER_TRACKER, leg_noise: float = 0.0,
              targets: str | None = None, units: str = "si", heldout: int = 300, n_random: int = 20,
              curve_points: int = 8, max_condition: float | None = None, view: bool = False,
              report: str | bool | None = None, tip: str | None = None, force: bool = False):
    """Plan ``n`` new poses and write the files listed in the module docstring.

    Returns ``(PlanResult, paths dict)``.  ``exclude``: see
    :func:`iwr_calib.plan.problem.parse_region`; ``targets``: a targets YAML
    (:func:`iwr_calib.measure.targets.load_targets`): plan for measuring those targets.
    ``max_condition``: bound on the hexapod's condition number (default 20).  A serial ``robot``
    goes to :func:`iwr_calib.plan.serial_job.plan_serial_file` (``tip``, ``model`` ``offsets``).
    """
    from iwr_calib.serial.family import refuse_serial_options, robot_family

    if robot_family(robot) == "serial":
        from iwr_calib.plan.serial_job import plan_serial_file

        return plan_serial_file(out, n, robot=robot, tip=tip, criterion=criterion, candidates=candidates, seed=seed,
                                fixed=fixed, exclude=exclude, model=model, position_only=position_only, noise=noise,
                                leg_noise=leg_noise, targets=targets, units=units, heldout=heldout,
                                n_random=n_random, curve_points=curve_points, max_condition=max_condition,
                                view=view, report=report, force=force)
    refuse_serial_options(tip=tip, model=model)
    from iwr_calib.calibrate.pipeline import input_files, robot_for
    from iwr_calib.measure.csvio import write_measurements, Measurements
    from iwr_calib.plan.campaign import plan_poses
    from iwr_calib.plan.region import parse_region

    max_condition = 20.0 if max_condition is None else max_condition
    rob = robot_for(robot)
    inputs = input_files(rob, fixed, targets)
    paths = output_paths(out, view, report)
    check_outputs(out, paths, inputs, force)
    home = dict(zip(("q1", "q2", "q3", "q4"), rob.home_readings()[:4]))
    region = parse_region(exclude, rob.ranges, home)
    if units == "mm-deg" and region:
        raise UserError("--exclude takes SI values (m, rad); --units applies to --fixed only, use --units si")
    fx = load_fixed(fixed, rob, units) if fixed else None
    declared = None
    if targets:
        from iwr_calib.measure.targets import load_targets

        declared = load_targets(targets)
    res = plan_poses(rob, n, criterion=criterion, model=model, position_only=position_only, noise=noise,
                     leg_noise=leg_noise, candidates=candidates, heldout=heldout, seed=seed, fixed=fx, region=region,
                     max_condition=max_condition, targets=declared, n_random=n_random, curve_points=curve_points)
    c = res.configurations
    write_measurements(paths["plan"], Measurements(q=c.q, legs=c.legs), force=force, inputs=inputs)
    write_side_files(res, paths, title=f"{rob.name}: predicted accuracy (criterion {criterion}, model {model})",
                     seed=seed, settings={"fixed": fixed, "exclude": exclude}, force=force, inputs=inputs)
    return res, paths
