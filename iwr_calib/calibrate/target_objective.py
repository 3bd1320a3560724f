"""The family-independent calibration problem: measured target poses against a robot's predictions.

A robot family provides a :class:`PoseModel`: for the readings of ``n`` poses, the predicted
poses in M of its ``K`` targets (points or frames fixed to the tool or tip frame) as a function
of the parameter vector, a convergence mask (closed loops, a finite chain), and the targets'
local twists per unit parameter.  :class:`TargetProblem` turns it and the measurements
(:class:`~iwr_calib.measure.targets.TargetData`) into a :class:`~iwr_calib.calibrate.problem.Problem`
with the residual layout of :mod:`iwr_calib.calibrate.target_residuals`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from iwr_calib.calibrate import target_residuals as TR
from iwr_calib.calibrate.problem import CHUNKED

if TYPE_CHECKING:
    from iwr_calib.calibrate.parameters import Parameter
    from iwr_calib.measure.dataset import Noise
    from iwr_calib.measure.targets import TargetData


class PoseModel(Protocol):
    """Predicted target poses of ``n`` poses' readings as a function of the parameters."""

    @property
    def parameters(self) -> tuple[Parameter, ...]: ...

    @property
    def n(self) -> int: ...

    def target_poses(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(T (..., n, K, 4, 4) in M, converged (..., n))``; a population ``theta (P, n_par)``
        gives the leading ``P`` where the family supports it."""
        ...

    def target_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(T (n, K, 4, 4), G (n, K, 6, n_par))`` with ``T_k(theta + d) = T_k(theta) exp(G_k d)``
        to first order (local twists ``[v, w]``)."""
        ...

    def subset(self, idx) -> PoseModel: ...


class TargetProblem:
    """Weighted residuals of measured targets (:mod:`iwr_calib.calibrate.target_residuals`) of a pose model."""

    def __init__(self, model: PoseModel, targets: TargetData, noise: Noise):
        if model.n != len(targets.position):
            raise ValueError(f"{model.n} poses of readings but {len(targets.position)} of measurements")
        self.model, self.targets, self.noise = model, targets, noise
        self._observed = TR.observed_mask(targets)
        self.weights = TR.position_weights(targets, noise)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return self.model.parameters

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def per_pose(self) -> int:
        return self.targets.per_pose

    @property
    def m(self) -> int:
        return self.n * self.per_pose

    @property
    def observed(self) -> np.ndarray:
        return self._observed

    @property
    def units(self) -> str:
        return "m (x,y,z), rad (rx,ry,rz) per target"

    @property
    def position_only(self) -> bool:
        return not any(t.kind == "frame" for t in self.targets.targets)

    @property
    def row_of(self) -> np.ndarray:
        """``(m,)`` the pose of each residual row."""
        return np.repeat(np.arange(self.n), self.per_pose)

    @property
    def is_rotation(self) -> np.ndarray:
        """``(m,)`` True for rotation rows."""
        return np.tile(TR.rotation_rows(self.targets), self.n)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        T, converged = self.model.target_poses(theta)
        return TR.residuals(T, converged, self.targets, self.noise, self.weights)

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        T, G = self.model.target_jacobian(theta)
        return TR.jacobian(T, G, self.targets, self.noise, self.weights)

    def pieces(self, theta: np.ndarray, cols: Sequence[int]) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        from iwr_calib.calibrate.lm import chunks

        parts = [self] if self.n <= CHUNKED else [self.subset(c) for c in chunks(self.n)]
        for p in parts:
            yield p.jacobian(theta)[:, cols], p.residuals(theta)

    def subset(self, idx) -> TargetProblem:
        idx = np.asarray(idx)
        return TargetProblem(self.model.subset(idx), self.targets.subset(idx), self.noise)

    def physical(self, r: np.ndarray) -> np.ndarray:
        return TR.physical(r, self.targets, self.noise, self.weights)
