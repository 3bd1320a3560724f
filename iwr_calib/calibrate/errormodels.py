"""Error models: maps from a parameter vector to a perturbed robot geometry.

Every model maps ``theta (n,)`` (or a population ``(P, n)``) to a :class:`Geometry` that the
same exact kinematics as the nominal robot then use (no first-order expansion), and to a
perturbed Pinocchio model (:meth:`ErrorModel.perturbed_robot`).  Models:

* ``full`` (82 parameters, the default): base frame (6), a 6-DOF placement error and an offset
  for each carriage joint (4 x 7), the carriage tip (6), A_i and B_i (36), leg offsets (6).
  Deliberately redundant: :mod:`iwr_calib.calibrate.identifiability` finds what the data determine.
* ``dh54`` / ``dh36``: the thesis' DH hybrid model (Ch. 3.1.2; 12 DH errors of the carriage,
  42 / 24 of the hexapod; ``dh36`` has no A_i errors).  Needs a config with a ``dh`` table.
* ``poe60``: the thesis' POE model (Ch. 3.2.2; 18 twist components of the carriage joints in S,
  normalised to unit axes / orthogonal moments as in Ch. 4.3, plus the 42 hexapod errors).

Derivatives: every model provides :meth:`ErrorModel.tangent_jacobian`, the derivative of the
geometry w.r.t. theta expressed in the ``full`` tangent (right twists of placements, offsets,
point shifts).  It does not depend on the poses and is taken by central differences of the
cheap parameter-to-geometry map; all pose-dependent derivatives are analytic
(:mod:`iwr_calib.calibrate.objectives`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.model import se3
from iwr_calib.errors import UserError
from iwr_calib.model.geometry import Geometry
from iwr_calib.calibrate.parameters import Parameter

PLACEMENT_AXES = ("tx", "ty", "tz", "rx", "ry", "rz")
XYZ = ("x", "y", "z")


# Order in which parameters are preferred for dropping (first = dropped first).
_DROP_ORDER = {("tip", "placement"): 0, ("q1", "offset"): 1, ("q2", "offset"): 1, ("q3", "offset"): 2,
               ("q4", "offset"): 2}


def _joint_number(element: str) -> int | None:
    return int(element[1]) if len(element) == 2 and element[0] == "q" and element[1].isdigit() else None


def drop_preference(p: Parameter, index: int) -> tuple:
    """The IWR's preference for holding a parameter at nominal in an unidentifiable direction
    (lower = held first; :func:`iwr_calib.calibrate.identifiability.analyse`'s ``order``): frame-like
    parameters (the carriage tip, joint offsets, placements, the base) before joint centres, legs last."""
    k = _joint_number(p.element)
    r: float
    if (p.element, p.kind) in _DROP_ORDER:
        r = _DROP_ORDER[(p.element, p.kind)]
    elif p.element == "tip" or p.element == "tool":
        r = 0
    elif p.kind == "offset" and k is not None:
        r = 1.5
    elif p.kind == "placement" and k is not None:
        r = 3 + (4 - k) * 0.1   # later joints first
    elif p.kind in ("twist", "dh"):
        r = 3
    elif p.kind == "offset" and p.element.startswith("l") and p.element[1:].isdigit():
        r = 7
    elif p.kind in ("placement", "offset"):
        r = 4.5   # other robots' joints: after the base
    elif p.element == "base":
        r = 4
    elif p.kind == "point" and p.element.startswith("A"):
        r = 5
    elif p.kind == "point" and p.element.startswith("B"):
        r = 6
    else:
        r = 7
    if p.element == "base":
        r = 4
    return (r, index)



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
        return make_error_model(self.name, nominal, config=getattr(self, "config", None))

    def perturbed_robot(self, robot, theta: np.ndarray):
        """A :class:`~iwr_calib.model.robot.Robot` whose Pinocchio model carries ``geometry(theta)``."""
        return robot.with_geometry(self.geometry(np.asarray(theta, dtype=float)))


@dataclass(eq=False)
class FullModel(ErrorModel):
    """``full``: every placement, offset and joint centre (82 parameters)."""

    def robot_geometry(self, theta: np.ndarray) -> Geometry:
        return apply_tangent(self.nominal.copy(targets=np.zeros((0, 4, 4)), target_kinds=(), target_names=()),
                             theta)

    def tangent_jacobian(self, theta: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """d(full tangent)/d(theta), exact: the parameters are the tangent, so it is the identity
        but for the right Jacobian of exp6 on each placement twist (``pin.Jexp6``)."""
        import pinocchio as pin

        theta = np.asarray(theta, dtype=float)
        J = np.eye(self.n)
        blocks = [T_BASE, *T_JOINT, T_TIP]
        blocks += [sl for sl, k in zip(target_slices(self.nominal), self.nominal.target_kinds) if k == "frame"]
        for sl in blocks:
            J[sl, sl] = pin.Jexp6(theta[sl])
        return J


MODEL_NAMES = ("full", "dh54", "dh36", "poe60")


def make_error_model(name: str, nominal: Geometry, config: dict | None = None) -> ErrorModel:
    """Build error model ``name`` (one of ``full, dh54, dh36, poe60``) around ``nominal``."""
    from iwr_calib.calibrate.thesis_models import DH_PARAMS, DHModel, POEModel, _dh_table, _hexapod_parameters, poe_reference

    tp = tuple(target_parameters(nominal))
    if name == "full":
        return FullModel(name="full", parameters=FULL + tp, nominal=nominal)
    if name in ("dh54", "dh36"):
        with_A = name == "dh54"
        params = [Parameter(link, "dh", axis) for link, axis in DH_PARAMS] + _hexapod_parameters(with_A)
        return DHModel(name=name, parameters=tuple(params) + tp, nominal=nominal, dh=_dh_table(config), with_A=with_A,
                       config=config)
    if name == "poe60":
        twists, frames0, G0 = poe_reference(nominal)
        params = []
        for k in range(4):
            axes = ("vx", "vy", "vz") if nominal.kinds[k] == "prismatic" else ("wx", "wy", "wz", "vx", "vy", "vz")
            params += [Parameter(f"q{k + 1}", "twist", a) for a in axes]
        params += _hexapod_parameters(True)
        return POEModel(name="poe60", parameters=tuple(params) + tp, nominal=nominal, twists=twists, frames0=frames0,
                        G0=G0, config=config)
    raise UserError(f"unknown error model {name!r}; choose one of {', '.join(MODEL_NAMES)}")


def platform_gauge(em: ErrorModel) -> np.ndarray | None:
    """The 6 parameter directions ``(n, 6)`` that move the tool frame T with all B_i and targets.

    When only targets are measured (not T itself), a rigid motion ``g`` of T re-expresses every
    point fixed to the platform (``B_i -> g^-1 B_i``, targets likewise) and changes no
    measurement: a 6-DOF gauge.  None when the model has no B_i or no targets.
    """
    g = em.nominal
    if not g.n_targets:
        return None
    index = {p: j for j, p in enumerate(em.parameters)}
    G = np.zeros((em.n, 6))
    for c in range(6):
        xi = np.zeros(6)
        xi[c] = 1.0
        v, w = xi[:3], xi[3:]
        for i in range(6):
            d = -(v + np.cross(w, g.B[i]))
            for a, ax in enumerate(XYZ):
                j = index.get(Parameter(f"B{i + 1}", "point", ax))
                if j is None:
                    return None
                G[j, c] = d[a]
        for k, (name, kind) in enumerate(zip(g.target_names, g.target_kinds)):
            P = g.targets[k]
            if kind == "point":
                d = -(v + np.cross(w, P[:3, 3]))
                comps = zip(XYZ, d)
            else:
                Pinv = se3.inv(P)
                R, p = Pinv[:3, :3], Pinv[:3, 3]
                Ad = np.zeros((6, 6))
                Ad[:3, :3], Ad[3:, 3:], Ad[:3, 3:] = R, R, se3.skew(p) @ R
                comps = zip(PLACEMENT_AXES, -(Ad @ xi))
            kind_p = "point" if kind == "point" else "placement"
            for ax, val in comps:
                j = index.get(Parameter(name, kind_p, ax))
                if j is not None:
                    G[j, c] = val
    return G


def __getattr__(name: str):
    # the thesis' models live in thesis_models; their names stay reachable from here
    if name in ("DHModel", "POEModel", "DH_PARAMS", "poe_reference", "_dh_matrix", "_dh_table", "_hexapod_parameters"):
        from iwr_calib.calibrate import thesis_models

        return getattr(thesis_models, name)
    raise AttributeError(f"module 'iwr_calib.calibrate.errormodels' has no attribute {name!r}")
