"""The ``iwr-calib plan`` job of serial robots: options in, the plan's files out.

The files are those of :mod:`iwr_calib.plan.job`; the plan CSV has one column per moving joint,
named as in the URDF (SI: rad, m), the kept poses of ``--fixed`` first.  Add the measured target
columns (``x1,y1,z1[,qx1..qw1]``, the serial CSV of :mod:`iwr_calib.serial.csvdata`) after
measuring and it is a measurement CSV for ``iwr-calib calibrate --robot ...``.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.errors import ConfigError, UserError


def _targets(path: str | None):
    """``(placements (K, 4, 4), kinds, targets)`` of a targets YAML (None: the tip frame, one target)."""
    if path is None:
        return None, None, ()
    from iwr_calib.measure.targets import load_targets

    ts = load_targets(path)
    return np.array([t.placement for t in ts]), tuple(t.kind for t in ts), ts


def _held_and_prior(robot, targets) -> tuple[np.ndarray, np.ndarray | None]:
    """Parameter indices of ``known`` targets and the prior std (m, rad; inf = none) of ``std`` ones."""
    held: list[int] = []
    std = np.full(robot.n_parameters, np.inf)
    for k, t in enumerate(targets):
        sl = np.arange(robot.n_parameters)[robot.s_targets[k]]
        if t.known:
            held += [int(i) for i in sl]
        elif t.std is not None:
            std[sl[:3]], std[sl[3:]] = t.std
    return np.array(held, dtype=int), (std if np.isfinite(std).any() else None)


def plan_serial_file(out: str, n: int, *, robot: str | None, tip: str | None = None, criterion: str = "d",
                     candidates: int = 2000, seed: int = 0, fixed: str | None = None, exclude: str | None = None,
                     model: str = "full", position_only: bool = False, noise: Noise = LASER_TRACKER,
                     leg_noise: float = 0.0, targets: str | None = None, units: str = "si", heldout: int = 300,
                     n_random: int = 20, curve_points: int = 8, max_condition: float | None = None,
                     view: bool = False, report: str | bool | None = None, force: bool = False):
    """Plan ``n`` new poses of the serial robot ``robot`` (``--tip``) and write the plan's files.

    Returns ``(SerialPlanResult, paths dict)``.  ``exclude``:
    :func:`iwr_calib.plan.serial_problem.parse_serial_region`; ``fixed``: a serial CSV whose joint
    readings stay in the plan (its target columns are not needed); ``targets``: a targets YAML
    (placements in the tip frame; ``known``, ``std``).
    """
    from iwr_calib.plan.outputs import check_outputs, output_paths, write_side_files
    from iwr_calib.plan.serial_campaign import plan_serial_poses
    from iwr_calib.plan.serial_problem import parse_serial_region
    from iwr_calib.serial.calibration import SERIAL_MODELS
    from iwr_calib.serial.csvdata import read_serial_csv, write_serial_csv
    from iwr_calib.serial.load import load_serial

    if model not in SERIAL_MODELS:
        raise ConfigError(f"--model {model}: serial robots have the error models {', '.join(SERIAL_MODELS)}")
    if max_condition is not None:
        raise ConfigError("--max-condition: only for the IWR (it bounds the hexapod's condition number)")
    if leg_noise > 0:
        raise ConfigError("--noise: serial robots take SIGMA[,SIGMA_ROT] (m, rad); there are no leg readings")
    if robot is None:
        raise ConfigError("--robot: give an example-robot-data name or a URDF path")
    P, kinds, declared = _targets(targets)
    rob = load_serial(robot, tip, n_targets=1 if P is None else len(P), target_placements=P)
    inputs = [p for p in (fixed, targets) if p]
    if rob.source and not rob.source.startswith("example-robot-data:"):
        inputs.append(rob.source)
    paths = output_paths(out, view, report)
    check_outputs(out, paths, inputs, force)
    region = parse_serial_region(exclude, rob)
    if units == "mm-deg" and region:
        raise UserError("--exclude takes SI values (rad, m); --units applies to --fixed only, use --units si")
    fx = read_serial_csv(fixed, rob, units, need_targets=False).q if fixed else None
    held, prior_std = _held_and_prior(rob, declared)
    res = plan_serial_poses(rob, n, criterion=criterion, model=model, kinds=kinds, position_only=position_only,
                            noise=noise, candidates=candidates, heldout=heldout, seed=seed, fixed=fx, region=region,
                            held=held, prior_std=prior_std, n_random=n_random, curve_points=curve_points)
    write_serial_csv(paths["plan"], rob, res.q, force=force, inputs=inputs)
    settings = {"fixed": fixed, "exclude": exclude,
                "targets": [t.to_dict() for t in declared] if declared else None}
    write_side_files(res, paths, title=f"{rob.name}: predicted accuracy (criterion {criterion}, model {model})",
                     seed=seed, settings=settings, force=force, inputs=inputs)
    return res, paths
