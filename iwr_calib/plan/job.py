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


import numpy as np

from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.model.workspace import Configurations
from iwr_calib.plan.outputs import check_outputs, output_paths, write_side_files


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
