"""The records the robot-family interface passes between the jobs and a family
(:mod:`iwr_calib.family.protocol`): predictions, readings, desired poses and commands, the options of
calibrate and simulate, a simulated true robot.  SI units (m, rad, N, N m); poses ``T_A_B`` in M.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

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
    wrench: np.ndarray | None = None     # (N, 6) load on the tool frame (N, N m), None without fx..mz
    station: np.ndarray | None = None    # (N,) tracker station labels, None without a station column


@dataclass(frozen=True)
class DesiredTarget:
    """A target a desired pose may be given for: column number ``index`` (``xk..``), ``name``,
    ``kind`` ("point" or "frame") and ``slot``, its place in the family's ``Prediction.targets``."""

    index: int
    name: str
    kind: str
    slot: int


@dataclass(frozen=True)
class DesiredColumns:
    """What a family reads from a desired-pose file (its ``desired_pose_columns``; the format and the
    one reader: :mod:`iwr_calib.deploy.poses`).

    ``tool``: what plain ``x,y,z..`` is ("tool", "tip"); ``start``: the reading columns a file may
    give, ``start_units`` theirs ("m" or "rad"), ``start_what`` their kind in messages ("carriage",
    "joint"), ``start_rule`` the sentence that says how many to give; ``targets``: the declared
    targets; ``positions``: whether a desired position alone is accepted; ``ignored``: columns read
    as nothing, ``ignored_note`` why (an informational message)."""

    tool: str
    start: tuple[str, ...]
    start_units: tuple[str, ...]
    start_what: str
    start_rule: str
    targets: tuple[DesiredTarget, ...] = ()
    positions: bool = False
    ignored: tuple[str, ...] = ()
    ignored_note: str = ""

    @property
    def pose_columns(self) -> str:
        """The plain pose columns, as a user would write them."""
        return "x,y,z[,qx,qy,qz,qw]" if self.positions else "x,y,z,qx,qy,qz,qw"


@dataclass
class DesiredPoses:
    """Desired poses of one frame in M, one row per file row.

    ``T (N, 4, 4)`` the poses (None: positions only), ``p (N, 3)`` their positions (m); ``frame``:
    0 the tool (tip), k target k, ``slot`` that target's place in ``Prediction.targets`` (None: the
    tool); ``start (N, len(start_names))`` readings from the file (SI; NaN: not given), ``kept``
    the start columns held at the file's values; the file's rows (1-based after the header), its
    other columns; ``wrench (N, 6)`` the load per row (``f, m`` in the tool frame, N and N m; not
    read yet: always None, issue 25)."""

    T: np.ndarray | None
    p: np.ndarray
    frame: int = 0
    slot: int | None = None
    start: np.ndarray | None = None
    start_names: tuple[str, ...] = ()
    kept: tuple[str, ...] = ()
    rows: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    source: str = ""
    label: str = "tool"
    ignored: tuple[str, ...] = ()
    wrench: np.ndarray | None = None

    def __post_init__(self):
        self.p = np.asarray(self.p, dtype=float).reshape(-1, 3)
        if self.rows is None:
            self.rows = np.arange(1, len(self.p) + 1, dtype=np.int64)
        if self.start is None:
            self.start = np.full((len(self.p), len(self.start_names)), np.nan)

    @property
    def n(self) -> int:
        return len(self.p)

    @property
    def position_only(self) -> bool:
        return self.T is None

    @property
    def given(self) -> tuple[str, ...]:
        """Start columns given in every row."""
        assert self.start is not None
        return tuple(c for k, c in enumerate(self.start_names) if np.all(np.isfinite(self.start[:, k])))

    def start_of(self, names) -> np.ndarray:
        """The start readings ``(N, len(names))`` of the named columns (NaN where not given)."""
        assert self.start is not None
        out = np.full((self.n, len(names)), np.nan)
        for j, name in enumerate(names):
            if name in self.start_names:
                out[:, j] = self.start[:, self.start_names.index(name)]
        return out


@dataclass
class Commands:
    """Set-points for desired poses (``compensate``): ``readings (N, n_readings)`` in SI (the
    controller's numbers: calibrated offsets removed), ``reachable (N,)``, ``reasons`` (per row:
    why it cannot be reached, None where it can or where not explained), ``how``: a few words for
    the summary line (how the readings were found, their units)."""

    readings: np.ndarray
    reachable: np.ndarray
    reasons: list
    how: str = ""

    @property
    def n_unreachable(self) -> int:
        return int(np.count_nonzero(~np.asarray(self.reachable, dtype=bool)))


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
    stiffness: str = "all"            # data under load: which joint compliances may be fitted
    reference_station: str | None = None   # several tracker stations: the one whose frame is M
    extra: dict = field(default_factory=dict)


@dataclass
class SimulateOptions:
    """The options of ``iwr-calib simulate`` a family may use (it refuses the ones it has not)."""

    model: str | None = None          # None: the family's default for ``errors``
    errors: str = "random"            # thesis | random | none
    reading_noise: float = 0.0        # sigma (m) of the sensor readings (the IWR's legs); 0: exact readings
    targets: tuple = ()               # measured targets (measure.targets.Target); (): the tool/tip frame
    position_only: bool = False       # the tool/tip frame's position only


@dataclass
class TrueRobot:
    """A simulated robot's secret truth, from :meth:`RobotFamily.true_robot`.

    ``targets`` are the measured targets with their nominal placements in the tool (tip) frame,
    ``true_placements (K, 4, 4)`` the truth's; no targets: the tool frame itself is measured (plain
    ``x,y,z[,qx..qw]`` columns).  ``detail`` is the family's own (the IWR: its error model and true
    geometry; serial robots: the true Pinocchio model and base), passed back to it untouched.
    """

    robot: Any                        # the family's robot carrying the measured targets (nominal)
    model: str                        # the error model whose parameters carry the errors
    theta: np.ndarray                 # the true parameter values (SI)
    parameters: tuple                 # their identities (calibrate.parameters.Parameter)
    targets: tuple = ()
    true_placements: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    detail: Any = None
