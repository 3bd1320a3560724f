"""Publication 4's deflection map: how far a machining wrench moves the tool over the workspace.

:func:`deflection_map` samples the workspace (:mod:`iwr_calib.model.workspace`), puts the wrench
on the tool at each sampled configuration (readings = set-points) and solves the loaded poses
exactly (:mod:`iwr_calib.model.elastostatics`), three times: the whole robot, the carriage alone
(the legs rigid, their compliances set to zero) and the hexapod alone (the carriage rigid).  To
first order the deflection is linear in the compliances, so the two shares add up to the whole
as twists (``total = carriage + hexapod`` to second order; their norms do not add).

:func:`plot_deflection_map` draws it: the tool positions over the workspace coloured by the
position deflection (um) and the rotation (mrad), and the whole robot's, the carriage's and the
hexapod's deflection per configuration (sorted), as Publication 4's Figs. 5-6 compare them.
Inputs SI (m, rad, N, N m); the figures show um and mrad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from iwr_calib.model import elastostatics as E
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model import workspace as WS
from iwr_calib.model.stiffness import joint_compliances
from iwr_calib.present.plots import _figure, _finish

__all__ = ["MACHINING_WRENCH", "DeflectionMap", "deflection_map", "plot_deflection_map"]

#: The default machining wrench on the tool, ``[fx, fy, fz, mx, my, mz]`` in T (N, N m), at T's
#: origin: 3 kN axial (the workpiece pushing the tool back along -z of T) and 1 kN lateral (+x of T).
MACHINING_WRENCH = np.array([1000.0, 0.0, -3000.0, 0.0, 0.0, 0.0])

UM, MRAD = 1e6, 1e3
SHARES = ("total", "carriage", "hexapod")
_COLORS = {"total": "#444444", "carriage": "#c44e52", "hexapod": "#4c72b0"}


@dataclass
class DeflectionMap:
    """Deflections of ``n`` sampled configurations under one wrench (SI).

    ``q (n, 4)``, ``legs (n, 6)``: the set-points; ``T_M_T (n, 4, 4)``: the unloaded tool poses;
    ``wrench (6,)`` in T; ``twists[share] (n, 6)``: the exact deflection ``log6(T_unloaded^-1
    T_loaded)`` (body twist in T, [v (m), w (rad)]) of the whole robot (``"total"``), of the carriage
    alone (legs rigid) and of the hexapod alone (carriage rigid); ``position[share] (n, 3)``: the
    tool origin's displacement in M (m); ``rotation[share] (n,)``: the rotation angle (rad).
    """

    q: np.ndarray
    legs: np.ndarray
    T_M_T: np.ndarray
    wrench: np.ndarray
    twists: dict
    position: dict
    rotation: dict

    def position_um(self, share: str = "total") -> np.ndarray:
        """|displacement| of the tool origin (um) per configuration."""
        return np.linalg.norm(self.position[share], axis=1) * UM

    def rotation_mrad(self, share: str = "total") -> np.ndarray:
        """Rotation of the tool (mrad) per configuration."""
        return self.rotation[share] * MRAD

    def summary(self) -> dict:
        """min / median / max of the position (um) and rotation (mrad) deflection of each share."""
        out = {}
        for share in SHARES:
            for name, values in (("position_um", self.position_um(share)), ("rotation_mrad", self.rotation_mrad(share))):
                out[f"{share}_{name}"] = {"min": float(np.min(values)), "median": float(np.median(values)),
                                          "max": float(np.max(values))}
        return out


def deflection_map(robot, wrench: np.ndarray | None = None, *, n: int = 300, seed: int = 0,
                   s: np.ndarray | None = None, limits: WS.WorkspaceLimits = WS.WorkspaceLimits()) -> DeflectionMap:
    """Sample ``n`` workspace configurations of ``robot`` (an IWR :class:`~iwr_calib.model.robot.Robot`)
    and solve their loaded poses under ``wrench`` (default :data:`MACHINING_WRENCH`), whole robot
    and each subsystem alone; ``s`` the stiffness parameters (None: the robot's nominal stiffness)."""
    W = MACHINING_WRENCH if wrench is None else np.asarray(wrench, dtype=float)
    if W.shape != (6,):
        raise ValueError(f"wrench must be [fx, fy, fz, mx, my, mz], got shape {W.shape}")
    geom, spec = robot.geometry, robot.stiffness
    cfg = WS.sample_configurations(geom, robot.ranges, n, seed, limits=limits)
    unloaded = K.tool_poses(geom, cfg.q, cfg.legs)
    c, _ = joint_compliances(cfg.legs, s, spec)
    rigid_legs, rigid_carriage = c.copy(), c.copy()
    rigid_legs[:, 4:] = 0.0
    rigid_carriage[:, :4] = 0.0
    T0 = unloaded.T_M_T
    twists, position, rotation = {}, {}, {}
    for share, comp in zip(SHARES, (c, rigid_legs, rigid_carriage)):
        state = E.loaded_readings(geom, cfg.q, cfg.legs, W, spec=spec, unloaded=unloaded, compliance=comp)
        T = E.loaded_tool_poses(geom, cfg.q, cfg.legs, W, spec=spec, state=state).T_M_T
        twists[share] = se3.log6(se3.inv(T0) @ T)
        position[share] = T[:, :3, 3] - T0[:, :3, 3]
        rotation[share] = se3.rotation_error(T0[:, :3, :3], T[:, :3, :3])
    return DeflectionMap(q=cfg.q, legs=cfg.legs, T_M_T=T0, wrench=W, twists=twists, position=position,
                         rotation=rotation)


def _wrench_label(W: np.ndarray) -> str:
    f, m = W[:3], W[3:]
    text = "f = [" + ", ".join(f"{x / 1e3:g}" for x in f) + "] kN"
    if np.any(m != 0):
        text += ", m = [" + ", ".join(f"{x:g}" for x in m) + "] N m"
    return text + " in T"


def plot_deflection_map(dmap: DeflectionMap, *, title: str | None = None, path=None, force: bool = False) -> Figure:
    """The deflection map of :func:`deflection_map` as a 2 x 2 figure (PNG at ``path`` too).

    Top: the unloaded tool positions (x, z in M) coloured by the whole robot's position (um) and
    rotation (mrad) deflection.  Bottom: per configuration, sorted by the total, the deflection of
    the whole robot, of the carriage alone and of the hexapod alone.
    """
    fig = _figure(11.0, 8.0)
    axes = fig.subplots(2, 2)
    p = dmap.T_M_T[:, :3, 3]
    for ax, values, unit, name in ((axes[0, 0], dmap.position_um(), "um", "position"),
                                   (axes[0, 1], dmap.rotation_mrad(), "mrad", "rotation")):
        sc = ax.scatter(p[:, 0], p[:, 2], c=values, s=14, cmap="viridis")
        fig.colorbar(sc, ax=ax, label=f"{name} deflection ({unit})")
        ax.set_xlabel("tool x in M (m)")
        ax.set_ylabel("tool z in M (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{name} deflection over the workspace")
    for ax, getter, unit, name in ((axes[1, 0], dmap.position_um, "um", "position"),
                                   (axes[1, 1], dmap.rotation_mrad, "mrad", "rotation")):
        order = np.argsort(getter("total"))
        for share in SHARES:
            values = getter(share)[order]
            ax.plot(np.arange(len(values)), values, lw=1.4 if share == "total" else 1.0, color=_COLORS[share],
                    label=f"{share} (median {np.median(values):.3g} {unit})")
        ax.set_xlabel("configuration (sorted by the whole robot's deflection)")
        ax.set_ylabel(f"{name} deflection ({unit})")
        ax.legend(fontsize=8)
        ax.set_title(f"{name}: whole robot, carriage alone, hexapod alone")
    fig.suptitle(title or f"Deflection under {_wrench_label(dmap.wrench)} ({len(dmap.q)} configurations)")
    return _finish(fig, path, force)
