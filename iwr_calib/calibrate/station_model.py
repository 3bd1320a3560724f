"""Several tracker stations, for any family: each row measured in its own station's frame.

A campaign moves the laser tracker: row i is measured in the frame of its station ``s(i)``.  The
reference station's frame is M (the robot's base is registered in it); every other station's
frame is a parameter, ``T_M_s = T0_s exp(zeta_s)`` (a right twist of its closed-form start
:func:`iwr_calib.calibrate.stations.register_stations`).  :class:`StationPoseModel` wraps a
family's :class:`~iwr_calib.calibrate.target_objective.PoseModel`: the targets' poses in M become
poses in the row's station frame, ``X = T_M_s^-1 T``, with the local twists of the robot's
parameters unchanged and ``-Ad(X^-1)`` per unit station twist (``X' = exp(-zeta) X``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.calibrate.errormodels import PLACEMENT_AXES
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.model import se3


def station_element(label: str) -> str:
    """The parameter element of station ``label`` (``station:B``)."""
    return f"station:{label}"


@dataclass
class StationLayout:
    """Which station measured each row: ``labels`` in order of first appearance (the reference first),
    ``index (N,)`` the row's station number, ``frames (S, 4, 4)`` the stations' start poses in M."""

    labels: tuple[str, ...]
    index: np.ndarray
    frames: np.ndarray

    @property
    def n_stations(self) -> int:
        return len(self.labels)

    def subset(self, idx) -> StationLayout:
        return StationLayout(self.labels, self.index[np.asarray(idx)], self.frames)


def station_layout(stations, reference: str | None, frames: dict) -> StationLayout:
    """The layout of rows' station labels with the reference first and its start ``frames`` (label -> T_M_s)."""
    labels = [str(s) for s in np.asarray(stations, dtype=object).ravel()]
    order = list(dict.fromkeys(labels))
    ref = order[0] if reference is None else str(reference)
    order = [ref] + [s for s in order if s != ref]
    pos = {s: i for i, s in enumerate(order)}
    return StationLayout(tuple(order), np.array([pos[s] for s in labels], dtype=int),
                         np.stack([np.asarray(frames[s], dtype=float) for s in order]))


class StationPoseModel:
    """A pose model whose rows are measured in their stations' frames (module docstring)."""

    def __init__(self, model, layout: StationLayout):
        self.model, self.layout = model, layout
        self.n_inner = len(model.parameters)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        extra = tuple(Parameter(station_element(s), "placement", a) for s in self.layout.labels[1:]
                      for a in PLACEMENT_AXES)
        return tuple(self.model.parameters) + extra

    @property
    def n(self) -> int:
        return self.model.n

    def station_frames(self, theta: np.ndarray) -> np.ndarray:
        """``(S, 4, 4)`` the stations' poses in M at ``theta`` (the reference's is the identity)."""
        zeta = np.asarray(theta, dtype=float)[self.n_inner:].reshape(-1, 6)
        F = self.layout.frames.copy()
        if len(zeta):
            F[1:] = F[1:] @ se3.exp6(zeta)
        return F

    def _in_stations(self, T: np.ndarray, theta: np.ndarray) -> np.ndarray:
        inv = se3.inv(self.station_frames(theta))[self.layout.index]          # (N, 4, 4)
        return inv[:, None] @ T

    def target_poses(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        if theta.ndim == 2:
            out = [self.target_poses(t) for t in theta]
            return np.stack([o[0] for o in out]), np.stack([o[1] for o in out])
        T, ok = self.model.target_poses(theta[:self.n_inner])
        return self._in_stations(T, theta), ok

    def target_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        T, G = self.model.target_jacobian(theta[:self.n_inner])
        X = self._in_stations(T, theta)
        N, K = X.shape[:2]
        S = self.layout.n_stations
        Gs = np.zeros((N, K, 6, 6 * (S - 1)))
        if S > 1:
            import pinocchio as pin

            adj = -se3.adjoint(se3.inv(X.reshape(-1, 4, 4))).reshape(N, K, 6, 6)
            zeta = theta[self.n_inner:].reshape(-1, 6)
            for s in range(1, S):
                rows = self.layout.index == s
                Jr = np.asarray(pin.Jexp6(pin.Motion(zeta[s - 1])))     # exp(z + d) = exp(z) exp(Jr d)
                Gs[rows, :, :, 6 * (s - 1):6 * s] = adj[rows] @ Jr
        return X, np.concatenate([G, Gs], axis=-1)

    def subset(self, idx) -> StationPoseModel:
        idx = np.asarray(idx)
        return StationPoseModel(self.model.subset(idx), self.layout.subset(idx))
