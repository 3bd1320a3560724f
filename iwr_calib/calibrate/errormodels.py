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
* ``dh54-linear``: THE THESIS' FIRST-ORDER APPROXIMATION of ``dh54`` (Eqs. 24-25, 28-29), the one
  model that linearises: :mod:`iwr_calib.calibrate.dh_first_order`.

The tangent layout and the :class:`ErrorModel` base live in :mod:`iwr_calib.calibrate.tangent`
(re-exported here); each model class builds itself (``build``), :func:`make_error_model` picks it
by name, so the model modules do not import this one.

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

from iwr_calib.calibrate.tangent import (  # noqa: F401  (the tangent layout, re-exported)
    PLACEMENT_AXES, XYZ, full_parameters, FULL, N_TANGENT, T_BASE, T_JOINT, T_OFFSET, T_TIP, T_A, T_B, T_LEG,
    N_CHAIN, TARGET_DIM, target_parameters, n_tangent, target_slices, _perturb_targets, with_targets, _stack,
    apply_tangent, tangent_between, ErrorModel,
)
from iwr_calib.calibrate.thesis_models import (  # noqa: F401  (the thesis' models, re-exported)
    DH_PARAMS, DHModel, POEModel, poe_reference, _dh_matrix, _dh_table, _hexapod_parameters,
)
from iwr_calib.calibrate.dh_first_order import DHFirstOrderModel  # noqa: F401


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


@dataclass(eq=False)
class FullModel(ErrorModel):
    """``full``: every placement, offset and joint centre (82 parameters)."""

    @classmethod
    def build(cls, name: str, nominal: Geometry, config: dict | None = None) -> "FullModel":
        return cls(name="full", parameters=FULL + tuple(target_parameters(nominal)), nominal=nominal)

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


#: The error models by name: the class that builds each (:meth:`ErrorModel.build`).
MODEL_CLASSES: dict[str, type[ErrorModel]] = {"full": FullModel, "dh54": DHModel, "dh36": DHModel,
                                              "poe60": POEModel, "dh54-linear": DHFirstOrderModel}
MODEL_NAMES = tuple(MODEL_CLASSES)


def make_error_model(name: str, nominal: Geometry, config: dict | None = None) -> ErrorModel:
    """Build error model ``name`` (one of :data:`MODEL_NAMES`) around ``nominal``."""
    cls = MODEL_CLASSES.get(name)
    if cls is None:
        raise UserError(f"unknown error model {name!r}; choose one of {', '.join(MODEL_NAMES)}")
    return cls.build(name, nominal, config)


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
