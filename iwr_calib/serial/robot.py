"""The serial robot model: a chain of a Pinocchio model, its tip frame, targets and error model.

:class:`SerialRobot` wraps any Pinocchio model of a serial chain with a chosen tip frame and its
moving joints: revolute, prismatic (any axis) and continuous (unbounded revolute, ``nq = 2``
in Pinocchio: ``(cos, sin)``).  Joint *readings* are one value per moving joint (rad or m, the
angle for continuous joints); :meth:`SerialRobot.configuration` turns them into Pinocchio
configurations.  Build robots with its constructors (:meth:`SerialRobot.from_model`,
:meth:`~SerialRobot.from_urdf`, :meth:`~SerialRobot.from_example_robot_data`) or
:func:`iwr_calib.serial.load.load_serial` (``--robot``, ``--tip``).

Error model (the structure of the hybrid ``full`` model, :mod:`iwr_calib.calibrate.errormodels`):

* ``base.placement.*`` (6): right twist of the base ``T_M_W`` (world frame W of the model in the
  measurement frame M);
* ``<joint>.placement.*`` (6 per joint): right twist of the joint placement
  ``model.jointPlacements[j]``, i.e. of the frame the joint rotates/slides in;
* ``<joint>.offset`` (1 per joint): model value = reading + offset (rad or m);
* ``tool.placement.*`` (6) for one target, ``target<k>.placement.*`` (6 each) for several: right
  twist of the target placement in the tip frame.

Targets (the targets contract of issue 11): target ``k`` is fixed to the tip frame at the nominal
placement ``P_k`` (identity by default: the tip frame itself is measured); its pose in M is
``T_M_tip P_k exp(tau_k)``.  ``theta`` maps *exactly* to a perturbed ``pin.Model`` copy
(:meth:`SerialRobot.perturbed_model`) with one frame per target::

    jointPlacements[j] = M_j exp(eps_j) exp(delta_j S_j)        (B M_j ... for a root joint)
    target k frame = tip placement P_k exp(tau_k),   B = T_M_W exp(beta)

so the world frame of the perturbed model *is* M.  ``exp(delta S)`` commutes with the joint
motion, so offsets are exact for revolute, continuous and prismatic joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from iwr_calib.calibrate.errormodels import PLACEMENT_AXES
from iwr_calib.calibrate.objectives import adjoint
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.errors import ConfigError, DataError, InputError, UserError
from iwr_calib.measure.csv_columns import MEASUREMENT_COLUMNS_TEXT, is_measurement_column
from iwr_calib.model import se3
from iwr_calib.serial import urdf_check
from iwr_calib.serial.pin_model import motion_subspace, reduce_to_tip, urdf_model
from iwr_calib.serial.sources import ERD_PREFIX

BASE = "base"
TOOL = "tool"
_RESERVED = (BASE, TOOL)


def _se3(T: np.ndarray) -> pin.SE3:
    T = np.asarray(T, dtype=float)
    return pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())


def _jexp6(xi: np.ndarray) -> np.ndarray:
    """Right Jacobian of ``exp6``: ``exp(xi + d) = exp(xi) exp(Jexp6(xi) d)`` to first order."""
    return np.asarray(pin.Jexp6(pin.Motion(np.asarray(xi, dtype=float))))


def target_element(k: int, n_targets: int) -> str:
    """Parameter element of target ``k`` (0-based): ``tool`` for a single target, else ``target<k+1>``."""
    return TOOL if n_targets == 1 else f"target{k + 1}"


@dataclass(eq=False)
class SerialRobot:
    """A serial chain of a Pinocchio model, its tip frame, targets and moving joints.

    ``model`` holds only the moving joints (others are locked); readings ``q`` have one column
    per moving joint in the order of :attr:`joint_names`.  ``target_placements``: nominal
    placements ``(K, 4, 4)`` of the targets in the tip frame (default one target, identity).
    """

    model: pin.Model
    tool_frame: str
    name: str = "serial"
    source_model: pin.Model | None = None
    source_q_index: np.ndarray | None = None     # idx_q in the source model of each of our joints
    target_placements: np.ndarray = None  # type: ignore[assignment]  # (K, 4, 4); __post_init__ sets it (default: one, identity)
    q_locked: np.ndarray | None = None           # source-model configuration of the locked joints
    source: str = ""                             # "example-robot-data:<name>" or a URDF path

    def __post_init__(self):
        m = self.model
        if not m.existFrame(self.tool_frame):
            names = [f.name for f in m.frames]
            raise ConfigError(f"tool frame {self.tool_frame!r} (--tip) is not in model {self.name!r} "
                              f"(frames: {', '.join(names[-8:])}{' ...' if len(names) > 8 else ''})")
        self.tool_id = m.getFrameId(self.tool_frame)
        parent = m.frames[self.tool_id].parentJoint
        chain = [int(j) for j in m.supports[parent]][1:]
        others = sorted(set(range(1, m.njoints)) - set(chain))
        if others:
            raise ConfigError(f"joints {', '.join(m.names[j] for j in others)} of {self.name!r} do not move the "
                              f"tip frame {self.tool_frame!r}; lock them (from_model(..., joints=[...]))")
        if not chain:
            raise ConfigError(f"tip frame {self.tool_frame!r} of {self.name!r} is not moved by any joint")
        self.joint_ids = chain
        self.joint_names = [m.names[j] for j in chain]
        for nm in self.joint_names:
            if nm in _RESERVED or (nm.startswith("target") and nm[6:].isdigit()):
                raise ConfigError(f"joint {nm!r} of {self.name!r} clashes with a parameter element name; "
                                  "rename it in the URDF")
            if is_measurement_column(nm):
                raise ConfigError(f"joint {nm!r} of {self.name!r} has the name of a measurement column "
                                  f"({MEASUREMENT_COLUMNS_TEXT}): its readings could not be told from a target's "
                                  "coordinates, a load or a station in a measurement file; rename it in the URDF")
        self.idx_q = np.array([m.joints[j].idx_q for j in chain])
        self.idx_v = np.array([m.joints[j].idx_v for j in chain])
        self.joint_nq = np.array([m.joints[j].nq for j in chain])
        self.motion = {j: motion_subspace(m, j, self.name) for j in chain}
        self.kinds = ["prismatic" if np.linalg.norm(self.motion[j][3:]) < 0.5 else
                      "continuous" if self.joint_nq[k] == 2 else "revolute" for k, j in enumerate(chain)]
        self.joint_placements = [m.jointPlacements[j].copy() for j in chain]
        self.tool_placement = m.frames[self.tool_id].placement.copy()
        P = np.eye(4)[None] if self.target_placements is None else np.asarray(self.target_placements, float)
        if P.ndim != 3 or P.shape[1:] != (4, 4) or len(P) < 1:
            raise ConfigError(f"target placements of {self.name!r} must be (K, 4, 4), got shape {P.shape}")
        self.target_placements = P
        params = [Parameter(BASE, "placement", a) for a in PLACEMENT_AXES]
        for nm, kind in zip(self.joint_names, self.kinds):
            params += [Parameter(nm, "placement", a) for a in PLACEMENT_AXES]
            params.append(Parameter(nm, "offset", joint_type="prismatic" if kind == "prismatic" else "revolute"))
        for k in range(len(P)):
            params += [Parameter(target_element(k, len(P)), "placement", a) for a in PLACEMENT_AXES]
        self.parameters = tuple(params)
        n = len(chain)
        self.s_base = slice(0, 6)
        self.s_joint = [slice(6 + 7 * k, 12 + 7 * k) for k in range(n)]
        self.i_offset = [12 + 7 * k for k in range(n)]
        self.s_targets = [slice(6 + 7 * n + 6 * k, 12 + 7 * n + 6 * k) for k in range(len(P))]
        self.s_tool = self.s_targets[0]

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_model(cls, model: pin.Model, tool_frame: str | None = None, *, joints=None, q_locked=None,
                   tool_offset: np.ndarray | None = None, target_placements=None, name: str = "serial",
                   source: str = "") -> SerialRobot:
        """Wrap a Pinocchio model.

        ``tool_frame``: the tip frame (default: the model's last frame).  ``joints``: names of the
        moving joints (default: every joint supporting the tip frame); all other joints are locked at
        ``q_locked`` (a source-model configuration, default neutral).  ``tool_offset`` (4x4): an extra
        fixed transform from ``tool_frame`` to the measured point/frame; it becomes a new frame
        ``<tool_frame>_target`` (the tip).  ``target_placements (K, 4, 4)``: nominal placements of the
        measured targets in the tip frame (default one, the identity).
        """
        tip = reduce_to_tip(model, tool_frame, joints=joints, q_locked=q_locked, tool_offset=tool_offset, name=name)
        return cls(model=tip.model, tool_frame=tip.tool_frame, name=name, source_model=model,
                   source_q_index=tip.source_q_index, target_placements=target_placements, q_locked=tip.q_locked,
                   source=source)

    @classmethod
    def from_urdf(cls, path, tool_frame: str | None = None, **kw) -> SerialRobot:
        """Load a URDF (kinematics only, no meshes); keywords as :meth:`from_model`."""
        p = Path(path)
        if not p.is_file():
            raise InputError(f"URDF file {str(p)!r} does not exist" if not p.exists() else
                             f"{p}: is not a URDF file (a directory or a special file)")
        kw.setdefault("name", p.stem)
        kw.setdefault("source", str(p.resolve()))
        mimic = urdf_check.check_urdf(p)
        try:
            robot = cls.from_model(urdf_model(p), tool_frame, **kw)
            coupled = [nm for nm in robot.joint_names if nm in mimic]
            if coupled:
                raise ConfigError(f"joint {coupled[0]!r} is a mimic joint (its value follows another joint's); the "
                                  "calibration needs independent joints: make it fixed, or a plain joint with its own "
                                  "readings")
        except UserError as err:
            msg = str(err)
            raise type(err)(msg if msg.startswith(f"{p}:") else f"{p}: {msg}") from None
        return robot

    @classmethod
    def from_example_robot_data(cls, name: str, tool_frame: str | None = None, **kw) -> SerialRobot:
        """``example_robot_data.load(name)``, e.g. ``"ur5"`` (tip frame default ``tool0`` if present)."""
        import example_robot_data

        try:
            wrapper = example_robot_data.load(name)
        except Exception as exc:
            raise ConfigError(f"example-robot-data has no robot {name!r} ({type(exc).__name__})") from None
        model = wrapper.model
        if tool_frame is None and model.existFrame("tool0"):
            tool_frame = "tool0"
        kw.setdefault("name", name)
        kw.setdefault("source", ERD_PREFIX + name)
        return cls.from_model(model, tool_frame, **kw)

    # ----------------------------------------------------------------- basic properties
    @property
    def n_joints(self) -> int:
        return len(self.joint_ids)

    @property
    def n_targets(self) -> int:
        return len(self.target_placements)

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    @property
    def nq(self) -> int:
        """Pinocchio configuration size (2 per continuous joint); readings have :attr:`n_joints` columns."""
        return self.model.nq

    def zero(self) -> np.ndarray:
        return np.zeros(self.n_parameters)

    def limit_kinds(self) -> list[str]:
        """Per moving joint, what its URDF limits say: ``"range"`` (lower < upper, finite), ``"locked"``
        (lower = upper, not both 0: the joint stays at that value) or ``"none"`` (continuous, not finite,
        or lower = upper = 0, urdfdom's value when the URDF gives none)."""
        lo = np.asarray(self.model.lowerPositionLimit[self.idx_q], dtype=float)
        hi = np.asarray(self.model.upperPositionLimit[self.idx_q], dtype=float)
        out = []
        for k, kind in enumerate(self.kinds):
            finite = bool(np.isfinite(lo[k]) and np.isfinite(hi[k]))
            if kind == "continuous" or not finite or hi[k] < lo[k] or (lo[k] == 0 and hi[k] == 0):
                out.append("none")
            else:
                out.append("locked" if lo[k] == hi[k] else "range")
        return out

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Reading ranges used for sampling: the model limits (a locked joint: its value twice), revolute
        ones clipped to [-pi, pi] when absent or wider than a turn (continuous: [-pi, pi]), prismatic
        ones required finite."""
        lo = np.array(self.model.lowerPositionLimit[self.idx_q], dtype=float)
        hi = np.array(self.model.upperPositionLimit[self.idx_q], dtype=float)
        for k, (kind, limit) in enumerate(zip(self.kinds, self.limit_kinds())):
            if kind != "prismatic" and (limit == "none" or hi[k] - lo[k] > 2 * np.pi):
                lo[k], hi[k] = -np.pi, np.pi
            elif kind == "prismatic" and limit == "none":
                raise ConfigError(f"prismatic joint {self.joint_names[k]!r} of {self.name!r} has no finite limits "
                                  "(lower = upper = 0 is what a <limit> without lower and upper gives)")
        return lo, hi

    def random_configurations(self, n: int, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """``n`` readings ``(n, n_joints)`` uniformly inside the ranges (shrunk by ``margin`` each side)."""
        lo, hi = self.limits()
        a, b = lo + margin, hi - margin
        locked = lo == hi
        a[locked] = b[locked] = lo[locked]        # a locked joint is at its value, whatever the margin
        return rng.uniform(a, b, size=(n, self.n_joints))

    def check_q(self, q) -> np.ndarray:
        """Readings ``(N, n_joints)`` (also accepted: the source model's full configuration)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.ndim != 2:
            raise DataError(f"joint readings must be an (N, {self.n_joints}) array, got shape {q.shape}")
        if q.shape[1] != self.n_joints:
            if self.source_model is not None and q.shape[1] == self.source_model.nq:
                assert self.source_q_index is not None   # set together with source_model
                cols = [q[:, i] if nq == 1 else np.arctan2(q[:, i + 1], q[:, i])
                        for i, nq in zip(self.source_q_index, self.joint_nq)]
                q = np.stack(cols, axis=1)
            else:
                raise DataError(f"joint readings have {q.shape[1]} columns; {self.name!r} has {self.n_joints} "
                                f"moving joints ({', '.join(self.joint_names)})")
        if not np.all(np.isfinite(q)):
            raise DataError("joint readings contain NaN or infinite values")
        return q

    def configuration(self, q) -> np.ndarray:
        """Pinocchio configurations ``(N, nq)`` of readings ``(N, n_joints)`` (continuous: cos, sin)."""
        q = self.check_q(q)
        out = np.empty((len(q), self.nq))
        for k, (i, nq) in enumerate(zip(self.idx_q, self.joint_nq)):
            if nq == 1:
                out[:, i] = q[:, k]
            else:
                out[:, i], out[:, i + 1] = np.cos(q[:, k]), np.sin(q[:, k])
        return out

    # ----------------------------------------------------------------- error model
    def _split(self, theta: np.ndarray) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.n_parameters,):
            raise UserError(f"theta must have {self.n_parameters} values (the parameters of {self.name!r}), "
                            f"got shape {theta.shape}")
        return theta

    def base_pose(self, theta: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """``T_M_W = base @ exp(beta)`` (4x4); ``base`` defaults to the identity."""
        theta = self._split(theta)
        B0 = np.eye(4) if base is None else np.asarray(base, dtype=float)
        return B0 @ se3.exp6(theta[self.s_base])

    def target_frame_names(self) -> list[str]:
        """Names of the target frames in :meth:`perturbed_model` (``<tip>_target<k>``; a URDF exported by
        iwr-calib already has frames of those names: then ``<tip>_target<k>_model``)."""
        out = []
        for k in range(self.n_targets):
            name = f"{self.tool_frame}_target{k + 1}"
            while self.model.existFrame(name):
                name += "_model"
            out.append(name)
        return out

    def perturbed_model(self, theta: np.ndarray, base: np.ndarray | None = None) -> pin.Model:
        """Exact perturbed copy of :attr:`model` with the target frames; its world frame is M."""
        theta = self._split(theta)
        m = self.model.copy()
        B = _se3(self.base_pose(theta, base))
        for k, j in enumerate(self.joint_ids):
            Mj = self.joint_placements[k] * pin.exp6(pin.Motion(theta[self.s_joint[k]])) * \
                pin.exp6(pin.Motion(theta[self.i_offset[k]] * self.motion[j]))
            if m.parents[j] == 0:
                Mj = B * Mj
            m.jointPlacements[j] = Mj
        for i in range(1, len(m.frames)):
            fr = m.frames[i]
            if fr.parentJoint == 0:
                fr.placement = B * fr.placement
                m.frames[i] = fr
        parent = m.frames[self.tool_id].parentJoint
        for k, nm in enumerate(self.target_frame_names()):
            X = self.tool_placement * _se3(self.target_placements[k]) * pin.exp6(pin.Motion(theta[self.s_targets[k]]))
            if parent == 0:
                X = B * X
            m.addFrame(pin.Frame(nm, parent, self.tool_id, X, pin.FrameType.OP_FRAME))
            if self.tip_is_target:              # the tip itself is measured: it is the target frame
                fr = m.frames[self.tool_id]
                fr.placement = X
                m.frames[self.tool_id] = fr
        return m

    @property
    def tip_is_target(self) -> bool:
        """One target at the identity: the tip frame itself is measured (and calibrated)."""
        return self.n_targets == 1 and np.allclose(self.target_placements[0], np.eye(4), rtol=0, atol=0)

    def _target_ids(self, model: pin.Model) -> list[int]:
        return [model.getFrameId(nm) for nm in self.target_frame_names()]

    def target_poses(self, q, theta: np.ndarray | None = None, base: np.ndarray | None = None,
                     model: pin.Model | None = None, tip: bool = False) -> np.ndarray:
        """Target poses ``T_M_target (N, K, 4, 4)`` (``tip=True``: one more, the tip frame, last)."""
        qc = self.configuration(q)
        if model is None:
            model = self.perturbed_model(self.zero() if theta is None else theta, base)
        return self.frame_poses(qc, model, self._target_ids(model) + ([self.tool_id] if tip else []))

    @staticmethod
    def frame_poses(qc: np.ndarray, model: pin.Model, frame_ids: list[int]) -> np.ndarray:
        """Poses ``(N, K, 4, 4)`` in M of the frames ``frame_ids`` of ``model`` at Pinocchio
        configurations ``qc (N, nq)`` (:meth:`configuration` of the readings)."""
        data = model.createData()
        out = np.empty((len(qc), len(frame_ids), 4, 4))
        for i in range(len(qc)):
            pin.forwardKinematics(model, data, qc[i])
            for k, f in enumerate(frame_ids):
                out[i, k] = pin.updateFramePlacement(model, data, f).homogeneous
        return out

    def tool_poses(self, q, theta: np.ndarray | None = None, base: np.ndarray | None = None,
                   model: pin.Model | None = None) -> np.ndarray:
        """Poses ``T_M_target1 (N, 4, 4)`` of the first target (the tool frame when it is the identity)."""
        return self.target_poses(q, theta, base, model)[:, 0]

    def target_jacobian(self, q, theta: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Target poses ``(N, K, 4, 4)`` and local target twists per unit parameter ``(N, K, 6, n)``.

        ``T_k(theta + d) = T_k(theta) exp(G_k d)`` to first order, exactly at any ``theta``.
        """
        qc = self.configuration(q)
        theta = self._split(theta)
        m = self.perturbed_model(theta, base)
        data = m.createData()
        N, n, K = len(qc), self.n_parameters, self.n_targets
        B = self.base_pose(theta, base)
        # frames in which the placement twists act (fixed per theta): for joint k,
        # A_k = oMi[parent] @ M_k exp(eps_k)  (the root joint also carries B)
        pre = []
        for k, j in enumerate(self.joint_ids):
            P = (self.joint_placements[k] * pin.exp6(pin.Motion(theta[self.s_joint[k]]))).homogeneous
            pre.append(B @ P if m.parents[j] == 0 else P)
        Jr_joint = np.stack([_jexp6(theta[s]) for s in self.s_joint])           # (k, 6, 6)
        Jr_base = _jexp6(theta[self.s_base])
        parents = [m.parents[j] for j in self.joint_ids]
        tids = self._target_ids(m)
        T = np.empty((N, K, 4, 4))
        Pp = np.empty((N, self.n_joints, 4, 4))       # oMi of each joint's parent (identity for root joints)
        Jloc = np.empty((N, K, 6, m.nv))
        for i in range(N):
            pin.computeJointJacobians(m, data, qc[i])          # forward kinematics + joint Jacobians
            for t, f in enumerate(tids):
                pin.updateFramePlacement(m, data, f)
                Jloc[i, t] = pin.getFrameJacobian(m, data, f, pin.LOCAL)
                T[i, t] = data.oMf[f].homogeneous
            for k, par in enumerate(parents):
                Pp[i, k] = data.oMi[par].homogeneous
        Tinv = se3.inv(T.reshape(-1, 4, 4)).reshape(N, K, 4, 4)
        G = np.zeros((N, K, 6, n))
        G[..., self.s_base] = adjoint(Tinv @ B) @ Jr_base
        Gj = adjoint(Tinv[:, :, None] @ Pp[:, None] @ np.stack(pre)) @ Jr_joint    # (N, K, k, 6, 6)
        for k in range(self.n_joints):
            G[..., self.s_joint[k]] = Gj[:, :, k]
            G[..., self.i_offset[k]] = Jloc[..., self.idx_v[k]]
        for t in range(K):
            G[:, t, :, self.s_targets[t]] = _jexp6(theta[self.s_targets[t]])
        return T, G

    def tool_jacobian(self, q, theta: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`target_jacobian` of the first target: ``(N, 4, 4)`` and ``(N, 6, n)``."""
        T, G = self.target_jacobian(q, theta, base)
        return T[:, 0], G[:, 0]
