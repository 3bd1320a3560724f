"""The robot-family interface: what a kind of robot provides so that every command works with it.

A *family* (:class:`RobotFamily`) is a kind of robot: the IWR hybrid (``iwr_calib.iwr``), plain
serial chains from a URDF (``iwr_calib.serial``), or any new one (``docs/architecture.md`` says
how to add one; ``tests/test_family_plugin.py`` adds a planar two-link arm).  The registry
(:mod:`iwr_calib.family.registry`) resolves ``--robot`` or a CAL.json to a family once, at the
command line's edge; the jobs (:mod:`iwr_calib.jobs`) then only talk to these interfaces.

Conventions (as everywhere in the package): SI inside (m, rad, N, N m); poses ``T_A_B`` (4x4,
batches ``(N, 4, 4)``), twists ``[v, w]`` perturbing on the right (``T exp(xi)``); frames M
(measurement), the robot's tool/tip frame, and targets fixed to it.

* :class:`RobotFamily`: names and claims ``--robot`` values, loads robots and calibration files.
* :class:`FamilyRobot`: one loaded robot (nominal): its readings (columns, units, ranges), how to
  read a measurement file, calibrate, predict, simulate, plan, compensate, export and draw.
* :class:`KinematicState`: the robot at given parameters (nominal, calibrated, true): predicted
  tool and target poses for readings, with a convergence mask.
* :class:`FamilyCalibration`: a calibration (fresh or read from CAL.json): its state, parameters,
  statistics and the family's CAL.json block.

Capabilities only some families have are optional methods; a job asks ``supports(robot, name)``
(:func:`supports`) instead of testing the family's name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from iwr_calib.calibrate.identifiability import Identifiability
    from iwr_calib.calibrate.parameters import Parameter
    from iwr_calib.measure.dataset import Dataset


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


@runtime_checkable
class KinematicState(Protocol):
    """A robot at given parameters: nominal, calibrated or the simulated truth."""

    def predict(self, readings: np.ndarray) -> Prediction:
        """Tool and target poses in M for readings ``(N, n_readings)`` (SI)."""
        ...


class FamilyCalibration(Protocol):
    """A calibration of one robot: fresh from :meth:`FamilyRobot.calibrate` or read from CAL.json."""

    @property
    def robot(self) -> FamilyRobot: ...

    @property
    def state(self) -> KinematicState:
        """The calibrated robot."""
        ...

    @property
    def path(self) -> Path | None: ...

    def to_json(self, provenance: dict) -> dict:
        """The CAL.json object (format ``iwr-calib/calibration``, ``robot`` = the family's name)."""
        ...


class FamilyRobot(Protocol):
    """One loaded robot of a family, nominal (see the module docstring)."""

    @property
    def family(self) -> RobotFamily: ...

    @property
    def name(self) -> str: ...

    @property
    def reading_names(self) -> tuple[str, ...]:
        """Column names of the readings, in order (the IWR: q1..q4, l1..l6; serial: the joints)."""
        ...

    @property
    def input_files(self) -> list[Path]:
        """Files the robot was read from (a config, a URDF): outputs never replace them."""
        ...

    def reading_ranges(self) -> dict[str, tuple[float, float]]:
        """Allowed interval of each reading (SI) for sampling and checks."""
        ...

    def nominal(self) -> KinematicState: ...

    def read_data(self, path: str, *, units: str = "si", targets=None, need_measurements: bool = True) -> Dataset:
        """A measurement CSV in SI (readings, measured tool/targets, loads, stations)."""
        ...

    def calibrate(self, data: Dataset, options: CalibrateOptions) -> FamilyCalibration: ...

    def registered_nominal(self, data: Dataset) -> KinematicState:
        """The nominal robot with the measurement frame (and unknown target placements) fitted to
        ``data`` in closed form: the "before" of validation."""
        ...


class RobotFamily(Protocol):
    """A kind of robot (module docstring)."""

    #: The family's name: ``robot`` in its CAL.json files (``iwr``, ``serial``).
    name: str

    def claims(self, robot: str) -> bool:
        """Whether ``--robot`` names one of this family's robots; cheap (no Pinocchio, no file parsing)."""
        ...

    def load_robot(self, robot: str | None, *, tip: str | None = None) -> FamilyRobot:
        """The robot of ``--robot`` (and ``--tip``), nominal."""
        ...

    def load_calibration(self, path: str | Path) -> FamilyCalibration:
        """A CAL.json of this family, checked field by field (one-line errors naming the field)."""
        ...

    def robot_for(self, robot: str | None, tip: str | None, calibration: FamilyCalibration | None) -> FamilyRobot:
        """The robot of a command: the calibration's (an explicit ``robot``/``tip`` must match it), else
        ``robot``'s."""
        ...


def supports(obj: object, capability: str) -> bool:
    """Whether a family, robot or calibration offers an optional capability (a method of that name)."""
    return callable(getattr(obj, capability, None))


def identifiability_of(cal: Any) -> Identifiability:
    """The identifiability analysis a calibration carries."""
    return cal.identifiability


def parameters_of(cal: Any) -> tuple[Parameter, ...]:
    """The parameters a calibration carries."""
    return tuple(cal.parameters)
