"""The jobs behind the commands, one function each: file in, result (and files) out.

* :func:`calibrate_file`: read -> register -> analyse -> fit -> outliers -> (MCMC) -> check -> save;
* :func:`validate_file`: before/after accuracy of a calibration on measured data;
* :func:`identifiability_file`: rank, identifiable parameters and lost directions of data.

The command line (:mod:`iwr_calib.cli`) parses its arguments, calls one of these and prints the
result, so the Python API and the CLI give the same results by construction.  Warnings go to
the ``iwr_calib`` logger (:mod:`iwr_calib.messages`).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.errors import ClosureError, ConfigError, DataError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.messages import warn, warn_rows
from iwr_calib.serial.family import refuse_serial_options, robot_family

if TYPE_CHECKING:
    from iwr_calib.calibrate.identify import Calibration
    from iwr_calib.measure.dataset import Dataset
    from iwr_calib.model.robot import Robot

UNCLOSED = "loops could not be closed (outside the workspace or at a singularity?)"

#: A fitted error beyond these (m, rad) is a diverged fit, not a robot's manufacturing error.
MAX_ERROR = {"m": 0.1, "rad": 0.5}


# ----------------------------------------------------------------------------- shared steps
def serial_jobs():
    """The jobs of the serial family (:mod:`iwr_calib.serial.jobs`), imported on first use."""
    from iwr_calib.serial import jobs

    return jobs


def robot_for(robot: str | Path | None = None, cal=None):
    """The robot of ``--robot`` (default: the calibration's own config, else ``iwr``).

    An explicit ``robot`` must be the config ``cal`` was made for (:class:`ConfigError` otherwise).
    """
    from iwr_calib.model.robot import load_robot, load_robot_from_dict

    if robot is None and cal is not None:
        return load_robot_from_dict(cal.robot_config, source=f"{cal.path}: robot_config")
    r = load_robot(robot or "iwr")
    if cal is not None and cal.robot_config.get("name") != r.name:
        raise ConfigError(f"{cal.path}: the calibration was made for robot config "
                          f"{cal.robot_config.get('name')!r}, not {r.name!r} (--robot {robot}); "
                          "leave out --robot to use the calibration's own")
    return r


def input_files(robot=None, *paths) -> list:
    """Input files an output must never replace (the given paths and the robot's config file)."""
    out = [p for p in paths if p]
    path = getattr(robot, "config_path", None)
    if path is not None and Path(path).is_file():
        out.append(path)
    return out


@contextlib.contextmanager
def about(path):
    """Name the data file in the messages of errors about what its data cannot support."""
    try:
        yield
    except (DataError, ClosureError) as err:
        msg = str(err).strip()
        if str(path) in msg:
            raise
        raise type(err)(f"{path}: {msg}") from None


def load_calibration_file(path: str | None):
    """CAL.json as a :class:`~iwr_calib.calibrate.calfile.LoadedCalibration`, or None for no path.

    An empty string is a mistake (not "no calibration"): :class:`ConfigError`.
    """
    if path is None:
        return None
    if not str(path).strip():
        raise ConfigError("--calibration: empty path")
    from iwr_calib.calibrate.calfile import load_calibration

    return load_calibration(path)


def check_converged(cal) -> None:
    """Refuse a calibration whose parameters ran away (a gross error in the data): :class:`DataError`."""
    kept = [o["row"] for o in cal.outliers if not o.get("rejected", True)]
    hint = (f"; rows {', '.join(map(str, kept[:10]))}{' ...' if len(kept) > 10 else ''} look like outliers and "
            "were kept (--keep-outliers)") if kept else ""
    for p, v in zip(cal.parameters, cal.theta):
        limit = MAX_ERROR.get(p.unit)
        if limit is not None and not abs(v) <= limit:
            raise DataError(f"the fit diverged: {p.name} ({p.describe()}) moved {v:.4g} {p.unit} from nominal; "
                            f"check the data for gross errors, the units (--units) and the robot (--robot){hint}")


#: The stated noise is called off when the residuals are more than this factor above or below it.
NOISE_FACTOR = 3.0


def noise_mismatch(fit: dict, noise: Noise | None = None) -> str | None:
    """A warning when the reduced chi-square says the stated noise is off by more than 3x, else None.

    ``reduced_chi2 = chi2 / dof`` of the weighted residuals (residual / stated sigma) of the poses
    used; with the right noise it is about 1, so ``sqrt(reduced_chi2)`` is the factor by which the
    residuals exceed the stated noise (a factor 3 is a reduced chi-square of 9, or of 1/9).
    """
    chi2, dof = fit.get("chi2"), fit.get("dof")
    if chi2 is None or not dof or dof <= 0 or not np.isfinite(chi2):
        return None
    red = float(chi2) / float(dof)
    factor = float(np.sqrt(red))
    stated = ""
    if noise is not None:
        stated = (f" ({noise.position:g} m, {noise.rotation:g} rad, {noise.leg:g} m for positions, rotations, "
                  "legs)")
    if factor > NOISE_FACTOR:
        return (f"reduced chi-square {red:.4g} ({int(dof)} degrees of freedom): the residuals are {factor:.3g}x the "
                f"stated noise{stated}; the noise is stated too small (give --noise) or the model does not fit "
                "the data; standard deviations are scaled by the fit")
    if factor < 1.0 / NOISE_FACTOR:
        return (f"reduced chi-square {red:.4g} ({int(dof)} degrees of freedom): the residuals are {factor:.3g}x the "
                f"stated noise{stated}; the noise is stated about {1.0 / factor:.3g}x too large (give --noise)")
    return None


def _targets(path: str | None):
    """Declared targets of ``--targets FILE`` (None without a file)."""
    if path is None:
        return None
    from iwr_calib.measure.targets import load_targets

    return load_targets(path)


# ----------------------------------------------------------------------------- calibrate
@dataclass
class CalibrationRun:
    """What :func:`calibrate_file` did: the calibration, the data, where it was written."""

    calibration: Calibration
    data: Dataset
    robot: Robot
    path: Path
    idle_joints: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The console summary (mm for lengths)."""
        cal, ident, fit = self.calibration, self.calibration.identifiability, self.calibration.fit
        out = [f"calibrated '{self.robot.name}' with model {cal.model} ({cal.objective} objective, {cal.method}): "
               f"{len(ident.identifiable)} of {ident.n_parameters} parameters identifiable, "
               f"{fit['n_used']}/{fit['n_poses']} poses used"]
        if "legs_rms_m" in fit:
            out.append(f"  leg residuals: rms {fit['legs_rms_m'] * 1e3:.4f} mm, max {fit['legs_max_m'] * 1e3:.4f} mm")
        if "pos_rms_m" in fit:
            out.append(f"  position residuals: rms {fit['pos_rms_m'] * 1e3:.4f} mm")
        b = cal.geometry.base
        out.append(f"  base (S in M): xyz {np.round(b[:3, 3] * 1e3, 4).tolist()} mm")
        for o in cal.outliers:
            worst = max(abs(x) for x in o["residuals"][:3]) if cal.objective == "forward" else \
                max(abs(x) for x in o["residuals"])
            state = "excluded" if o.get("rejected", True) else "flagged, kept (--keep-outliers)"
            out.append(f"  outlier: data row {o['row']} (score {o['score']:.1f} robust sigmas, largest residual "
                       f"{worst * 1e3:.4f} mm) {state}")
        if self.idle_joints:
            out.append(f"  joints never moved in these data: {', '.join(self.idle_joints)}")
        if ident.dropped:
            out.append(f"  {len(ident.dropped)} unidentifiable direction(s) held at nominal (listed under "
                       f"'unidentifiable' in {self.path.name}; 'iwr-calib identifiability' explains them)")
        out.append(f"wrote {self.path}")
        return out


def calibrate_file(data_path: str, out: str, *, robot: str | None = None, units: str = "si", model: str = "full",
                   method: str = "lm", objective: str = "auto", noise: Noise = LASER_TRACKER, loss: str = "linear",
                   keep_outliers: bool = False, de_preset: str = "default", generations: int | None = None,
                   workers=1, samples: int = 200_000, chains: int = 4, seed: int = 0, force: bool = False,
                   progress=None, mcmc_progress=None, provenance: dict | None = None,
                   targets: str | None = None, tip: str | None = None, prior: str | None = None) -> CalibrationRun:
    """Calibrate from a measurement CSV and write CAL.json (and ``.chain.npz`` for MCMC).

    Every output is checked before anything is computed.  ``method``: ``lm``, ``de``, ``de+lm`` or
    ``mcmc`` (LM, then the posterior).  ``targets``: a target YAML (:mod:`iwr_calib.measure.targets`)
    naming the reflectors/probes the data columns ``xk,yk,zk[,qxk..qwk]`` measure.  Raises :class:`~iwr_calib.errors.UserError` subclasses on
    bad input and on a diverged fit.
    """
    from iwr_calib.calibrate.calfile import save_calibration
    from iwr_calib.calibrate.identify import DEOptions, calibrate
    from iwr_calib.files import check_output_path
    from iwr_calib.measure.load import load_dataset

    if robot_family(robot) == "serial":    # serial robots (URDF, example-robot-data): iwr_calib.serial.jobs
        return serial_jobs().calibrate_file(data_path, out, robot=robot, tip=tip, units=units, model=model,
                                            method=method, noise=noise, loss=loss, keep_outliers=keep_outliers,
                                            prior=prior, seed=seed, force=force, provenance=provenance,
                                            targets=targets)
    refuse_serial_options(tip=tip, prior=prior, model=model)
    if method == "mcmc":
        from iwr_calib.bayes.options import check_chains_and_samples

        check_chains_and_samples(samples, chains)
    rob = robot_for(robot)
    inputs = input_files(rob, data_path)
    path = check_output_path(out, inputs=inputs, force=force)
    chain = path.with_suffix(".chain.npz")
    if method == "mcmc":
        check_output_path(chain, inputs=inputs, force=force)
    data = load_dataset(data_path, rob, units, need_pose=True, targets=_targets(targets))
    de = DEOptions.thesis() if de_preset == "thesis" else DEOptions()
    de.seed = seed
    if generations:
        de.maxiter = generations
    elif method == "de+lm":
        from iwr_calib.calibrate.identify import DE_LM_GENERATIONS

        de.maxiter = DE_LM_GENERATIONS
    de.workers = workers
    with about(data_path):
        cal = calibrate(rob, data, model=model, objective=objective, method="lm" if method == "mcmc" else method,
                        noise=noise, loss=loss, reject_outliers=not keep_outliers, de=de, progress=progress)
    mismatch = noise_mismatch(cal.fit, noise)  # of the least-squares fit; said once the fit is known sound
    if method == "mcmc":
        from iwr_calib.bayes.pipeline import run_mcmc

        cal = run_mcmc(rob, data, cal, n_samples=samples, n_chains=chains, seed=seed, progress=mcmc_progress,
                       chain_path=chain, force=force)
        cal.method = "mcmc"
    with about(data_path):
        check_converged(cal)
    if mismatch:
        warn(f"{data_path}: {mismatch}")
    if cal.fit.get("unclosed_rows"):
        warn_rows(data_path, cal.fit["unclosed_rows"], f"{UNCLOSED}; pose left out of the calibration")
    extra = dict(provenance or {}, seed=seed)
    saved = save_calibration(cal, path, force=force, inputs=inputs, extra_provenance=extra)
    idle = [f"q{k + 1}" for k in range(4) if np.ptp(data.q[:, k]) == 0]
    return CalibrationRun(calibration=cal, data=data, robot=rob, path=Path(saved), idle_joints=idle)


# ----------------------------------------------------------------------------- validate
def validate_file(data_path: str, calibration: str | None = None, *, robot: str | None = None,
                  units: str = "si", targets: str | None = None, tip: str | None = None) -> dict:
    """Before/after accuracy on measured data: ``{"before", "after", "unclosed_rows"}`` (SI statistics).

    "before" is the nominal robot with the measurement frame (and the target placements)
    registered in closed form; "after" the calibrated robot (None without a calibration).  With
    measured targets the statistics pool every target and ``targets`` gives them per target.
    """
    from iwr_calib.calibrate.validate import before_after
    from iwr_calib.measure.load import load_dataset

    if robot_family(robot, calibration) == "serial":
        return serial_jobs().validate_file(data_path, calibration, robot=robot, tip=tip, units=units)
    refuse_serial_options(tip=tip)
    cal = load_calibration_file(calibration)
    rob = robot_for(robot, cal)
    declared = _targets(targets)
    if cal is not None and cal.geometry.n_targets:
        declared = calibration_targets(cal)
    data = load_dataset(data_path, rob, units, need_pose=True, targets=declared)
    with about(data_path):
        ba = before_after(rob.geometry, None if cal is None else cal.geometry, data)
    unclosed: dict = {"before": [], "after": None}
    for stage in ("before", "after"):
        if ba[stage] is None:
            continue
        n_bad = ba[stage]["n_poses"] - ba[stage]["n_closed"]
        unclosed[stage] = []
        if n_bad:
            from iwr_calib.model import kinematics as K

            geom = rob.geometry if stage == "before" else cal.geometry
            ok = K.tool_poses(geom.copy(base=np.eye(4)), data.q, data.legs, raise_on_failure=False).converged
            unclosed[stage] = [int(r) for r in data.rows[~ok]]
            which = "the nominal robot" if stage == "before" else "the calibrated robot"
            warn_rows(data_path, unclosed[stage], f"{UNCLOSED.replace('closed', 'closed with ' + which, 1)}; "
                      "pose left out of the statistics")
    return dict(ba, unclosed_rows=unclosed, n_poses=data.n, robot=rob.name)


def calibration_targets(cal) -> tuple:
    """The targets a loaded calibration knows (names, kinds, calibrated placements)."""
    from iwr_calib.measure.targets import Target

    g = cal.geometry
    return tuple(Target(name=n, index=int(n[len("target"):]), kind=k, placement=g.targets[j], known=True)
                 for j, (n, k) in enumerate(zip(g.target_names, g.target_kinds)))


# ----------------------------------------------------------------------------- identifiability
def identifiability_file(data_path: str, *, robot: str | None = None, units: str = "si", model: str = "full",
                         objective: str = "auto", noise: Noise = LASER_TRACKER, targets: str | None = None,
                         tip: str | None = None):
    """Identifiability of measured data: ``(Identifiability, summary dict)``.

    The dict is the JSON of ``iwr-calib identifiability --json`` (rank, condition number,
    identifiable parameters, lost directions in words, observability indices O1-O5, idle joints).
    """
    from iwr_calib.calibrate.identify import analyse_data
    from iwr_calib.measure.load import load_dataset

    if robot_family(robot) == "serial":
        return serial_jobs().identifiability_file(data_path, robot=robot, tip=tip, units=units, model=model,
                                                  noise=noise, targets=targets)
    refuse_serial_options(tip=tip, model=model)
    rob = robot_for(robot)
    data = load_dataset(data_path, rob, units, need_pose=True, targets=_targets(targets))
    with about(data_path):
        ident, kind, unclosed = analyse_data(rob, data, model=model, objective=objective, noise=noise)
    warn_rows(data_path, unclosed, f"{UNCLOSED}; pose left out of the analysis")
    used = ~np.isin(data.rows, unclosed)
    d = ident.to_dict()
    d["model"] = model
    d["objective"] = kind
    d["n_poses"] = data.n - len(unclosed)
    d["joints_never_moved"] = [f"q{k + 1}" for k in range(4) if np.ptp(data.q[used, k]) == 0]
    d["unclosed_rows"] = unclosed
    return ident, d
