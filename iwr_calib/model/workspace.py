"""Random configurations inside the IWR workspace (for simulation, tests and benchmarks).

A sample draws carriage readings uniformly in their ranges and a platform pose relative to the
hexapod home pose (translation and rotation in the home frame), and keeps it only if all six
leg readings are inside the stroke (rejection sampling).  Seeded: same seed, same poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.errors import DataError
from iwr_calib.model.geometry import Geometry


@dataclass(frozen=True)
class WorkspaceLimits:
    """Platform excursions around the hexapod home pose (m, rad), in the home frame."""

    xy: float = 0.04
    z: tuple[float, float] = (0.01, 0.16)
    rotation: float = 0.12


@dataclass
class Configurations:
    """Sampled configurations: readings ``q (N,4)``, ``legs (N,6)`` and tool poses ``T_M_T``."""

    q: np.ndarray
    legs: np.ndarray
    T_M_T: np.ndarray

    @property
    def n(self) -> int:
        return len(self.q)

    def readings(self) -> np.ndarray:
        return np.hstack([self.q, self.legs])


def sample_configurations(geometry: Geometry, ranges: dict, n: int, seed: int | np.random.Generator = 0, *,
                          limits: WorkspaceLimits = WorkspaceLimits(), margin: float = 0.002) -> Configurations:
    """``n`` random configurations whose leg readings lie in the stroke (with ``margin`` m).

    ``ranges`` maps ``q1..q4, l1..l6`` to reading ranges (``Robot.ranges``).
    """
    rng = np.random.default_rng(seed)
    lo = np.array([ranges[f"q{k}"][0] for k in range(1, 5)])
    hi = np.array([ranges[f"q{k}"][1] for k in range(1, 5)])
    leg_lo = np.array([ranges[f"l{i}"][0] for i in range(1, 7)]) + margin
    leg_hi = np.array([ranges[f"l{i}"][1] for i in range(1, 7)]) - margin
    qs, Ts, Ls = [], [], []
    have = 0
    for _ in range(200):
        m = max(2 * (n - have), 16)
        q = rng.uniform(lo, hi, size=(m, 4))
        tw = np.column_stack([rng.uniform(-limits.xy, limits.xy, (m, 2)), rng.uniform(*limits.z, m),
                              rng.uniform(-limits.rotation, limits.rotation, (m, 3))])
        X = geometry.home @ se3.exp6(tw)
        T = K.carriage_poses(geometry, q) @ X
        legs = K.leg_lengths(geometry, q, T)
        ok = np.all((legs >= leg_lo) & (legs <= leg_hi), axis=1)
        qs.append(q[ok])
        Ts.append(T[ok])
        Ls.append(legs[ok])
        have += int(ok.sum())
        if have >= n:
            break
    if have < n:
        raise DataError(f"could only sample {have} of {n} configurations inside the leg stroke; "
                        "widen the leg range or narrow the platform limits")
    return Configurations(q=np.concatenate(qs)[:n], legs=np.concatenate(Ls)[:n], T_M_T=np.concatenate(Ts)[:n])
