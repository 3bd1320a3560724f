"""The robot under load, for any family: the loaded pose model behind calibration, prediction and compensation.

The contract (``docs/stiffness.md``; issue "stiffness"): an external wrench ``W = (f, m)`` acts on
the tool (tip) frame, components in that frame, moment about its origin (N, N m).  Each actuated
joint j (the readings) carries ``tau_j = W . Z_j``, with ``Z_j`` the tool's body twist per unit
reading j with the others held, at the UNLOADED readings (the controller's set-points); it yields
by ``tau_j c_j`` (``c_j``: the joint's compliance); the loaded pose is the exact kinematics at the
yielded readings ``r' = r + c * tau``.  A row whose wrench is zero keeps its readings' own bits.

:class:`LoadedPoseModel` turns a family's readings-level pose model (:class:`ReadingsPoseModel`)
and its compliance model (:class:`ComplianceModel`, parameters ``s``: relative compliances) into a
:class:`~iwr_calib.calibrate.target_objective.PoseModel` whose parameters are the geometry's
followed by ``s``.  Its Jacobian w.r.t. ``s`` is exact (targets' twists per reading at the loaded
readings times ``dc/ds * tau``); w.r.t. the geometry it is the kinematics' at the loaded readings
with tau held: the change of tau with the geometry (relative size deflection x geometry error /
lever arm, a few per cent of the deflection at 1 mm errors) is left out of the Jacobian only; the
residuals are exact, so the fixed point of the fit is too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from iwr_calib.calibrate.parameters import Parameter


class ReadingsPoseModel(Protocol):
    """A family's pose model at given readings (a :class:`~iwr_calib.calibrate.target_objective.PoseModel`
    that can be re-evaluated at other readings and gives twists per reading)."""

    @property
    def parameters(self) -> tuple[Parameter, ...]: ...

    @property
    def n(self) -> int: ...

    @property
    def readings(self) -> np.ndarray:
        """``(n, n_readings)`` SI."""
        ...

    def with_readings(self, readings: np.ndarray) -> ReadingsPoseModel: ...

    def target_poses(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def target_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def reading_twists(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tool twists (n, 6, n_r), target twists (n, K, 6, n_r), converged (n,))`` per unit reading,
        local (body) twists ``[v, w]``; the tool's are where the wrench acts."""
        ...

    def subset(self, idx) -> ReadingsPoseModel: ...


class ComplianceModel(Protocol):
    """A family's joint compliances as functions of the readings and of the parameters ``s``."""

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        """One per reading, in reading order (``Parameter(joint, "compliance")``)."""
        ...

    def compliance(self, readings: np.ndarray, s: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(c (n, n_r), dc/ds (n, n_r))`` at the unloaded readings (m/N or rad/(N m)); ``rows``: the
        loaded poses (the others' values may be NaN)."""
        ...


def yield_readings(readings: np.ndarray, wrench: np.ndarray, Z: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(loaded readings, tau)``: ``tau = Z^T W`` per pose and ``r + c tau`` (rows without load keep ``r``)."""
    loaded = np.any(wrench != 0, axis=1)
    tau = np.where(loaded[:, None], np.einsum("naj,na->nj", np.where(loaded[:, None, None], Z, 0.0), wrench), 0.0)
    dr = np.where(loaded[:, None], np.where(loaded[:, None], c, 0.0) * tau, 0.0)
    return np.where(dr == 0, readings, readings + dr), tau


class LoadedPoseModel:
    """The pose model of a family under per-pose wrenches (module docstring)."""

    def __init__(self, model: ReadingsPoseModel, wrench: np.ndarray, stiffness: ComplianceModel):
        W = np.asarray(wrench, dtype=float)
        if W.shape != (model.n, 6):
            raise ValueError(f"wrench must be ({model.n}, 6) [fx, fy, fz, mx, my, mz], got {W.shape}")
        self.model, self.wrench, self.stiffness = model, W, stiffness
        self.loaded = np.any(W != 0, axis=1)
        self.n_geometry = len(model.parameters)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return tuple(self.model.parameters) + tuple(self.stiffness.parameters)

    @property
    def n(self) -> int:
        return self.model.n

    def split(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        return theta[..., :self.n_geometry], theta[..., self.n_geometry:]

    def yielded(self, theta: np.ndarray):
        """``(loaded model, tau (n, n_r), dc/ds (n, n_r))`` at one parameter vector."""
        g, s = self.split(theta)
        Z, _, ok = self.model.reading_twists(g)
        rows = self.loaded & ok
        c, dc = self.stiffness.compliance(self.model.readings, s, rows)
        Z = np.where(rows[:, None, None], Z, 0.0)
        W = np.where(rows[:, None], self.wrench, 0.0)
        r, tau = yield_readings(self.model.readings, W, Z, c)
        return self.model.with_readings(r), tau, dc

    def target_poses(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        if theta.ndim == 2:             # a population: one member at a time
            out = [self.target_poses(t) for t in theta]
            return np.stack([o[0] for o in out]), np.stack([o[1] for o in out])
        g, _ = self.split(theta)
        model, _, _ = self.yielded(theta)
        T, ok = model.target_poses(g)
        if not self.loaded.all():         # rows without load: the unloaded poses, bit for bit
            T0, ok0 = self.model.target_poses(g)
            T = np.where(self.loaded[:, None, None, None], T, T0)
            ok = np.where(self.loaded, ok, ok0)
        return T, ok

    def target_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, _ = self.split(theta)
        model, tau, dc = self.yielded(theta)
        T, G = model.target_jacobian(g)
        _, Zt, _ = model.reading_twists(g)
        scale = np.where(tau != 0, np.nan_to_num(dc) * tau, 0.0)                 # d r'_j / d s_j
        return T, np.concatenate([G, Zt * scale[:, None, None, :]], axis=-1)

    def subset(self, idx) -> LoadedPoseModel:
        idx = np.asarray(idx)
        return LoadedPoseModel(self.model.subset(idx), self.wrench[idx], self.stiffness)


def has_loads(wrench: np.ndarray | None) -> bool:
    """Whether a data set carries a load in any row."""
    return wrench is not None and bool(np.any(np.asarray(wrench) != 0))
