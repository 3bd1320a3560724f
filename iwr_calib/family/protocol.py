"""The robot-family interface: what a kind of robot provides so that every command works with it.

A *family* (:class:`RobotFamily`) is a kind of robot: the IWR hybrid (``iwr_calib.iwr``), plain
serial chains from a URDF (``iwr_calib.serial``), or any new one (``docs/architecture.md`` says
how to add one; ``tests/test_family_plugin.py`` adds a planar two-link arm).  The registry
(:mod:`iwr_calib.family.registry`) resolves ``--robot`` or a CAL.json to a family once, at the
command line's edge; the jobs (:mod:`iwr_calib.jobs`) then only talk to these interfaces.

Conventions (as everywhere in the package): SI inside (m, rad, N, N m); poses ``T_A_B`` (4x4,
batches ``(N, 4, 4)``), twists ``[v, w]`` perturbing on the right (``T exp(xi)``); frames M
(measurement), the robot's tool/tip frame, and targets fixed to it.

A family is one object (a strategy): it names and claims ``--robot`` values, loads its robots
and calibration files, and does for the jobs what differs between kinds of robot: reading its
columns, calibrating, the statistics of validation, the output columns of ``predict``, inverse
kinematics, candidate poses of a plan, simulated truths, model files, drawing.  Its robots and
calibrations are its own objects; the jobs pass them back to it untouched.  What every family
shares (the fitting engine, the measured-target residuals, outlier search, identifiability, the
files' safety rules, warnings) is written once below the families.

Capabilities only some families have are optional methods; a job asks :func:`supports` instead
of testing the family's name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from iwr_calib.measure.dataset import Dataset
    from iwr_calib.plan.campaign import PlanOptions
    from iwr_calib.plan.problem import Candidates, PlanModel
    from iwr_calib.plan.region import RegionRules


@dataclass
class Prediction:
    """Predicted poses in M for ``N`` readings: the tool (or tip) frame and the targets."""

    tool: np.ndarray                 # (N, 4, 4)
    targets: np.ndarray              # (N, K, 4, 4)
    converged: np.ndarray            # (N,) bool: loops closed / chain evaluated
    target_names: tuple[str, ...] = ()
    target_kinds: tuple[str, ...] = ()


@dataclass
class Readings:
    """The readings of a file (``predict``'s input): ``readings (N, n_readings)`` in SI, the 1-based
    data rows, the other columns as read (text or numbers), the file's name."""

    readings: np.ndarray
    rows: np.ndarray
    extra: dict = field(default_factory=dict)
    source: str = ""


@dataclass
class CalibrateOptions:
    """The options of ``iwr-calib calibrate`` a family may use (it refuses the ones it has not)."""

    model: str | None = None          # None: the family's default error model
    method: str = "lm"
    objective: str = "auto"
    noise: Any = None                 # measure.dataset.Noise (or a TrackerNoise)
    loss: str = "linear"
    reject_outliers: bool = True
    prior: str | None = None
    seed: int = 0
    de_preset: str = "default"
    generations: int | None = None
    workers: Any = 1
    samples: int = 200_000
    chains: int = 4
    progress: Any = None
    mcmc_progress: Any = None
    chain_path: Path | None = None
    force: bool = False
    extra: dict = field(default_factory=dict)


class RobotFamily(Protocol):
    """A kind of robot (module docstring).  ``rob`` is one of the family's own robot objects (from
    :meth:`load_robot`), ``cal`` one of its calibrations (fresh from :meth:`calibrate` or read by
    :meth:`load_calibration`), ``data`` a :class:`~iwr_calib.measure.dataset.Dataset` from
    :meth:`read_data`; the jobs pass them back untouched."""

    #: The family's name: ``robot`` in its CAL.json files (``iwr``, ``serial``).
    name: str
    #: The error model used when ``--model`` is not given.
    default_model: str
    #: Why a row's poses could not be computed (warnings of ``predict`` name the rows).
    unevaluated: str

    # -- robots and files
    def claims(self, robot: str) -> bool:
        """Whether ``--robot`` names one of this family's robots; cheap (no Pinocchio, no file parsing)."""
        ...

    def load_robot(self, robot: str | None, *, tip: str | None = None) -> Any:
        """The nominal robot of ``--robot`` (and ``--tip``, which a family without tips refuses)."""
        ...

    def robot_for(self, robot: str | None, tip: str | None, cal: Any) -> Any:
        """The robot of a command: the calibration's (an explicit ``robot``/``tip`` must match it), else
        ``robot``'s."""
        ...

    def robot_inputs(self, rob: Any) -> list[Path]:
        """Files the robot was read from (a config, a URDF): outputs never replace them."""
        ...

    def reading_names(self, rob: Any) -> tuple[str, ...]:
        """Column names of the readings, in order (the IWR: q1..q4, l1..l6; serial: the joints)."""
        ...

    def read_data(self, rob: Any, path: str, *, units: str = "si", targets=None,
                  need_measurements: bool = True) -> Dataset:
        """A measurement CSV in SI: readings, measured tool or targets (``targets``: a target YAML)."""
        ...

    def read_readings(self, rob: Any, path: str, *, units: str = "si") -> Readings:
        """The readings of a CSV (``predict``'s input)."""
        ...

    def load_calibration(self, path: str | Path) -> Any:
        """A CAL.json of this family, checked field by field (one-line errors naming the field)."""
        ...

    # -- calibrate
    def check_model(self, model: str | None) -> None:
        """Refuse an error model the family has not (one line)."""
        ...

    def check_calibrate_options(self, opts: CalibrateOptions, tip: str | None = None) -> None:
        """Refuse ``calibrate`` options the family has not (one line naming them)."""
        ...

    def calibration_outputs(self, path: Path, opts: CalibrateOptions) -> list[Path]:
        """Files ``calibrate`` writes besides CAL.json (checked before anything is computed)."""
        ...

    def calibrate(self, rob: Any, data: Dataset, opts: CalibrateOptions) -> Any:
        """A fresh calibration (registration, identifiability, the shared engine's fit)."""
        ...

    def divergence(self, cal: Any) -> str | None:
        """Why the fitted parameters are not a robot's errors (a gross error in the data), or None."""
        ...

    def fit_statistics(self, cal: Any) -> dict:
        """The ``fit`` record: ``chi2``, ``dof``, residual statistics (SI), ``unclosed_rows``..."""
        ...

    def has_leg_noise(self, cal: Any) -> bool:
        """Whether the stated noise has a leg sigma worth naming in the noise check."""
        ...

    def save_calibration(self, cal: Any, path: Path, *, force: bool, inputs, provenance: dict) -> Path:
        """Write CAL.json atomically (format ``iwr-calib/calibration``, ``robot`` = :attr:`name`)."""
        ...

    def calibration_summary(self, rob: Any, cal: Any, data: Dataset, filename: str) -> list[str]:
        """The console lines of a fresh calibration (mm for lengths)."""
        ...

    # -- validate, identifiability
    def validation_targets(self, cal: Any, targets) -> Any:
        """The targets a validation file is read with (the calibration's, else ``--targets``)."""
        ...

    def before_after(self, rob: Any, cal: Any, data: Dataset, data_path: str) -> dict:
        """``{"before", "after", "unclosed_rows"}``: statistics with the keys of
        :data:`iwr_calib.calibrate.validate.KEYS` (SI)."""
        ...

    def analyse(self, rob: Any, data: Dataset, *, model: str | None, objective: str, noise) -> tuple:
        """``(Identifiability, objective kind, unclosed rows, robot)`` at the registered nominal."""
        ...

    def describe(self, rob: Any) -> dict:
        """What identifies the robot in a summary besides its name (serial: its tip)."""
        ...

    # -- predict, export
    def predict(self, rob: Any, cal: Any, readings: np.ndarray) -> Prediction:
        """Tool and target poses in M of readings ``(N, n_readings)`` (nominal robot when ``cal`` is None)."""
        ...

    def prediction_columns(self, rob: Any, cal: Any, readings: np.ndarray,
                           pred: Prediction) -> tuple[list[str], np.ndarray]:
        """``predict``'s output columns and values (each family's contract)."""
        ...

    def export(self, rob: Any, cal: Any, out_dir, *, name: str | None = None, force: bool = False,
               targets=None) -> list[Path]:
        """Model files of the calibrated (or, ``cal`` None, nominal) robot; the paths written."""
        ...

    # ---- plan
    def check_plan_options(self, opts: PlanOptions) -> None:
        """Refuse the ``plan`` options the family has not (its error models; the IWR's ``--max-condition``
        and leg noise for serial robots...): one line naming the option."""
        ...

    def plan_region(self, rob: Any) -> RegionRules:
        """How ``--exclude`` is read: the reading names and ranges (SI), the value a bare name holds."""
        ...

    def plan_candidates(self, rob: Any, n: int, rng: np.random.Generator, region: dict | None,
                        opts: PlanOptions) -> Candidates:
        """``n`` readings a user can command, sampled with ``rng`` inside ``region`` (``{name: (lo, hi)}``,
        SI), with their nominal tool (tip) poses in M."""
        ...

    def plan_fixed(self, rob: Any, path: str, units: str = "si") -> Candidates:
        """The readings of a CSV whose poses stay in the plan (``--fixed``), with their nominal tool poses."""
        ...

    def plan_model(self, rob: Any, opts: PlanOptions) -> PlanModel:
        """The calibration problem at the nominal robot as the planner uses it (per-pose weighted
        identification Jacobian blocks, residual covariances, held-out positions, identifiability)."""
        ...

    def draw_plan_robots(self, scene: Any, rob: Any, readings: np.ndarray) -> None:
        """Draw the nominal robot at each of ``readings (k, n_readings)`` into a meshcat
        :class:`~iwr_calib.present.scene.RobotScene` (frames in M)."""
        ...


def supports(family: object, capability: str) -> bool:
    """Whether a family offers an optional capability (a method of that name, e.g. ``joint_columns``)."""
    return callable(getattr(family, capability, None))


