"""The kinematic geometry of one IWR robot as plain arrays, and its exchange with Pinocchio.

:class:`Geometry` holds everything the kinematics depends on, in SI units:

* ``base``: pose of the robot base frame S in the measurement frame M, ``T_M_S`` (4x4);
* ``placements[k]``: placement of carriage joint frame k in its parent (joint k-1, or S), (4,4,4);
* ``axes[k]``: the joint's local unit axis; ``kinds[k]``: ``"prismatic"`` or ``"revolute"``;
* ``joint_offsets[k]``: model joint value = reading + offset (m or rad);
* ``tip``: pose of the hexapod base frame H in the q4 joint frame (4x4);
* ``A[i]``: universal-joint centre of leg i in H; ``B[i]``: spherical-joint centre in T (6,3);
* ``leg_offsets[i]``: model leg length |A_i B_i| = reading + offset (m);
* ``home``: pose of T in H at the home configuration (orients the universal joints; initial
  guess of the forward kinematics);
* ``targets``: placements of the measured targets in T, ``(K, 4, 4)`` (reflectors, probes; see
  :mod:`iwr_calib.measure.targets`), with ``target_kinds[k]`` ``"point"`` (rotation unused,
  identity) or ``"frame"``; ``K = 0`` (the default) means the instrument sees T itself.

The Pinocchio model built from the URDF is the source of these numbers
(:meth:`Geometry.from_model`); :meth:`Geometry.apply_to` writes a (perturbed) geometry back into
a copy of a model: joint placements, the fixed frames of the offsets, the closure frames B_i.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields

import numpy as np
import pinocchio as pin

from iwr_calib.model.config import CARRIAGE_JOINTS

_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
_JOINT_AXIS = {"PX": "x", "PY": "y", "PZ": "z", "RX": "x", "RY": "y", "RZ": "z"}


def _se3(T: np.ndarray) -> pin.SE3:
    return pin.SE3(np.asarray(T[:3, :3]), np.asarray(T[:3, 3]))


def joint_motion(kind: str, axis: np.ndarray, value: float) -> np.ndarray:
    """4x4 motion of a joint about/along its local ``axis`` by ``value`` (m or rad)."""
    T = np.eye(4)
    if kind == "prismatic":
        T[:3, 3] = axis * value
    else:
        T[:3, :3] = pin.AngleAxis(value, axis).matrix()
    return T


@dataclass(frozen=True, eq=False)
class Geometry:
    """Kinematic geometry of an IWR robot (SI units; frames in the module docstring)."""

    base: np.ndarray
    placements: np.ndarray
    axes: np.ndarray
    kinds: tuple[str, ...]
    joint_offsets: np.ndarray
    tip: np.ndarray
    A: np.ndarray
    B: np.ndarray
    leg_offsets: np.ndarray
    home: np.ndarray
    axis_names: tuple[str, ...] = field(default=("x", "z", "y", "x"))
    targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    target_kinds: tuple[str, ...] = ()
    target_names: tuple[str, ...] = ()

    @property
    def n_targets(self) -> int:
        return len(self.target_kinds)

    def copy(self, **changes) -> "Geometry":
        """A deep copy, with some fields replaced."""
        values = {f.name: getattr(self, f.name) for f in dataclass_fields(self)}
        values = {k: (np.array(v, dtype=float) if isinstance(v, np.ndarray) else v) for k, v in values.items()}
        values.update(changes)
        return type(self)(**values)   # a subclass (model.first_order) keeps its kind

    # ---------------------------------------------------------------- Pinocchio exchange
    @staticmethod
    def from_model(model: pin.Model, home: np.ndarray) -> "Geometry":
        """Read the geometry of a model built from ``robots/iwr.urdf.xacro``.

        ``home`` (pose of T in H at the home configuration, from the config) is not recoverable
        from the model alone and is passed through.
        """
        fid = model.getFrameId
        jid = model.getJointId
        base = model.frames[fid("S")].placement.homogeneous
        placements, axes, kinds, offsets, names = [], [], [], [], []
        prev_off = np.eye(4)
        for k, name in enumerate(CARRIAGE_JOINTS):
            j = jid(name)
            short = model.joints[j].shortname().replace("JointModel", "")
            axis_name = _JOINT_AXIS[short]
            kind = "prismatic" if short.startswith("P") else "revolute"
            parent_T = base if k == 0 else prev_off
            placements.append(np.linalg.solve(parent_T, model.jointPlacements[j].homogeneous))
            off_T = model.frames[fid(f"carriage_{k + 1}")].placement.homogeneous
            axis = _AXES[axis_name]
            offsets.append(float(axis @ off_T[:3, 3]) if kind == "prismatic"
                           else float(axis @ pin.log3(off_T[:3, :3])))
            axes.append(axis)
            kinds.append(kind)
            names.append(axis_name)
            prev_off = off_T
        tip = np.linalg.solve(prev_off, model.frames[fid("hexapod_base")].placement.homogeneous)
        A = np.array([np.linalg.solve(prev_off @ tip, model.jointPlacements[jid(f"leg{i}_u1")].homogeneous)[:3, 3]
                      for i in range(1, 7)])
        leg_offsets = np.array([model.frames[fid(f"leg{i}_end")].placement.translation[2] for i in range(1, 7)])
        ball_T = model.frames[fid("platform")].placement.homogeneous
        B = np.array([np.linalg.solve(ball_T, model.frames[fid(f"platform_b{i}")].placement.homogeneous)[:3, 3]
                      for i in range(1, 7)])
        return Geometry(base=base, placements=np.array(placements), axes=np.array(axes), kinds=tuple(kinds),
                        joint_offsets=np.array(offsets), tip=tip, A=A, B=B, leg_offsets=leg_offsets,
                        home=np.array(home, dtype=float), axis_names=tuple(names))

    def apply_to(self, model: pin.Model) -> pin.Model:
        """A copy of ``model`` (built from the xacro) carrying this geometry.

        Joint placements of the carriage and of the universal joints, the fixed frames of the
        joint offsets, the leg-end frames and the platform frames B_i are rewritten; the
        orientation of each universal-joint frame is kept (it only sets where the passive
        angles are zero).
        """
        m = pin.Model(model)
        fid = m.getFrameId
        jid = m.getJointId
        offs = [joint_motion(self.kinds[k], self.axes[k], self.joint_offsets[k]) for k in range(4)]
        old_offs = [model.frames[fid(f"carriage_{k + 1}")].placement.homogeneous for k in range(4)]
        for fname in ("base", "S"):
            m.frames[fid(fname)].placement = _se3(self.base)
        for k, name in enumerate(CARRIAGE_JOINTS):
            j = jid(name)
            parent = self.base if k == 0 else offs[k - 1]
            m.jointPlacements[j] = _se3(parent @ self.placements[k])
            for fname in (f"{name}_offset", f"carriage_{k + 1}"):
                m.frames[fid(fname)].placement = _se3(offs[k])
        old_tip = np.linalg.solve(old_offs[3], model.frames[fid("hexapod_base")].placement.homogeneous)
        for fname in ("tip", "hexapod_base"):
            m.frames[fid(fname)].placement = _se3(offs[3] @ self.tip)
        for i in range(1, 7):
            j = jid(f"leg{i}_u1")
            T_u = np.linalg.solve(old_offs[3] @ old_tip, model.jointPlacements[j].homogeneous)
            T_u[:3, 3] = self.A[i - 1]
            m.jointPlacements[j] = _se3(offs[3] @ self.tip @ T_u)
            end = np.eye(4)
            end[2, 3] = self.leg_offsets[i - 1]
            for fname in (f"leg{i}_offset", f"leg{i}_end"):
                m.frames[fid(fname)].placement = _se3(end)
        m.jointPlacements[jid("leg1_s1")] = _se3(np.array([[1, 0, 0, 0], [0, 1, 0, 0],
                                                           [0, 0, 1, self.leg_offsets[0]], [0, 0, 0, 1.0]]))
        ball_T = model.frames[fid("platform")].placement.homogeneous.copy()
        ball_T[:3, 3] = -ball_T[:3, :3] @ self.B[0]
        for fname in ("platform_mount", "platform", "tool_joint", "tool"):
            m.frames[fid(fname)].placement = _se3(ball_T)
        for i in range(1, 7):
            Tb = np.eye(4)
            Tb[:3, 3] = self.B[i - 1]
            for fname in (f"platform_b{i}_joint", f"platform_b{i}"):
                m.frames[fid(fname)].placement = _se3(ball_T @ Tb)
        return m
