"""The thesis' error models: the DH hybrid model (``dh54``/``dh36``, Ch. 3.1.2) and the POE model
(``poe60``, Ch. 3.2.2), as :class:`~iwr_calib.calibrate.tangent.ErrorModel` subclasses (exact: the
perturbed geometry is used by the same exact kinematics; the thesis' first-order DH model is
:mod:`iwr_calib.calibrate.dh_first_order`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.calibrate.tangent import XYZ, ErrorModel, _stack, target_parameters
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.errors import ConfigError
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry
from iwr_calib.model.first_order import dh_matrix as _dh_matrix  # noqa: F401  (re-exported)
from iwr_calib.model.kinematics import joint_motions


DH_PARAMS = (("link1", "theta"), ("link1", "alpha"), ("link2", "theta"), ("link2", "alpha"),
             ("link3", "theta"), ("link3", "alpha"), ("link3", "d"), ("link3", "a"),
             ("link4", "theta"), ("link4", "alpha"), ("link4", "d"), ("link4", "a"))


@dataclass(eq=False)
class DHModel(ErrorModel):
    """``dh54`` / ``dh36``: DH errors of the carriage (thesis order), hexapod point/leg errors.

    Link k's DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha) is, without its joint variable, the
    placement of joint k+1 (link 4: the tip); the measurement frame is DH frame {0}.
    """

    dh: np.ndarray = None  # type: ignore[assignment]  # required; set by the factory. (4, 4) rows: theta, d, a, alpha (constant parts)
    with_A: bool = True
    config: dict | None = None

    @classmethod
    def build(cls, name: str, nominal: Geometry, config: dict | None = None) -> "DHModel":
        """``dh54`` (with the A_i errors) or ``dh36`` (without) around ``nominal``; ``config`` has the DH table."""
        with_A = name != "dh36"
        params = [Parameter(link, "dh", axis) for link, axis in DH_PARAMS] + _hexapod_parameters(with_A)
        return cls(name=name, parameters=tuple(params) + tuple(target_parameters(nominal)), nominal=nominal,
                   dh=_dh_table(config), with_A=with_A, config=config)

    def robot_geometry(self, theta: np.ndarray) -> Geometry:
        theta = _stack(theta)
        lead = theta.shape[:-1]
        dh = np.broadcast_to(self.dh, lead + (4, 4)).copy()
        col = {"theta": 0, "d": 1, "a": 2, "alpha": 3}
        for j, (link, axis) in enumerate(DH_PARAMS):
            dh[..., int(link[4]) - 1, col[axis]] += theta[..., j]
        fixed = _dh_matrix(dh[..., 0], dh[..., 1], dh[..., 2], dh[..., 3])  # (..., 4, 4, 4)
        placements = np.concatenate([np.broadcast_to(np.eye(4), lead + (1, 4, 4)), fixed[..., :3, :, :]], axis=-3)
        k = 12
        nom = self.nominal
        A = np.broadcast_to(nom.A, lead + (6, 3)).copy()
        if self.with_A:
            A = A + theta[..., k:k + 18].reshape(lead + (6, 3))
            k += 18
        B = nom.B + theta[..., k:k + 18].reshape(lead + (6, 3))
        legs = nom.leg_offsets + theta[..., k + 18:k + 24]
        return Geometry(base=np.broadcast_to(nom.base, lead + (4, 4)).copy(), placements=placements, axes=nom.axes,
                        kinds=nom.kinds, joint_offsets=np.broadcast_to(nom.joint_offsets, lead + (4,)).copy(),
                        tip=fixed[..., 3, :, :], A=A, B=B, leg_offsets=legs, home=nom.home, axis_names=nom.axis_names)


@dataclass(eq=False)
class POEModel(ErrorModel):
    """``poe60``: joint twists in S (thesis Ch. 3.2), hexapod point and leg errors.

    Twist k is ``[v, w]`` at the reference configuration (readings zero); prismatic joints
    have ``w = 0`` (not a parameter) and a unit ``v``; revolute joints a unit ``w`` and
    ``w . v = 0``.  The parameters perturb the components; the geometry uses the normalised
    twist (unit axis, the line kept), so the six normalisation directions are unidentifiable by
    construction and reported as such.
    """

    twists: np.ndarray = None  # type: ignore[assignment]  # set by the factory; (4, 6) nominal twists in S
    frames0: np.ndarray = None  # type: ignore[assignment]  # set by the factory; (4, 4, 4) nominal pre-motion joint frames in S at q = 0
    G0: np.ndarray = None  # type: ignore[assignment]  # set by the factory; pose of H in S at q = 0
    config: dict | None = None

    @classmethod
    def build(cls, name: str, nominal: Geometry, config: dict | None = None) -> "POEModel":
        """``poe60`` around ``nominal``: its twists, joint frames and pose of H at q = 0 come from ``nominal``."""
        twists, frames0, G0 = poe_reference(nominal)
        params = []
        for k in range(4):
            axes = ("vx", "vy", "vz") if nominal.kinds[k] == "prismatic" else ("wx", "wy", "wz", "vx", "vy", "vz")
            params += [Parameter(f"q{k + 1}", "twist", a) for a in axes]
        params += _hexapod_parameters(True)
        return cls(name="poe60", parameters=tuple(params) + tuple(target_parameters(nominal)), nominal=nominal,
                   twists=twists, frames0=frames0, G0=G0, config=config)

    def robot_geometry(self, theta: np.ndarray) -> Geometry:
        theta = _stack(theta)
        lead = theta.shape[:-1]
        nom = self.nominal
        frames = []
        k = 0
        for j in range(4):
            F0 = self.frames0[j]
            w0 = F0[:3, :3] @ nom.axes[j]
            if nom.kinds[j] == "prismatic":
                v = self.twists[j, :3] + theta[..., k:k + 3]
                k += 3
                axis = v / np.linalg.norm(v, axis=-1, keepdims=True)
                origin = np.broadcast_to(F0[:3, 3], lead + (3,))
            else:
                w = self.twists[j, 3:] + theta[..., k:k + 3]
                v = self.twists[j, :3] + theta[..., k + 3:k + 6]
                k += 6
                nw = np.linalg.norm(w, axis=-1, keepdims=True)
                axis = w / nw
                point = np.cross(w, v) / nw**2          # point of the line closest to S's origin
                rel = F0[:3, 3] - point
                origin = point + np.sum(rel * axis, -1, keepdims=True) * axis
            cr = np.cross(w0, axis)
            s = np.linalg.norm(cr, axis=-1, keepdims=True)
            ang = np.arctan2(s, np.sum(w0 * axis, -1, keepdims=True))
            rvec = np.where(s > 1e-15, cr / np.where(s > 1e-15, s, 1.0) * ang, 0.0)
            F = np.zeros(lead + (4, 4))
            F[..., :3, :3] = se3.exp3(rvec) @ F0[:3, :3]
            F[..., :3, 3] = origin
            F[..., 3, 3] = 1.0
            frames.append(F)
        placements = [frames[0]] + [se3.inv(frames[j - 1]) @ frames[j] for j in range(1, 4)]
        tip = se3.inv(frames[3]) @ self.G0
        A = nom.A + theta[..., k:k + 18].reshape(lead + (6, 3))
        B = nom.B + theta[..., k + 18:k + 36].reshape(lead + (6, 3))
        legs = nom.leg_offsets + theta[..., k + 36:k + 42]
        return Geometry(base=np.broadcast_to(nom.base, lead + (4, 4)).copy(), placements=np.stack(placements, axis=-3),
                        axes=nom.axes, kinds=nom.kinds, joint_offsets=np.zeros(lead + (4,)), tip=tip, A=A, B=B,
                        leg_offsets=legs, home=nom.home, axis_names=nom.axis_names)

    def scales(self) -> np.ndarray:
        """1e-3 for every component (m for moments of revolute joints, unitless otherwise)."""
        return np.full(self.n, 1e-3)


def _hexapod_parameters(with_A: bool = True) -> list[Parameter]:
    ps = []
    if with_A:
        ps += [Parameter(f"A{i}", "point", a) for i in range(1, 7) for a in XYZ]
    ps += [Parameter(f"B{i}", "point", a) for i in range(1, 7) for a in XYZ]
    ps += [Parameter(f"l{i}", "offset") for i in range(1, 7)]
    return ps


def _dh_table(config: dict | None) -> np.ndarray:
    if not config or "dh" not in config.get("carriage", {}):
        raise ConfigError("the DH models (dh54, dh36) need a robot config with a carriage 'dh' table "
                          "(e.g. --robot thesis_dh)")
    return np.array([[r["theta"], r["d"], r["a"], r["alpha"]] for r in config["carriage"]["dh"]], dtype=float)


def poe_reference(nominal: Geometry):
    """Nominal twists ``(4, 6)`` in S, pre-motion joint frames in S and the pose of H in S at q = 0."""
    T = np.eye(4)
    frames, twists = [], []
    for k in range(4):
        F = T @ nominal.placements[k]
        frames.append(F)
        w = F[:3, :3] @ nominal.axes[k]
        o = F[:3, 3]
        twists.append(np.concatenate([w, np.zeros(3)]) if nominal.kinds[k] == "prismatic"
                      else np.concatenate([-np.cross(w, o), w]))
        T = F @ joint_motions(nominal.kinds[k], nominal.axes[k], nominal.joint_offsets[k])
    return np.array(twists), np.array(frames), T @ nominal.tip
