"""The ``iwr-calib calibrate`` job, for every robot family: measurement CSV in, CAL.json out.

Steps: the family's options are checked; every output is checked before anything is computed
(the calibration file, and the MCMC chain beside it); the data file is read once; the family
calibrates (registration, identifiability, the shared engine's fit and outlier search, its
optional DE / MCMC / priors); then, for every family alike: a diverged fit is refused, the stated
noise is checked against the residuals, unclosed rows and joints that never moved are named,
and CAL.json is written atomically (never over an input).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from iwr_calib.family.protocol import CalibrateOptions
from iwr_calib.calibrate.loads import has_loads
from iwr_calib.errors import about
from iwr_calib.jobs.common import family_of, idle_readings, input_files, noise_mismatch
from iwr_calib.measure.dataset import LASER_TRACKER, AnyNoise
from iwr_calib.messages import warn, warn_rows

@dataclass
class CalibrationRun:
    """What :func:`calibrate_file` did: the calibration, the data, where it was written."""

    calibration: Any
    data: Any
    robot: Any
    path: Path
    idle_joints: list[str] = field(default_factory=list)
    family: Any = None
    summary: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The console summary (mm for lengths)."""
        out = list(self.summary)
        if self.idle_joints:
            out.append(f"  joints never moved in these data: {', '.join(self.idle_joints)}")
        held = self.family.held_at_nominal(self.calibration)
        if held:
            out.append(f"  {len(held)} unidentifiable direction(s) held at nominal (listed under "
                       f"'unidentifiable' in {self.path.name}; 'iwr-calib identifiability' explains them)")
        out.append(f"wrote {self.path}")
        return out


def calibrate_file(data_path: str, out: str, *, robot: str | None = None, units: str = "si", model: str | None = None,
                   method: str = "lm", objective: str = "auto", noise: AnyNoise = LASER_TRACKER, loss: str = "linear",
                   keep_outliers: bool = False, de_preset: str = "default", generations: int | None = None,
                   workers=1, samples: int = 200_000, chains: int = 4, seed: int = 0, force: bool = False,
                   progress=None, mcmc_progress=None, provenance: dict | None = None,
                   targets: str | None = None, tip: str | None = None, prior: str | None = None,
                   family=None, stiffness: str = "all", reference_station: str | None = None) -> CalibrationRun:
    """Calibrate from a measurement CSV and write CAL.json (and ``.chain.npz`` for MCMC).

    ``family``: the robot family (default: resolved from ``robot``).  ``stiffness``: for data under
    load (wrench columns), which joint stiffnesses are fitted with the geometry.  ``method``: ``lm`` and the
    family's others (the IWR: ``de``, ``de+lm``, ``mcmc``).  ``targets``: a target YAML
    (:mod:`iwr_calib.measure.targets`) naming the reflectors/probes the data columns measure.
    Raises :class:`~iwr_calib.errors.UserError` subclasses on bad input and on a diverged fit.
    """
    from iwr_calib.files import check_output_path

    fam = family_of(family, robot)
    opts = CalibrateOptions(model=model, method=method, objective=objective, noise=noise, loss=loss,
                            reject_outliers=not keep_outliers, prior=prior, seed=seed, de_preset=de_preset,
                            generations=generations, workers=workers, samples=samples, chains=chains,
                            progress=progress, mcmc_progress=mcmc_progress, force=force, stiffness=stiffness,
                            reference_station=reference_station)
    fam.check_calibrate_options(opts, tip=tip)
    rob = fam.load_robot(robot, tip=tip)
    inputs = input_files(fam, rob, data_path, targets)
    path = check_output_path(out, inputs=inputs, force=force)
    for extra in fam.calibration_outputs(path, opts):
        check_output_path(extra, inputs=inputs, force=force)
    data = fam.read_data(rob, data_path, units=units, targets=targets)
    if stiffness != "all" and not has_loads(getattr(data, "wrench", None)):
        warn(f"{data_path}: --stiffness {stiffness} has no effect: the file carries no loads (columns fx..mz "
             "absent or all zero), so no stiffness is fitted")
    with about(data_path):
        cal = fam.calibrate(rob, data, opts)
        why = fam.divergence(cal)
    if why:
        from iwr_calib.errors import DataError

        raise DataError(f"{data_path}: {why}")
    fit = fam.fit_statistics(cal)
    mismatch = noise_mismatch(fit, noise, legs=fam.has_leg_noise(cal))
    if mismatch:
        warn(f"{data_path}: {mismatch}")
    if fit.get("unclosed_rows"):
        warn_rows(data_path, fit["unclosed_rows"], f"{fam.unevaluated}; pose left out of the calibration")
    saved = fam.save_calibration(cal, path, force=force, inputs=inputs, provenance=dict(provenance or {}, seed=seed, data=str(data_path), units=units))
    idle = idle_readings(fam.reading_names(rob), data.readings)
    return CalibrationRun(calibration=cal, data=data, robot=rob, path=Path(saved), idle_joints=idle, family=fam,
                          summary=fam.calibration_summary(rob, cal, data, Path(saved).name))
