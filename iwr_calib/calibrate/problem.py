"""Calibration problems: the weighted residuals of one data set as functions of the parameters.

Every robot family hands the shared fitting engine (:mod:`iwr_calib.calibrate.engine`: least
squares, outlier search, covariance; DE and MCMC where the family offers them) a
:class:`Problem`.  Its layout is fixed: ``per_pose`` residual rows per pose, in pose order, so
``residuals(theta).reshape(n, per_pose)`` is one row per pose; a value that was not measured
(a target hidden in that pose) is a zero residual with a zero Jacobian row and ``observed``
False, so it neither pulls the fit nor counts as a degree of freedom.  Residuals are divided by
the stated measurement standard deviations (a well-fitted model has residuals of order one).

:class:`ModelProblem` is the IWR's: an :class:`~iwr_calib.calibrate.objectives.Objective` (legs or
poses) of an error model; :class:`~iwr_calib.calibrate.target_objective.TargetProblem` is the
family-independent one of measured target poses.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from iwr_calib.calibrate.tangent import ErrorModel
    from iwr_calib.calibrate.objectives import Objective
    from iwr_calib.calibrate.parameters import Parameter


class Problem(Protocol):
    """Weighted residuals ``r(theta)`` of ``n`` poses, ``per_pose`` rows each (module docstring)."""

    @property
    def parameters(self) -> tuple[Parameter, ...]: ...

    @property
    def n(self) -> int:
        """Number of poses."""
        ...

    @property
    def per_pose(self) -> int: ...

    @property
    def m(self) -> int:
        """Number of residual rows, ``n * per_pose``."""
        ...

    @property
    def observed(self) -> np.ndarray:
        """``(m,)`` True where a residual comes from a measured value."""
        ...

    @property
    def units(self) -> str:
        """Words for the physical units of one pose's residual row (outlier reports)."""
        ...

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """``(m,)`` for ``theta (n_par,)``; ``(P, m)`` for a population ``(P, n_par)`` where supported."""
        ...

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """``d residuals / d theta``, ``(m, n_par)``."""
        ...

    def pieces(self, theta: np.ndarray, cols: Sequence[int]) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(J[:, cols], r)`` of consecutive chunks of poses (bounded memory for many poses)."""
        ...

    def subset(self, idx) -> Problem:
        """The same problem on the poses ``idx``."""
        ...

    def physical(self, r: np.ndarray) -> np.ndarray:
        """Residuals ``(m,)`` in physical units (m, rad), one row per pose ``(n, per_pose)``."""
        ...


class ModelProblem:
    """An IWR objective (:class:`~iwr_calib.calibrate.objectives.Objective`) of an error model as a
    :class:`Problem`: ``r(theta) = objective.residuals(em.geometry(theta))``."""

    def __init__(self, objective: Objective, em: ErrorModel):
        self.objective, self.em = objective, em

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return self.em.parameters

    @property
    def n(self) -> int:
        return self.objective.data.n

    @property
    def per_pose(self) -> int:
        return self.objective.per_pose

    @property
    def m(self) -> int:
        return self.objective.m

    @property
    def observed(self) -> np.ndarray:
        return self.objective.observed

    @property
    def units(self) -> str:
        return "m (legs)" if self.objective.kind == "inverse" else "m (x,y,z), rad (rx,ry,rz)"

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        return self.objective.residuals(self.em.geometry(theta))

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        return self.objective.jacobian(self.em, theta)

    def pieces(self, theta: np.ndarray, cols: Sequence[int]) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        from iwr_calib.calibrate.lm import chunks
        from iwr_calib.calibrate.objectives import Objective

        g = self.em.geometry(theta)
        T = self.em.tangent_jacobian(theta)[:, cols]
        obj = self.objective
        parts = [obj] if obj.data.n <= CHUNKED else [Objective(obj.data.subset(c), obj.kind, obj.noise)
                                                      for c in chunks(obj.data.n)]
        for o in parts:
            yield o.tangent_jacobian(g) @ T, o.residuals(g)

    def subset(self, idx) -> ModelProblem:
        from iwr_calib.calibrate.objectives import Objective

        o = self.objective
        return ModelProblem(Objective(o.data.subset(np.asarray(idx)), o.kind, o.noise), self.em)

    def physical(self, r: np.ndarray) -> np.ndarray:
        from iwr_calib.calibrate.objectives import pose_residuals_physical

        return pose_residuals_physical(self.objective, r)


#: Above this many poses a problem's Jacobian is streamed in chunks (:meth:`Problem.pieces`).
CHUNKED = 5000
