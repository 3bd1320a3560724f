"""The ``full`` tangent of an IWR geometry and the :class:`ErrorModel` base class.

Shared by every error model (:mod:`iwr_calib.calibrate.errormodels` for ``full`` and the factory,
:mod:`iwr_calib.calibrate.thesis_models` for the thesis' ``dh54``/``dh36``/``poe60``,
:mod:`iwr_calib.calibrate.dh_first_order` for ``dh54-linear``), so that none of them imports another:

* the tangent layout (``FULL``, the slices ``T_BASE`` ... ``T_LEG``) and the measured targets' entries
  after it; :func:`apply_tangent` and :func:`tangent_between` move between geometries and tangents;
* :class:`ErrorModel`: ``parameters``, ``nominal``, ``geometry(theta)`` and ``tangent_jacobian``;
  each subclass builds itself (:meth:`ErrorModel.build`), which :meth:`ErrorModel.with_nominal` uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry
from iwr_calib.calibrate.parameters import Parameter

PLACEMENT_AXES = ("tx", "ty", "tz", "rx", "ry", "rz")
XYZ = ("x", "y", "z")


def full_parameters() -> tuple[Parameter, ...]:
    """The 82 parameters of the ``full`` model (also the tangent layout of every model)."""
    ps = [Parameter("base", "placement", a) for a in PLACEMENT_AXES]
    for k in range(1, 5):
        ps += [Parameter(f"q{k}", "placement", a) for a in PLACEMENT_AXES]
        ps.append(Parameter(f"q{k}", "offset"))
    ps += [Parameter("tip", "placement", a) for a in PLACEMENT_AXES]
    ps += [Parameter(f"A{i}", "point", a) for i in range(1, 7) for a in XYZ]
    ps += [Parameter(f"B{i}", "point", a) for i in range(1, 7) for a in XYZ]
    ps += [Parameter(f"l{i}", "offset") for i in range(1, 7)]
    return tuple(ps)


FULL = full_parameters()
N_TANGENT = len(FULL)
# slices of the tangent vector
T_BASE = slice(0, 6)
T_JOINT = [slice(6 + 7 * k, 12 + 7 * k) for k in range(4)]
T_OFFSET = [6 + 7 * k + 6 for k in range(4)]
T_TIP = slice(34, 40)
T_A = slice(40, 58)
T_B = slice(58, 76)
T_LEG = slice(76, 82)
N_CHAIN = 40  # base, joints (placement + offset), tip

# Measured targets extend the tangent after the 82 robot entries: a point target by a shift
# (x, y, z in T, m), a frame target by a right twist of its placement (tx..rz), in target order.
TARGET_DIM = {"point": 3, "frame": 6}


def target_parameters(g: Geometry) -> list[Parameter]:
    """Parameters of the (unknown) targets of ``g``: element = target name."""
    ps: list[Parameter] = []
    for name, kind in zip(g.target_names, g.target_kinds):
        axes = XYZ if kind == "point" else PLACEMENT_AXES
        ps += [Parameter(name, "point" if kind == "point" else "placement", a) for a in axes]
    return ps


def n_tangent(g: Geometry) -> int:
    """Length of the full tangent of ``g``: 82 robot entries and the targets' entries."""
    return N_TANGENT + sum(TARGET_DIM[k] for k in g.target_kinds)


def target_slices(g: Geometry) -> list[slice]:
    """Tangent slice of each target of ``g``."""
    out, start = [], N_TANGENT
    for k in g.target_kinds:
        out.append(slice(start, start + TARGET_DIM[k]))
        start += TARGET_DIM[k]
    return out


def _perturb_targets(g: Geometry, delta_t: np.ndarray, lead: tuple) -> np.ndarray:
    """Target placements ``(lead, K, 4, 4)`` moved by their tangent entries ``delta_t (lead, nt)``."""
    P = np.array(np.broadcast_to(np.asarray(g.targets, dtype=float), lead + np.shape(g.targets)))
    j = 0
    for k, kind in enumerate(g.target_kinds):
        d = TARGET_DIM[kind]
        if kind == "point":
            P[..., k, :3, 3] += delta_t[..., j:j + 3]
        else:
            P[..., k, :, :] = P[..., k, :, :] @ se3.exp6(delta_t[..., j:j + 6])
        j += d
    return P


def with_targets(g: Geometry, nominal: Geometry, delta_t: np.ndarray | None = None) -> Geometry:
    """``g`` (a robot geometry, possibly a population) carrying ``nominal``'s targets, moved by ``delta_t``."""
    if not nominal.n_targets:
        return g
    lead = np.shape(g.base)[:-2]
    nt = n_tangent(nominal) - N_TANGENT
    delta_t = np.zeros(lead + (nt,)) if delta_t is None else delta_t
    return g.copy(targets=_perturb_targets(nominal, delta_t, lead), target_kinds=nominal.target_kinds,
                  target_names=nominal.target_names)


def _stack(theta: np.ndarray) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    if theta.ndim not in (1, 2):
        raise ValueError("theta must be (n,) or (P, n)")
    return theta


def apply_tangent(g: Geometry, delta: np.ndarray) -> Geometry:
    """Geometry perturbed by a ``full`` tangent vector ``delta (n_tangent,)`` or ``(P, n_tangent)``."""
    delta = _stack(delta)
    lead = delta.shape[:-1]

    def bc(x):
        return np.broadcast_to(np.asarray(x, dtype=float), lead + np.shape(x))

    base = np.asarray(g.base) @ se3.exp6(delta[..., T_BASE])
    placements = np.stack([np.asarray(g.placements[k]) @ se3.exp6(delta[..., T_JOINT[k]]) for k in range(4)], axis=-3)
    offsets = bc(g.joint_offsets) + np.stack([delta[..., i] for i in T_OFFSET], axis=-1)
    tip = np.asarray(g.tip) @ se3.exp6(delta[..., T_TIP])
    A = bc(g.A) + delta[..., T_A].reshape(lead + (6, 3))
    B = bc(g.B) + delta[..., T_B].reshape(lead + (6, 3))
    legs = bc(g.leg_offsets) + delta[..., T_LEG]
    out = Geometry(base=base, placements=placements, axes=g.axes, kinds=g.kinds, joint_offsets=offsets, tip=tip,
                   A=A, B=B, leg_offsets=legs, home=g.home, axis_names=g.axis_names)
    return with_targets(out, g, delta[..., N_TANGENT:])


def tangent_between(g0: Geometry, g1: Geometry) -> np.ndarray:
    """The ``full`` tangent ``delta`` with ``apply_tangent(g0, delta) == g1`` (g0 unstacked)."""
    lead = np.shape(g1.base)[:-2]
    d = np.zeros(lead + (n_tangent(g0),))
    d[..., T_BASE] = se3.log6(se3.inv(g0.base) @ g1.base)
    for k in range(4):
        d[..., T_JOINT[k]] = se3.log6(se3.inv(g0.placements[k]) @ g1.placements[..., k, :, :])
        d[..., T_OFFSET[k]] = g1.joint_offsets[..., k] - g0.joint_offsets[k]
    d[..., T_TIP] = se3.log6(se3.inv(g0.tip) @ g1.tip)
    d[..., T_A] = (g1.A - g0.A).reshape(lead + (18,))
    d[..., T_B] = (g1.B - g0.B).reshape(lead + (18,))
    d[..., T_LEG] = g1.leg_offsets - g0.leg_offsets
    for k, (kind, sl) in enumerate(zip(g0.target_kinds, target_slices(g0))):
        if kind == "point":
            d[..., sl] = g1.targets[..., k, :3, 3] - g0.targets[k, :3, 3]
        else:
            d[..., sl] = se3.log6(se3.inv(g0.targets[k]) @ g1.targets[..., k, :, :])
    return d


@dataclass(eq=False)
class ErrorModel:
    """Base class: ``parameters``, a nominal geometry, and ``geometry(theta)``."""

    name: str
    parameters: tuple[Parameter, ...]
    nominal: Geometry

    @property
    def n(self) -> int:
        return len(self.parameters)

    @property
    def n_robot(self) -> int:
        """Parameters of the robot (the targets' follow them)."""
        return self.n - (n_tangent(self.nominal) - N_TANGENT)

    def robot_geometry(self, theta: np.ndarray) -> Geometry:  # pragma: no cover - abstract
        raise NotImplementedError

    def geometry(self, theta: np.ndarray) -> Geometry:
        """The geometry of ``theta (n,)`` or a population ``(P, n)``, targets included."""
        theta = _stack(theta)
        nr = self.n_robot
        return with_targets(self.robot_geometry(theta[..., :nr]), self.nominal, theta[..., nr:])

    def zero(self) -> np.ndarray:
        """The parameter vector of the nominal robot."""
        return np.zeros(self.n)

    def scales(self) -> np.ndarray:
        """Typical magnitudes (1 mm, 1 mrad) used to scale columns and DE bounds."""
        return np.array([1e-3 for _ in self.parameters])

    def tangent_jacobian(self, theta: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """d(full tangent)/d(theta), ``(n_tangent, n)``, at ``geometry(theta)`` (central differences)."""
        theta = np.asarray(theta, dtype=float)
        h = step * self.scales()
        pop = np.concatenate([theta + np.diag(h), theta - np.diag(h)])
        g0 = self.geometry(theta)
        tang = tangent_between(g0, self.geometry(pop))
        return ((tang[: self.n] - tang[self.n:]) / (2 * h[:, None])).T

    def index(self, p: Parameter) -> int:
        return self.parameters.index(p)

    def with_nominal(self, nominal: Geometry) -> "ErrorModel":
        """The same model around another nominal geometry (e.g. after registering the base)."""
        return type(self).build(self.name, nominal, getattr(self, "config", None))

    @classmethod
    def build(cls, name: str, nominal: Geometry, config: dict | None = None) -> "ErrorModel":  # pragma: no cover
        """Model ``name`` of this class around ``nominal`` (what :func:`make_error_model` calls)."""
        raise NotImplementedError

    def perturbed_robot(self, robot, theta: np.ndarray):
        """A :class:`~iwr_calib.model.robot.Robot` whose Pinocchio model carries ``geometry(theta)``."""
        return robot.with_geometry(self.geometry(np.asarray(theta, dtype=float)))
