"""Calibration data in SI units, and the stated measurement noise.

A :class:`Dataset` is what the objectives consume: carriage and leg readings ``q (N, 4)``,
``legs (N, 6)`` (m, rad) and the measured tool poses ``T_M_T (N, 4, 4)`` in the measurement
frame M, or positions only ``(N, 3)``.  It is built from a CSV file's
:class:`~iwr_calib.measure.csvio.Measurements` by :meth:`Dataset.from_measurements`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Union, overload

import numpy as np

from iwr_calib.model import se3

if TYPE_CHECKING:
    from iwr_calib.measure.targets import TargetData
    from iwr_calib.measure.tracker import TrackerNoise


@dataclass(frozen=True)
class Noise:
    """Measurement standard deviations (m, rad).  Default: the thesis' laser tracker."""

    leg: float = 3e-6
    position: float = 3e-6
    rotation: float = 3e-6

    def to_dict(self) -> dict:
        return {"leg_m": self.leg, "position_m": self.position, "rotation_rad": self.rotation}


LASER_TRACKER = Noise()


@dataclass
class Dataset:
    """Calibration data in SI units; ``T_M_T`` full poses or ``position`` only (N, 3).

    ``wrench (N, 6)``: the load ``fx, fy, fz, mx, my, mz`` on the tool frame T per row (N, N m,
    components in T, moment about T's origin; zero = no load), None when the file has none;
    ``station (N,)``: each row's tracker station label (str), None when the file has none.
    """

    q: np.ndarray
    legs: np.ndarray
    T_M_T: np.ndarray | None = None
    position: np.ndarray | None = None
    rows: np.ndarray = None  # type: ignore[assignment]  # always set by __post_init__ (1..N by default)
    source: str | None = None
    sha256: str | None = None
    extra: dict = field(default_factory=dict)
    wires: np.ndarray | None = None
    targets: TargetData | None = None   # TargetData (iwr_calib.measure.targets) when targets are measured
    wrench: np.ndarray | None = None
    station: np.ndarray | None = None

    def __post_init__(self):
        self.q = np.atleast_2d(np.asarray(self.q, dtype=float))
        self.legs = np.atleast_2d(np.asarray(self.legs, dtype=float))
        if self.T_M_T is not None:
            self.T_M_T = np.asarray(self.T_M_T, dtype=float)
            self.position = self.T_M_T[:, :3, 3].copy()
        elif self.position is not None:
            self.position = np.atleast_2d(np.asarray(self.position, dtype=float))
        if self.rows is None:
            self.rows = np.arange(1, len(self.q) + 1)
        if self.wrench is not None:
            self.wrench = np.asarray(self.wrench, dtype=float).reshape(len(self.q), 6)
        if self.station is not None:
            self.station = np.asarray(self.station, dtype=str).reshape(len(self.q))

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def readings(self) -> np.ndarray:
        """All readings of a row, ``(N, n_readings)``: ``q`` then ``legs`` (the IWR's q1..q4, l1..l6)."""
        return np.concatenate([self.q, self.legs], axis=1) if self.legs.size else self.q

    @property
    def has_targets(self) -> bool:
        """Measured targets (reflectors, probes) rather than the tool frame T itself."""
        return self.targets is not None

    @property
    def has_pose(self) -> bool:
        return self.T_M_T is not None

    @property
    def has_position(self) -> bool:
        return self.position is not None

    def subset(self, idx) -> "Dataset":
        idx = np.asarray(idx)
        return Dataset(q=self.q[idx], legs=self.legs[idx], T_M_T=None if self.T_M_T is None else self.T_M_T[idx],
                       position=None if self.position is None else self.position[idx], rows=self.rows[idx],
                       source=self.source, sha256=self.sha256,
                       extra={k: np.asarray(v)[idx] for k, v in self.extra.items()},
                       wires=None if self.wires is None else self.wires[idx],
                       targets=None if self.targets is None else self.targets.subset(idx),
                       wrench=None if self.wrench is None else self.wrench[idx],
                       station=None if self.station is None else self.station[idx])

    @staticmethod
    def from_measurements(meas, wire_system=None) -> "Dataset":
        """From :class:`iwr_calib.measure.csvio.Measurements`; wires become poses via the 3-2-1 system."""
        T = None
        pos = None
        if getattr(meas, "quat", None) is not None and meas.position is not None:
            T = se3.pose_from_position_quat(meas.position, meas.quat)
        elif meas.position is not None:
            pos = meas.position
        elif getattr(meas, "wires", None) is not None:
            from iwr_calib.measure.wires import load_wire_system, pose_from_wires

            T = pose_from_wires(wire_system or load_wire_system(), meas.wires)
        return Dataset(q=meas.q, legs=meas.legs, T_M_T=T, position=pos, rows=np.asarray(meas.rows),
                       source=meas.source, sha256=meas.sha256, extra=dict(getattr(meas, "extra", {}) or {}),
                       wires=getattr(meas, "wires", None), wrench=getattr(meas, "wrench", None),
                       station=getattr(meas, "station", None))


NOISE_HELP = ("measurement noise: 'laser-tracker' (0.003 mm, 3e-6 rad), 'none', or SIGMA[,SIGMA_ROT[,SIGMA_LEG]] "
              "(position in m, rotation in rad, leg in m; SIGMA alone sets all three; for simulate, "
              "an explicit SIGMA_LEG also adds noise to the leg readings)")


#: ``--noise`` with the tracker form (commands whose objective weighs each row by its own covariance).
NOISE_HELP_TRACKER = (NOISE_HELP[:-1] + "; or tracker:ALONG,ACROSS[,SIGMA_ROT[,SIGMA_LEG]]: a laser tracker at the "
                      "origin of each station's frame, ALONG in m along the line of sight, ACROSS in rad (1 um/m = "
                      "1e-6) across it, e.g. tracker:5e-6,1e-5)")

#: What :func:`parse_noise` may return: the isotropic sigmas or a laser tracker's anisotropic model.
AnyNoise = Union[Noise, "TrackerNoise"]


@overload
def parse_noise(text: str | None, allow_none: bool = True, *, tracker: Literal[False] = False) -> Noise | None: ...


@overload
def parse_noise(text: str | None, allow_none: bool = True, *,
                tracker: bool) -> Noise | TrackerNoise | None: ...


def parse_noise(text: str | None, allow_none: bool = True, *, tracker: bool = False) -> Noise | TrackerNoise | None:
    """``--noise``: ``laser-tracker``, ``none`` (simulation only) or SIGMA[,SIGMA_ROT[,SIGMA_LEG]] (m, rad, m);
    with ``tracker=True`` also ``tracker:ALONG,ACROSS[,SIGMA_ROT[,SIGMA_LEG]]``
    (:class:`~iwr_calib.measure.tracker.TrackerNoise`).

    With ``allow_none=False`` (a stated uncertainty for a fit) every sigma must be positive.  A
    command that cannot yet weigh rows by their own covariance keeps ``tracker=False``: the
    tracker form is then refused in one line instead of being used as an isotropic sigma.
    Raises :class:`~iwr_calib.errors.UserError` on a bad value.
    """
    from iwr_calib.errors import UserError

    if text is not None and text.strip().startswith("tracker:"):
        if not tracker:
            raise UserError(f"--noise {text!r}: this command takes an isotropic noise only ({NOISE_HELP})")
        from iwr_calib.measure.tracker import parse_tracker

        return parse_tracker(text.strip(), allow_none=allow_none)
    if text is None or text == "laser-tracker":
        return LASER_TRACKER
    if text == "none":
        if not allow_none:
            raise UserError("--noise none is not a measurement uncertainty; give SIGMA (m) or laser-tracker")
        return None
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"--noise {text!r}: {NOISE_HELP}") from None
    if not 1 <= len(parts) <= 3 or any(not np.isfinite(p) or p < 0 for p in parts):
        raise UserError(f"--noise {text!r}: {NOISE_HELP}")
    if any(p >= 0.1 for p in parts):
        raise UserError(f"--noise {text!r}: sigmas are in m and rad (0.003 mm is 3e-6); {max(parts):g} is not "
                        "a plausible measurement uncertainty")
    if not allow_none and any(p == 0 for p in parts):
        raise UserError(f"--noise {text!r}: a stated measurement uncertainty must be positive (e.g. 3e-6)")
    pos = parts[0]
    rot = parts[1] if len(parts) > 1 else pos
    leg = parts[2] if len(parts) > 2 else pos
    if pos == 0 and rot == 0 and leg == 0:
        return None
    return Noise(leg=leg or 1e-12, position=pos or 1e-12, rotation=rot or 1e-12)
