"""The robot-family interface: what a kind of robot provides so that every command works with it.

A *family* (:class:`RobotFamily`) is a kind of robot: the IWR hybrid (``iwr_calib.iwr``), plain
serial chains from a URDF (``iwr_calib.serial``), or any new one (``docs/architecture.md`` says
how to add one).  The registry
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

from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from iwr_calib.measure.dataset import Dataset
    from iwr_calib.metrology.iso_plan import IsoPlan
    from iwr_calib.plan.campaign import PlanOptions
    from iwr_calib.plan.loads import PlanCompliance
    from iwr_calib.plan.problem import Candidates, PlanModel
    from iwr_calib.plan.region import RegionRules
    from iwr_calib.family.report_records import DrawnRobots, ReportErrors, ReportPage

from iwr_calib.family.records import (  # noqa: F401  (the interface's records, re-exported)
    Prediction,
    Readings,
    DesiredTarget,
    DesiredColumns,
    DesiredPoses,
    Commands,
    CalibrateOptions,
    SimulateOptions,
    TrueRobot,
)


class RobotFamily(Protocol):
    """A kind of robot (module docstring).  ``rob`` is one of the family's own robot objects (from
    :meth:`load_robot`), ``cal`` one of its calibrations (fresh from :meth:`calibrate` or read by
    :meth:`load_calibration`), ``data`` a :class:`~iwr_calib.measure.dataset.Dataset` from
    :meth:`read_data`; the jobs pass them back untouched, reading of them only ``rob.name`` (the
    robot's name in messages and file headers) and the shared fields of the ``Dataset`` (``n``, ``rows``,
    ``readings``, ``wrench``, ``station``, ``position``, ``targets``)."""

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
    def predict(self, rob: Any, cal: Any, readings: np.ndarray, wrench: np.ndarray | None = None) -> Prediction:
        """Tool and target poses in M of readings ``(N, n_readings)`` (nominal robot when ``cal`` is None),
        under the rows' loads ``wrench (N, 6)`` (N, N m on the tool frame) when given."""
        ...

    def prediction_columns(self, rob: Any, cal: Any, readings: np.ndarray,
                           pred: Prediction) -> tuple[list[str], np.ndarray]:
        """``predict``'s output columns and values (each family's contract)."""
        ...

    def joint_yield(self, rob: Any, cal: Any, readings: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """How far each reading yields (loaded minus unloaded, SI) at set-points ``readings`` under ``wrench``."""
        ...

    def reading_limits(self, rob: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` allowed value of each reading (SI; infinite when unbounded)."""
        ...

    def prediction_covariances(self, rob: Any, cal: Any, readings: np.ndarray,
                               wrench: np.ndarray | None = None) -> dict:
        """Covariances of predicted poses from the calibration's parameter covariance: ``tool_position
        (N, 3, 3)`` (m^2, in M), ``tool_rotation`` (rad^2, in the tool frame; None without measured
        orientations), ``target_position (N, K, 3, 3)``, ``target_rotation``."""
        ...

    def station_frames(self, cal: Any) -> dict | None:
        """A multi-station calibration's stations: label -> ``T_M_station``; None otherwise."""
        ...

    def export(self, rob: Any, cal: Any, out_dir, *, name: str | None = None, force: bool = False,
               targets=None) -> list[Path]:
        """Model files of the calibrated (or, ``cal`` None, nominal) robot; the paths written."""
        ...

    # ---- simulate
    def simulation_model(self, rob: Any, opts: SimulateOptions) -> str:
        """The error model whose parameters carry the true errors of ``simulate`` (``opts.model``, else
        the family's default for ``opts.errors``); refuses options the family has not (one line)."""
        ...

    def true_robot(self, rob: Any, opts: SimulateOptions, rng: np.random.Generator) -> TrueRobot:
        """A secret true robot: the nominal one (carrying ``opts.targets``) with errors of
        ``opts.errors`` on the parameters of ``opts.model`` (SI), drawn from ``rng``."""
        ...

    def sample_readings(self, rob: Any, truth: TrueRobot, n: int,
                        rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
        """``n`` random readings ``(n, n_readings)`` (SI) inside the true robot's workspace and limits,
        and the true unloaded tool (tip) poses ``(n, 4, 4)`` in M they give when the sampling knows
        them (the IWR samples poses and solves for the legs), else None (:meth:`true_poses` computes them)."""
        ...

    def true_poses(self, rob: Any, truth: TrueRobot, readings: np.ndarray, *, tool: np.ndarray | None = None,
                   wrench: np.ndarray | None = None, stiffness: np.ndarray | None = None) -> Prediction:
        """The true tool (tip) and target poses in M of ``readings (N, n_readings)``.  ``tool``: the
        unloaded tool poses when already known (:meth:`sample_readings`); ``wrench (N, 6)``: the load
        on the tool frame (``fx,fy,fz`` N, ``mx,my,mz`` N m): the loaded poses of the true joint
        compliances ``stiffness`` (:meth:`true_stiffness`)."""
        ...

    def true_stiffness(self, rob: Any, rng: np.random.Generator) -> np.ndarray:
        """Secret relative compliances ``s`` (one per reading) of a loaded simulation."""
        ...

    def stiffness_truth(self, rob: Any, s: np.ndarray) -> dict:
        """truth.json's ``stiffness``: ``s`` and the physical stiffness of each joint."""
        ...

    def add_reading_noise(self, rob: Any, readings: np.ndarray, sigma: float,
                          rng: np.random.Generator) -> np.ndarray:
        """Readings with Gaussian noise ``sigma`` on the family's sensor readings (the IWR: the legs, m);
        a family without such readings refuses ``opts.reading_noise`` in :meth:`simulation_model`."""
        ...

    def truth_block(self, rob: Any, truth: TrueRobot) -> dict:
        """The family's keys of ``truth.json`` (``robot``, ``parameters`` with the true ``value`` in SI,
        the true robot's description)."""
    # ---- compensate
    def held_readings(self, keep: str | None) -> tuple[str, ...]:
        """The reading columns ``--keep`` holds at the desired-pose file's values (the IWR: carriage
        joints, ``"q1,q3"``); a family without such readings refuses the option (one line)."""
        ...

    def reading_units(self, rob: Any) -> tuple[str, ...]:
        """The unit of each reading column, in the order of :meth:`reading_names`: "m" or "rad"."""
        ...

    def desired_pose_columns(self, rob: Any, cal: Any) -> DesiredColumns:
        """What a desired-pose file gives for this robot (:mod:`iwr_calib.deploy.poses`): what plain
        ``x,y,z..`` is, the targets of the calibration (or the nominal robot), the start readings,
        whether a position alone is a desired pose."""
        ...

    def setpoints_under_load(self, rob: Any, cal: Any, desired: DesiredPoses, cmd: Commands,
                             wrench: np.ndarray) -> Commands:
        """Optional (a redundant robot): set-points whose yielded joints reach ``desired`` under ``wrench``,
        from the unloaded solution ``cmd``; without it the job solves ``r = r* - yield(r)`` for every reading."""
        ...

    def solve_commands(self, rob: Any, cal: Any, desired: DesiredPoses, *, wrench: np.ndarray | None = None,
                       max_reasons: int | None = None) -> Commands:
        """Inverse kinematics for compensation: readings that put the frame of ``desired`` (poses or
        positions in M) where it is wanted, by the calibrated (``cal``) or nominal (None) robot, every
        reading within its range (never clipped: a row that needs more is unreachable, with its
        reason).  Start readings of ``desired`` are held (``desired.kept``) or starting points.
        ``wrench (N, 6)``: the load per row (``f, m`` in the tool frame, N and N m) for set-points
        under load; None: no load (loads are not modelled yet: a family refuses a wrench).
        ``max_reasons``: explain at most this many unreachable rows (None: all; reasons may cost
        more than the solve)."""
        ...

    def registered_nominal(self, rob: Any, cal: Any, readings: np.ndarray, positions: np.ndarray) -> Any:
        """The nominal robot in the shape of one of the family's calibrations (for :meth:`predict` and
        :meth:`solve_commands`), its measurement frame registered in closed form to measured
        positions (m, in M; ``(N, 3)`` of the tool / first target, or ``(N, K, 3)`` of ``cal``'s
        targets with NaN where unseen) at ``readings (N, n_readings)``: the "before" of validate."""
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
    # ---- iso9283
    def iso_positions(self, rob: Any, cal: Any, side: float | None = None) -> IsoPlan:
        """The five ISO 9283 test poses in M (P1 the centre of a cube in the workspace, P2..P5 on its diagonal
        plane: :mod:`iwr_calib.metrology.iso_plan`) of the calibrated (``cal``) or nominal robot and the
        readings that reach each, within their ranges; ``side`` (m): the cube's, default the largest that
        fits.  The family chooses the centre and the orientation (``docs/metrology.md``)."""
        ...

    def prediction_joint_covariance(self, rob: Any, cal: Any, readings: np.ndarray) -> np.ndarray:
        """The joint covariance ``(N, 3, N, 3)`` (m^2, in M) of the predicted tool (tip) positions of ``readings
        (N, n_readings)``, from the calibration's parameter covariance: block ``[i, :, j, :]`` is the
        cross-covariance of rows i and j, the diagonal blocks :meth:`prediction_covariances`' ``tool_position``."""
        ...

    def plan_compliance(self, rob: Any, stiffness: str) -> PlanCompliance:
        """Optional (plans under load, ``plan --loads``): the joint compliance model of the loaded pose model
        (one relative compliance ``s`` per reading), the ones ``--stiffness`` (``stiffness``) lets be
        identified, and each in words; a choice the family has not is refused (one line).  Its plan
        model then also has ``pose_model(candidates)`` and ``target_kinds`` (:mod:`iwr_calib.plan.loads`)."""
        ...
    # ---- what the jobs read of a calibration (the planar test family: nothing of its object directly)
    def calibration_record(self, cal: Any) -> dict:
        """A loaded calibration's CAL.json object (format ``iwr-calib/calibration``): the jobs read its shared
        keys (``noise``, ``covariance``) from here, never from the family's calibration object."""
        ...

    def held_at_nominal(self, cal: Any) -> list[str]:
        """Names of the parameters a fresh calibration held at nominal (its data cannot determine them: one
        per unidentifiable direction, as CAL.json's ``unidentifiable`` lists them)."""
        ...

    # ---- report (iwr_calib.present.report: one page for every family; records in iwr_calib.family.report_records)
    #: The ids of the report's sections, in order (the shared ones and the family's own).
    report_sections: tuple[str, ...]

    def report_workspace(self, rob: Any, cal: Any, n: int, seed: int) -> np.ndarray:
        """``n`` readings ``(n, n_readings)`` (SI) spread over the calibrated robot's workspace, seeded (the
        report's uncertainty map)."""
        ...

    def report_data(self, rob: Any, cal: Any, path: str | Path, units: str = "si") -> Any:
        """The measurement CSV ``path`` (``units`` si | mm-deg) read for the report of ``cal`` (its targets
        must be the calibration's; one line naming the file otherwise)."""
        ...

    def report_errors(self, rob: Any, cal: Any, data: Any) -> ReportErrors:
        """The report's errors of ``cal`` on ``data`` (from :meth:`report_data`): ``validate``'s before/after
        statistics, the per-pose errors of the tool (or first target), the targets, the view's state."""
        ...

    def report_section(self, sid: str, page: ReportPage) -> tuple[str, str] | None:
        """``(title, HTML)`` of report section ``sid`` when the family writes it itself (its summary,
        compensation, ...), None for the shared one."""
        ...

    def draw_report_robots(self, scene: Any, rob: Any, cal: Any, view: Any, idx: np.ndarray,
                           numbers: list[int]) -> DrawnRobots:
        """Draw the nominal (ghost) and calibrated (solid) robots at the rows ``idx`` (numbered ``numbers``)
        of the report's data (``view``: :attr:`ReportErrors.view`; None: at rest, no data) into a
        :class:`~iwr_calib.present.scene.RobotScene` (frames in M)."""
        ...

    # ---- show (optional: ``supports(fam, "show_readings")``)
    def show_readings(self, robot: str | None, readings: str | None, out: str | Path, *, force: bool = False,
                      tip: str | None = None) -> Any:
        """Write ``out``: the nominal robot ``robot`` at ``readings`` (comma-separated, SI; None: home);
        an object whose ``lines()`` are the console report (readings, the tool's pose)."""
        ...


def supports(family: object, capability: str) -> bool:
    """Whether a family offers an optional capability (a method of that name, e.g. ``joint_columns``)."""
    return callable(getattr(family, capability, None))
