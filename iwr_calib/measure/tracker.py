"""The laser tracker's own noise: precise along the line of sight, worse across it.

A laser tracker at the origin of its station's frame measures a point ``p`` (m, in that frame)
by a distance along the line of sight ``u = p / |p|`` (interferometer or absolute distance meter)
and two angle encoders across it.  With ``ALONG`` the standard deviation of the distance (m)
and ``ACROSS`` that of the angles (rad), the covariance of the measured point is

    Sigma(p) = ALONG^2 u u^T + (ACROSS r)^2 (I - u u^T),    r = max(|p|, r0),  r0 = ALONG / ACROSS.

The floor ``r0`` (0.5 m for ``tracker:5e-6,1e-5``, inside every tracker's minimum range) keeps
the lateral deviation from falling below the radial one close to the instrument: for
``|p| <= r0`` the covariance is ``ALONG^2 I`` (isotropic), so ``Sigma`` is continuous, positive
definite everywhere and independent of the undefined direction ``u`` at ``p = 0``.  Beyond
``r0`` it is exactly the formula above.

The model is a tracker whose angular noise is the same in every direction across the line of
sight (what a datasheet's "transverse" figure in um/m states).  With a horizontal encoder of
deviation ``sigma_az``, the horizontal lateral error at elevation ``e`` is ``r cos(e) sigma_az``:
for ``sigma_az = ACROSS`` the model states the horizontal part conservatively (by ``1 / cos e``),
and matches it exactly for near-horizontal lines of sight (tests/test_tracker.py checks both
against a Monte-Carlo of a tracker with a range meter and two encoders).

``--noise tracker:ALONG,ACROSS[,SIGMA_ROT[,SIGMA_LEG]]`` (:func:`parse_tracker`) gives a
:class:`TrackerNoise`; what to enter for a datasheet's MPE ``U = a + b L``: ``docs/metrology.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TrackerNoise", "DEFAULT_DISTANCE", "TRACKER_HELP", "parse_tracker", "position_covariance",
           "position_whitening"]

#: Distance (m) from the tracker at which :attr:`TrackerNoise.position` states the isotropic
#: equivalent until the data are known (:meth:`TrackerNoise.at`): a tracker about 3 m from the
#: robot, as in the project's simulations of a tracker station.
DEFAULT_DISTANCE = 3.0

TRACKER_HELP = ("tracker:ALONG,ACROSS[,SIGMA_ROT[,SIGMA_LEG]]: a laser tracker at the origin of each station's frame, "
                "ALONG the distance meter's standard deviation in m, ACROSS the angles' in rad (1 um/m = 1e-6), e.g. "
                "tracker:5e-6,1e-5; SIGMA_ROT (rad, default ACROSS) and SIGMA_LEG (m, default ALONG) as for SIGMA")


@dataclass(frozen=True)
class TrackerNoise:
    """A laser tracker's anisotropic noise (module docstring); ``along`` in m, ``across`` in rad.

    Used where a :class:`~iwr_calib.measure.dataset.Noise` is: ``rotation`` (rad) and ``leg`` (m)
    are the isotropic sigmas of a measured orientation and of the leg readings, and
    :attr:`position` is the isotropic equivalent of the position covariance at ``distance`` m
    from the tracker: the per-axis RMS standard deviation ``sqrt(trace(Sigma) / 3)``.
    """

    along: float
    across: float
    rotation: float = None  # type: ignore[assignment]  # always set by __post_init__ (default: across)
    leg: float = None  # type: ignore[assignment]  # always set by __post_init__ (default: along)
    distance: float = DEFAULT_DISTANCE

    def __post_init__(self):
        for name in ("along", "across"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"TrackerNoise.{name} must be positive and finite, got {v!r}")
        if self.rotation is None:
            object.__setattr__(self, "rotation", float(self.across))
        if self.leg is None:
            object.__setattr__(self, "leg", float(self.along))
        if not (np.isfinite(self.distance) and self.distance >= 0):
            raise ValueError(f"TrackerNoise.distance must be >= 0, got {self.distance!r}")

    kind = "tracker"

    @property
    def floor_distance(self) -> float:
        """``r0 = along / across`` (m): within it the covariance is ``along^2 I``."""
        return self.along / self.across

    def lateral(self, r) -> np.ndarray:
        """Standard deviation (m) across the line of sight at distances ``r`` (m): ``across * max(r, r0)``."""
        return self.across * np.maximum(np.asarray(r, dtype=float), self.floor_distance)

    @property
    def position(self) -> float:
        """Isotropic equivalent (m) at :attr:`distance`: ``sqrt((along^2 + 2 lateral^2) / 3)``, the
        per-axis RMS deviation, for the places where only one scalar position sigma makes sense
        (a chi-square check, a predicted accuracy, a printed summary)."""
        lat = float(self.lateral(self.distance))
        return float(np.sqrt((self.along ** 2 + 2.0 * lat ** 2) / 3.0))

    def at(self, points) -> "TrackerNoise":
        """A copy whose :attr:`position` is the per-axis RMS deviation over ``points (N, 3)`` (m, in the
        station frame): ``sqrt(mean_i trace(Sigma_i) / 3)`` exactly (floor included)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if not len(p):
            return self
        lat2 = float(np.mean(self.lateral(np.linalg.norm(p, axis=1)) ** 2))
        return TrackerNoise(self.along, self.across, self.rotation, self.leg, distance=float(np.sqrt(lat2)) / self.across)

    def _parts(self, p) -> tuple[np.ndarray, np.ndarray]:
        """Lateral deviations ``(N,)`` and ``u u^T (N, 3, 3)`` (zero at p = 0; u = p / |p|) of points ``p (N, 3)``."""
        p = np.asarray(p, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must be (N, 3), got {p.shape}")
        r = np.linalg.norm(p, axis=1)
        u = p / np.where(r > 0, r, 1.0)[:, None]
        return self.lateral(r), np.einsum("ni,nj->nij", u, u)

    def covariance(self, p) -> np.ndarray:
        """Covariances ``Sigma (N, 3, 3)`` (m^2) of points ``p (N, 3)`` measured from the tracker (station frame)."""
        lat, uu = self._parts(p)
        return self.along ** 2 * uu + (lat ** 2)[:, None, None] * (np.eye(3) - uu)

    def whitening(self, p) -> np.ndarray:
        """Whitening matrices ``W (N, 3, 3)`` (1/m) with ``W^T W = Sigma^-1``, in closed form (no per-row solve):
        ``W = u u^T / along + (I - u u^T) / lateral``, symmetric; ``W (y - f)`` are unit-variance residuals.
        At ``|p| <= r0`` (and at ``p = 0``) ``W = I / along``."""
        lat, uu = self._parts(p)
        return uu / self.along + (1.0 / lat)[:, None, None] * (np.eye(3) - uu)

    def covariance_in(self, p_ref, T_ref_station) -> np.ndarray:
        """Covariances ``(N, 3, 3)`` in a reference frame (e.g. M) of points ``p_ref (N, 3)`` given in that
        frame, measured by the tracker of the station at ``T_ref_station`` ((4, 4) or (N, 4, 4)):
        ``R Sigma(p_station) R^T``."""
        R, p_st = _to_station(p_ref, T_ref_station)
        return R @ self.covariance(p_st) @ np.swapaxes(R, -1, -2)

    def whitening_in(self, p_ref, T_ref_station) -> np.ndarray:
        """Whitening ``(N, 3, 3)`` of residuals expressed in the reference frame: ``W(p_station) R^T``."""
        R, p_st = _to_station(p_ref, T_ref_station)
        return self.whitening(p_st) @ np.swapaxes(R, -1, -2)

    def to_dict(self) -> dict:
        """JSON-ready: the tracker figures and the isotropic equivalents (the keys of ``Noise.to_dict``)."""
        return {"kind": "tracker", "along_m": self.along, "across_rad": self.across, "leg_m": self.leg,
                "position_m": self.position, "rotation_rad": self.rotation, "reference_distance_m": self.distance}


def _to_station(p_ref, T_ref_station) -> tuple[np.ndarray, np.ndarray]:
    T = np.asarray(T_ref_station, dtype=float)
    p = np.asarray(p_ref, dtype=float).reshape(-1, 3)
    R, t = T[..., :3, :3], T[..., :3, 3]
    p_st = np.einsum("...ji,...j->...i", R, p - t)            # R^T (p - t)
    return np.broadcast_to(R, (len(p), 3, 3)), np.asarray(p_st).reshape(-1, 3)


def position_covariance(noise, p) -> np.ndarray:
    """Covariances ``(N, 3, 3)`` (m^2) of measured positions ``p (N, 3)`` (station frame) for either noise
    model: a :class:`TrackerNoise`'s, or ``noise.position^2 I`` for the isotropic
    :class:`~iwr_calib.measure.dataset.Noise`."""
    if isinstance(noise, TrackerNoise):
        return noise.covariance(p)
    n = len(np.asarray(p, dtype=float).reshape(-1, 3))
    return np.broadcast_to(float(noise.position) ** 2 * np.eye(3), (n, 3, 3)).copy()


def position_whitening(noise, p) -> np.ndarray:
    """Whitening matrices ``(N, 3, 3)`` (1/m) of measured positions for either noise model (``I / position``
    for the isotropic one): ``W^T W`` is the inverse of :func:`position_covariance`."""
    if isinstance(noise, TrackerNoise):
        return noise.whitening(p)
    n = len(np.asarray(p, dtype=float).reshape(-1, 3))
    return np.broadcast_to(np.eye(3) / float(noise.position), (n, 3, 3)).copy()


def parse_tracker(text: str, allow_none: bool = True) -> TrackerNoise:
    """``tracker:ALONG,ACROSS[,SIGMA_ROT[,SIGMA_LEG]]`` (m, rad, rad, m) -> :class:`TrackerNoise`.

    ALONG and ACROSS must be positive (a tracker without noise is ``none``); SIGMA_ROT and SIGMA_LEG
    may be 0 when ``allow_none`` (simulation).  Raises :class:`~iwr_calib.errors.UserError` (one line).
    """
    from iwr_calib.errors import UserError

    body = text[len("tracker:"):] if text.startswith("tracker:") else text
    try:
        parts = [float(x) for x in body.split(",")]
    except ValueError:
        raise UserError(f"--noise {text!r}: {TRACKER_HELP}") from None
    if not 2 <= len(parts) <= 4 or any(not np.isfinite(p) or p < 0 for p in parts):
        raise UserError(f"--noise {text!r}: {TRACKER_HELP}")
    along, across = parts[0], parts[1]
    if along == 0 or across == 0:
        raise UserError(f"--noise {text!r}: ALONG and ACROSS must be positive (e.g. tracker:5e-6,1e-5); a "
                        "noise-free measurement is --noise none")
    if along >= 0.1 or (len(parts) > 3 and parts[3] >= 0.1):
        raise UserError(f"--noise {text!r}: ALONG and SIGMA_LEG are in m (0.005 mm is 5e-6); "
                        f"{max([along] + parts[3:]):g} is not a plausible measurement uncertainty")
    if across >= 0.01 or (len(parts) > 2 and parts[2] >= 0.1):
        raise UserError(f"--noise {text!r}: ACROSS and SIGMA_ROT are in rad (a datasheet's 10 um/m is 1e-5); "
                        f"{max(parts[1:3]):g} is not a plausible angular uncertainty")
    rot = parts[2] if len(parts) > 2 else across
    leg = parts[3] if len(parts) > 3 else along
    if not allow_none and (rot == 0 or leg == 0):
        raise UserError(f"--noise {text!r}: a stated measurement uncertainty must be positive (SIGMA_ROT, SIGMA_LEG)")
    return TrackerNoise(along, across, rotation=rot or 1e-12, leg=leg or 1e-12)
