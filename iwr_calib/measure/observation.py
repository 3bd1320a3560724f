"""What a simulated instrument sees: measurement noise on poses and targets, readings left unseen.

One model for every robot family (:mod:`iwr_calib.jobs.simulate`, the IWR's
:func:`iwr_calib.iwr.simulation.simulate`, serial robots'
:func:`iwr_calib.serial.simulate.simulate_serial`, :func:`iwr_calib.measure.targets.observe`):

* a measured position is the true one in M plus Gaussian noise of ``noise.position`` (m) per
  coordinate of M;
* a measured rotation (a frame: the tool frame, a 6-DoF probe) is the true one turned about its
  own axes by a Gaussian rotation vector of ``noise.rotation`` (rad) per axis,
  ``R exp([w]x)``; points have no rotation (NaN);
* a seeded fraction ``missing`` of the readings (a row's target) is unseen (NaN); a row that would
  see none keeps one, chosen at random, so slightly fewer than ``missing`` are unseen with few
  targets.

Random numbers are drawn in a fixed order from the caller's generator: the rotation vectors
``(N, K, 3)`` (for every target, points included, so that the positions' noise does not depend on
the kinds), then the positions' ``(N, K, 3)``, then the unseen readings.  Without noise
(``noise=None``) nothing is drawn for it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from iwr_calib.model import se3

#: The largest fraction of readings a simulation may leave unseen.
MAX_MISSING = 0.9


class Noise(Protocol):
    """Standard deviations of a measurement (:class:`iwr_calib.measure.dataset.Noise`, :class:`Sigmas`)."""

    @property
    def position(self) -> float:
        """m, per coordinate of M."""
        ...

    @property
    def rotation(self) -> float:
        """rad, per axis of the measured frame."""
        ...


@dataclass(frozen=True)
class Sigmas:
    """A measurement's standard deviations: ``position`` (m) and ``rotation`` (rad)."""

    position: float
    rotation: float


def _noise_draws(shape: tuple[int, ...], noise: Noise | None,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
    """Rotation vectors (rad) and position offsets (m), both ``shape + (3,)``, or None without noise."""
    if noise is None:
        return None
    w = rng.normal(0.0, noise.rotation, shape + (3,))
    dp = rng.normal(0.0, noise.position, shape + (3,))
    return w, dp


def _turned(T: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Poses ``T (..., 4, 4)`` turned about their own axes by rotation vectors ``w (..., 3)``: ``T exp([0, w])``."""
    return T @ se3.exp6(np.concatenate([np.zeros_like(w), w], axis=-1))


def add_noise(T: np.ndarray, noise: Noise | None, rng: np.random.Generator) -> np.ndarray:
    """Measured poses of true poses ``T (N, 4, 4)`` in M: position noise in M, rotation noise about
    the poses' own axes (module docstring); ``noise=None`` gives an exact copy."""
    T = np.asarray(T, dtype=float)
    draws = _noise_draws((len(T),), noise, rng)
    if draws is None:
        return T.copy()
    w, dp = draws
    out = _turned(T, w)
    out[:, :3, 3] += dp
    return out


def hide_readings(n_rows: int, n_targets: int, missing: float, rng: np.random.Generator) -> np.ndarray:
    """``(n_rows, n_targets)`` bool: True where a reading is unseen (a fraction ``missing``, seeded);
    every row keeps at least one reading.  Nothing is drawn when ``missing`` is 0."""
    hide = np.zeros((n_rows, n_targets), dtype=bool)
    if missing <= 0 or n_targets == 0:
        return hide
    hide = rng.random((n_rows, n_targets)) < missing
    none_seen = np.flatnonzero(hide.all(axis=1))
    hide[none_seen, rng.integers(0, n_targets, len(none_seen))] = False
    return hide


def observe_targets(T: np.ndarray, kinds: Sequence[str], noise: Noise | None, missing: float,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Measured targets of true target poses ``T (N, K, 4, 4)`` in M: ``p (N, K, 3)`` (m, in M) and
    ``R (N, K, 3, 3)`` (frames, ``kinds[k] == "frame"``; NaN for points), NaN where unseen.

    The noise, the unseen fraction ``missing`` and the order of the random draws are those of the
    module docstring; a single frame target (``K = 1``) gets the numbers of :func:`add_noise`, bit for bit.
    """
    T = np.asarray(T, dtype=float)
    N, K = T.shape[:2]
    p = T[:, :, :3, 3].copy()
    R = np.full((N, K, 3, 3), np.nan)
    draws = _noise_draws((N, K), noise, rng)
    for k, kind in enumerate(kinds):
        if kind == "frame":
            R[:, k] = T[:, k, :3, :3] if draws is None else _turned(T[:, k], draws[0][:, k])[:, :3, :3]
    if draws is not None:
        p += draws[1]
    hide = hide_readings(N, K, missing, rng)
    p[hide] = np.nan
    R[hide] = np.nan
    return p, R


def pose_dict(T: np.ndarray) -> dict:
    """``{"xyz": [x, y, z], "quat": [qx, qy, qz, qw]}`` of one pose ``T (4, 4)`` (SI, plain floats)."""
    return {"xyz": [float(x) for x in T[:3, 3]], "quat": [float(x) for x in se3.matrix_to_quat(T[:3, :3])]}


def pose_list(T: np.ndarray) -> list:
    """:func:`pose_dict` of every pose of ``T (N, ..., 4, 4)``, nested as the leading dimensions."""
    T = np.asarray(T, dtype=float)
    if T.ndim == 3:
        return [pose_dict(t) for t in T]
    return [pose_list(t) for t in T]
