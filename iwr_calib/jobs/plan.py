"""The ``iwr-calib plan`` job, for every robot family: options in, the plan CSV and its companions out.

Files written (every one checked before anything is computed, atomically, never over an input):

* ``OUT`` (e.g. ``plan.csv``): the family's reading columns (the IWR: ``q1..q4, l1..l6``; a serial
  robot: its moving joints, named as in the URDF; SI: m, rad), with ``--loads`` then the load of each
  pose ``fx,fy,fz,mx,my,mz`` (N, N m on the tool (tip) frame; zeros: no load), the kept poses of
  ``--fixed`` first, then the planned ones in the order they were chosen.  Add the measured columns
  after measuring and it is a measurement CSV for ``iwr-calib calibrate``;
* ``OUT.json`` beside it (``plan.json``): predicted accuracies, the curve, identifiable
  parameters, settings (:meth:`iwr_calib.plan.campaign.PlanResult.to_dict`);
* ``<stem>_curve.csv`` and ``<stem>_curve.png``: predicted accuracy against the number of poses;
* with ``view``: ``<stem>_view.html``, the planned and random tool (tip) poses in 3-D (meshcat, offline);
* with ``report``: ``<stem>_report.html`` (or the path given), one self-contained page with the
  summary, the curve and the 3-D scene (:mod:`iwr_calib.present.plan_report`).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from iwr_calib.errors import UserError
from iwr_calib.jobs.common import family_of, input_files
from iwr_calib.measure.dataset import LASER_TRACKER, Noise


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


def plan_file(out: str, n: int, *, robot: str | None = None, criterion: str = "d", candidates: int = 2000,
              seed: int = 0, fixed: str | None = None, exclude: str | None = None, model: str | None = None,
              position_only: bool = False, noise: Noise = LASER_TRACKER, leg_noise: float = 0.0,
              targets: str | None = None, units: str = "si", heldout: int = 300, n_random: int = 20,
              curve_points: int = 8, max_condition: float | None = None, view: bool = False,
              report: str | bool | None = None, tip: str | None = None, force: bool = False, family=None,
              loads: str | None = None, stiffness: str | None = None):
    """Plan ``n`` new poses of ``robot`` and write the files listed in the module docstring.

    Returns ``(PlanResult, paths dict)``.  ``family``: the robot family (default: resolved from
    ``robot``).  ``exclude``: the family's ``--exclude`` (:func:`iwr_calib.plan.region.parse_region`);
    ``fixed``: a CSV whose readings stay in the plan (its measured columns are not needed);
    ``targets``: a targets YAML (:func:`iwr_calib.measure.targets.load_targets`): plan for measuring
    those targets.  ``max_condition`` (the IWR: bound on the hexapod's condition number, default 20)
    and ``leg_noise`` (the IWR's leg readings, m) are refused by families without them, as is
    ``tip`` (serial robots: the frame the targets are fixed to) by the IWR.  ``loads``: a CSV of the
    loads the user can apply (:mod:`iwr_calib.measure.wrench_list`): the plan chooses (configuration,
    load) pairs so that the stiffnesses ``stiffness`` (``--stiffness``, default ``all``) become
    identifiable (:mod:`iwr_calib.plan.loads`), and OUT gets the ``fx..mz`` columns.
    """
    from iwr_calib.measure.csv_columns import WRENCH
    from iwr_calib.measure.csv_table import write_table
    from iwr_calib.plan.campaign import PlanOptions, plan_poses
    from iwr_calib.plan.region import parse_region

    fam = family_of(family, robot)
    fam.check_plan_options(PlanOptions(model=model, position_only=position_only, noise=noise, leg_noise=leg_noise,
                                       max_condition=max_condition))
    if stiffness is not None and loads is None:
        raise UserError("--stiffness: only with --loads (it chooses the stiffnesses the planned loads identify)")
    wrenches = None
    if loads is not None:
        from iwr_calib.measure.wrench_list import read_wrench_list

        wrenches = read_wrench_list(loads)
    rob = fam.load_robot(robot, tip=tip)
    inputs = input_files(fam, rob, fixed, targets, loads)
    paths = output_paths(out, view, report)
    check_outputs(out, paths, inputs, force)
    rules = fam.plan_region(rob)
    region = parse_region(exclude, rules)
    if units == "mm-deg" and region:
        raise UserError(f"--exclude takes SI values ({rules.units}); --units applies to --fixed only, use --units si")
    fx = fam.plan_fixed(rob, fixed, units) if fixed else None
    declared = None
    if targets:
        from iwr_calib.measure.targets import load_targets

        declared = load_targets(targets)
    res = plan_poses(fam, rob, n, criterion=criterion, model=model, position_only=position_only, noise=noise,
                     leg_noise=leg_noise, candidates=candidates, heldout=heldout, seed=seed, fixed=fx, region=region,
                     targets=declared, max_condition=max_condition, n_random=n_random, curve_points=curve_points,
                     loads=wrenches, stiffness=stiffness, loads_source=loads or "")
    W = res.wrenches()
    columns = {} if W is None else {c: W[:, j] for j, c in enumerate(WRENCH)}
    write_table(paths["plan"], list(res.reading_names), res.readings(), columns, force=force, inputs=inputs)
    under = "" if W is None else ", under load"
    write_side_files(res, paths, title=f"{rob.name}: predicted accuracy (criterion {criterion}, model "
                                       f"{res.problem.model.name}{under})",
                     seed=seed, settings={"fixed": fixed, "exclude": exclude, "loads": loads}, force=force,
                     inputs=inputs)
    return res, paths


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


def _csv_text(header: list[str], rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if v is None else repr(float(v)) if isinstance(v, float) else v for v in r])
    return buf.getvalue()
