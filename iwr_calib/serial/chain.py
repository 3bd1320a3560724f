"""Serial robots from a URDF: the same calibration machinery on a plain chain.

:class:`SerialRobot` wraps any Pinocchio model of a serial chain (a URDF file, or
``example_robot_data.load(name)``) with a chosen tool frame and its actuated 1-DOF joints
(revolute or prismatic, any axis).  Joints of the model that are not actuated (a gripper, a
mobile base, ...) are locked at a reference configuration (``pin.buildReducedModel``).

Error model (the structure of the hybrid ``full`` model, :mod:`iwr_calib.calibrate.errormodels`):

* ``base.placement.*`` (6): right twist of the base ``T_M_W`` (world frame W of the model in the
  measurement frame M);
* ``<joint>.placement.*`` (6 per joint): right twist of the joint placement
  ``model.jointPlacements[j]``, i.e. of the frame the joint rotates/slides in;
* ``<joint>.offset`` (1 per joint): model value = reading + offset (rad or m);
* ``tool.placement.*`` (6): right twist of the tool frame placement in its parent joint.

``theta`` maps *exactly* (no first-order expansion) to a perturbed ``pin.Model`` copy
(:meth:`SerialRobot.perturbed_model`)::

    jointPlacements[j] = M_j exp(eps_j) exp(delta_j S_j)        (B M_j ... for a root joint)
    frames[tool].placement = F exp(tau),   B = T_M_W exp(beta)

so the world frame of the perturbed model *is* the measurement frame M and predictions are
``pin.framesForwardKinematics``.  (``exp(delta S)`` commutes with the joint motion, so the
offset is exact for revolute and prismatic joints.)  The model is deliberately redundant
(6 + 7 n + 6 parameters); :func:`iwr_calib.calibrate.identifiability.analyse` finds what the data
determine (4 R + 2 P + 6 for full poses, Mooring et al.), and only those are fitted.

Residuals follow :mod:`iwr_calib.calibrate.objectives` (forward objective): per pose
``[x, y, z, rx, ry, rz]`` = (predicted position - measured position in M) / sigma_p and
``log3(R_meas^T R_pred)`` / sigma_r, or ``[x, y, z]`` for position-only data.  The Jacobian is
analytic: a right twist ``xi`` at a frame ``A`` of the chain moves the tool by the local twist
``Ad(T_M_tool^-1 A) xi``; joint offsets are the columns of Pinocchio's LOCAL frame Jacobian;
nonzero parameter values enter through the right Jacobian of ``exp6`` (``pin.Jexp6``), the
rotation residual through ``pin.Jlog3``.

Pipeline (:func:`calibrate_serial`): closed-form base registration (:func:`registration.kabsch`
of the nominal tool positions onto the measured ones), identifiability at the registered
nominal, trust-region least squares (``trf``, ``x_scale="jac"``) on the identifiable
parameters, outlier rejection (robust refit, explicit test), linearised standard deviations.
:func:`simulate_serial` and :func:`validate_serial` give simulated experiments and the
before/after table on held-out poses.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from iwr_calib.model import se3
from iwr_calib.calibrate.errormodels import PLACEMENT_AXES
from iwr_calib.errors import ConfigError, DataError, InputError, UserError
from iwr_calib.calibrate.identifiability import Identifiability, analyse
from iwr_calib.calibrate.identify import _robust_scale
from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise, adjoint
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.calibrate.registration import kabsch
from iwr_calib.measure.simulate import add_noise

BASE = "base"
TOOL = "tool"
_RESERVED = (BASE, TOOL)
ROUNDOFF = 1e-10
STATS_KEYS = ("pos_rms_m", "pos_max_m", "rot_rms_rad", "rot_max_rad")


def _se3(T: np.ndarray) -> pin.SE3:
    T = np.asarray(T, dtype=float)
    return pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())


def _jexp6(xi: np.ndarray) -> np.ndarray:
    """Right Jacobian of ``exp6``: ``exp(xi + d) = exp(xi) exp(Jexp6(xi) d)`` to first order."""
    return np.asarray(pin.Jexp6(pin.Motion(np.asarray(xi, dtype=float))))


# ---------------------------------------------------------------------------------------------
# the robot
# ---------------------------------------------------------------------------------------------
@dataclass(eq=False)
class SerialRobot:
    """A serial chain of a Pinocchio model, its tool frame and actuated joints.

    Build it with :meth:`from_model`, :meth:`from_urdf` or :meth:`from_example_robot_data`.
    ``model`` holds only the actuated joints (others are locked); ``q`` arrays have one column
    per actuated joint in the order of :attr:`joint_names` (= ``model`` configuration order).
    """

    model: pin.Model
    tool_frame: str
    name: str = "serial"
    source_model: pin.Model | None = None
    source_q_index: np.ndarray | None = None     # columns of the source model's q that are ours

    def __post_init__(self):
        m = self.model
        if not m.existFrame(self.tool_frame):
            names = [f.name for f in m.frames]
            raise ConfigError(f"tool frame {self.tool_frame!r} is not in model {self.name!r} "
                              f"(frames: {', '.join(names[-8:])}{' ...' if len(names) > 8 else ''})")
        self.tool_id = m.getFrameId(self.tool_frame)
        parent = m.frames[self.tool_id].parentJoint
        chain = [int(j) for j in m.supports[parent]][1:]
        others = sorted(set(range(1, m.njoints)) - set(chain))
        if others:
            raise ConfigError(f"joints {', '.join(m.names[j] for j in others)} of {self.name!r} do not move the "
                              f"tool frame {self.tool_frame!r}; lock them (from_model(..., joints=[...]))")
        if not chain:
            raise ConfigError(f"tool frame {self.tool_frame!r} of {self.name!r} is not moved by any joint")
        self.joint_ids = chain
        self.joint_names = [m.names[j] for j in chain]
        for j, nm in zip(chain, self.joint_names):
            if nm in _RESERVED:
                raise ConfigError(f"joint {nm!r} of {self.name!r} clashes with the parameter element {nm!r}; "
                                  "rename it in the URDF")
        self.motion = {j: self._motion_subspace(j) for j in chain}
        self.kinds = ["revolute" if np.linalg.norm(self.motion[j][3:]) > 0.5 else "prismatic" for j in chain]
        self.joint_placements = [m.jointPlacements[j].copy() for j in chain]
        self.tool_placement = m.frames[self.tool_id].placement.copy()
        self.idx_q = np.array([m.joints[j].idx_q for j in chain])
        self.idx_v = np.array([m.joints[j].idx_v for j in chain])
        params = [Parameter(BASE, "placement", a) for a in PLACEMENT_AXES]
        for nm in self.joint_names:
            params += [Parameter(nm, "placement", a) for a in PLACEMENT_AXES]
            params.append(Parameter(nm, "offset"))
        params += [Parameter(TOOL, "placement", a) for a in PLACEMENT_AXES]
        self.parameters = tuple(params)
        self.s_base = slice(0, 6)
        self.s_joint = [slice(6 + 7 * k, 12 + 7 * k) for k in range(len(chain))]
        self.i_offset = [12 + 7 * k for k in range(len(chain))]
        self.s_tool = slice(6 + 7 * len(chain), 12 + 7 * len(chain))

    def _motion_subspace(self, j: int) -> np.ndarray:
        """Unit twist ``S`` of 1-DOF joint ``j`` (its transform is ``exp(q S)``); else ConfigError."""
        m = self.model
        jm = m.joints[j]
        nm = m.names[j]
        if jm.nq != 1 or jm.nv != 1:
            raise ConfigError(f"joint {nm!r} of {self.name!r} is a {jm.shortname()} (nq={jm.nq}, nv={jm.nv}); only "
                              "1-DOF revolute and prismatic joints are supported (continuous joints: give them "
                              "limits in the URDF so they become revolute)")
        data = m.createData()
        S = None
        for a in (0.7, -0.3):
            q = pin.neutral(m)
            q[jm.idx_q] = a
            pin.forwardKinematics(m, data, q)
            X = (data.oMi[m.parents[j]] * m.jointPlacements[j]).inverse() * data.oMi[j]
            xi = pin.log6(X).vector / a
            if S is None:
                S = xi
            elif not np.allclose(xi, S, atol=1e-9):
                S = None
                break
        ok = S is not None and (
            (np.linalg.norm(S[3:]) < 1e-9 and abs(np.linalg.norm(S[:3]) - 1) < 1e-9)
            or (np.linalg.norm(S[:3]) < 1e-9 and abs(np.linalg.norm(S[3:]) - 1) < 1e-9))
        if not ok:
            raise ConfigError(f"joint {nm!r} of {self.name!r} ({jm.shortname()}) is neither a revolute nor a "
                              "prismatic joint about a fixed axis through its frame")
        S = np.where(np.abs(S) < 1e-12, 0.0, S)
        return S

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_model(cls, model: pin.Model, tool_frame: str | None = None, *, joints=None, q_locked=None,
                   tool_offset: np.ndarray | None = None, name: str = "serial") -> "SerialRobot":
        """Wrap a Pinocchio model.

        ``tool_frame``: frame name (default: the model's last frame).  ``joints``: names of the
        actuated joints (default: every joint supporting the tool frame); all other joints are
        locked at ``q_locked`` (a source-model configuration, default neutral).  ``tool_offset``
        (4x4): an extra fixed transform from ``tool_frame`` to the measured point/frame (e.g. a
        tracker reflector mounted off the flange); it becomes a new frame ``<tool_frame>_target``.
        """
        if tool_frame is None:
            tool_frame = model.frames[len(model.frames) - 1].name
        if not model.existFrame(tool_frame):
            names = [f.name for f in model.frames]
            raise ConfigError(f"tool frame {tool_frame!r} is not in model {name!r} "
                              f"(frames: {', '.join(names[-8:])}{' ...' if len(names) > 8 else ''})")
        src = model
        parent = model.frames[model.getFrameId(tool_frame)].parentJoint
        chain = [int(j) for j in model.supports[parent]][1:]
        if joints is None:
            keep = chain
        else:
            keep = []
            for nm in joints:
                if not model.existJointName(nm):
                    raise ConfigError(f"joint {nm!r} is not in model {name!r}")
                jid = int(model.getJointId(nm))
                if jid not in chain:
                    raise ConfigError(f"joint {nm!r} of {name!r} does not move the tool frame {tool_frame!r}")
                keep.append(jid)
        lock = [j for j in range(1, model.njoints) if j not in keep]
        if lock:
            q_ref = pin.neutral(model) if q_locked is None else np.asarray(q_locked, dtype=float)
            if q_ref.shape != (model.nq,):
                raise ConfigError(f"q_locked must have {model.nq} values (the configuration of model {name!r})")
            model = pin.buildReducedModel(model, lock, q_ref)
        else:
            model = model.copy()
        if tool_offset is not None:
            fr = model.frames[model.getFrameId(tool_frame)]
            new = pin.Frame(f"{tool_frame}_target", fr.parentJoint, fr.placement * _se3(tool_offset),
                            pin.FrameType.OP_FRAME)
            model.addFrame(new)
            tool_frame = new.name
        idx = np.array([src.joints[src.getJointId(model.names[j])].idx_q for j in range(1, model.njoints)])
        return cls(model=model, tool_frame=tool_frame, name=name, source_model=src, source_q_index=idx)

    @classmethod
    def from_urdf(cls, path, tool_frame: str | None = None, **kw) -> "SerialRobot":
        """Load a URDF (kinematics only, no meshes); keywords as :meth:`from_model`."""
        p = Path(path)
        if not p.is_file():
            raise InputError(f"URDF file {str(p)!r} does not exist")
        try:
            model = pin.buildModelFromUrdf(str(p))
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError with long messages
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(f"{p}: cannot read the URDF ({first})")
        kw.setdefault("name", p.stem)
        return cls.from_model(model, tool_frame, **kw)

    @classmethod
    def from_example_robot_data(cls, name: str, tool_frame: str | None = None, **kw) -> "SerialRobot":
        """``example_robot_data.load(name)``, e.g. ``"ur5"`` (tool frame default ``tool0`` if present)."""
        import example_robot_data

        try:
            wrapper = example_robot_data.load(name)
        except Exception as exc:
            raise ConfigError(f"example-robot-data has no robot {name!r} ({type(exc).__name__})")
        model = wrapper.model
        if tool_frame is None and model.existFrame("tool0"):
            tool_frame = "tool0"
        kw.setdefault("name", name)
        return cls.from_model(model, tool_frame, **kw)

    # ----------------------------------------------------------------- basic properties
    @property
    def n_joints(self) -> int:
        return len(self.joint_ids)

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    @property
    def nq(self) -> int:
        return self.model.nq

    def zero(self) -> np.ndarray:
        return np.zeros(self.n_parameters)

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint ranges used for sampling: the model limits, revolute ones clipped to [-pi, pi] when
        absent or wider than a turn, prismatic ones required finite."""
        lo = np.array(self.model.lowerPositionLimit[self.idx_q], dtype=float)
        hi = np.array(self.model.upperPositionLimit[self.idx_q], dtype=float)
        for k, kind in enumerate(self.kinds):
            if kind == "revolute" and (not np.isfinite(lo[k]) or not np.isfinite(hi[k]) or hi[k] - lo[k] > 2 * np.pi
                                       or hi[k] <= lo[k]):
                lo[k], hi[k] = -np.pi, np.pi
            elif kind == "prismatic" and (not np.isfinite(lo[k]) or not np.isfinite(hi[k]) or hi[k] <= lo[k]):
                raise ConfigError(f"prismatic joint {self.joint_names[k]!r} of {self.name!r} has no finite limits")
        return lo, hi

    def random_configurations(self, n: int, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """``n`` configurations uniformly inside the joint ranges (shrunk by ``margin`` each side)."""
        lo, hi = self.limits()
        return rng.uniform(lo + margin, hi - margin, size=(n, self.nq))

    def check_q(self, q) -> np.ndarray:
        """Joint readings ``(N, nq)`` (our joints, or the source model's full configuration)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.ndim != 2:
            raise DataError(f"joint readings must be an (N, {self.nq}) array, got shape {q.shape}")
        if q.shape[1] != self.nq:
            if self.source_model is not None and q.shape[1] == self.source_model.nq:
                q = q[:, self.source_q_index]
            else:
                raise DataError(f"joint readings have {q.shape[1]} columns; {self.name!r} has {self.nq} actuated "
                                f"joints ({', '.join(self.joint_names)})")
        if not np.all(np.isfinite(q)):
            raise DataError("joint readings contain NaN or infinite values")
        return q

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

    def perturbed_model(self, theta: np.ndarray, base: np.ndarray | None = None) -> pin.Model:
        """Exact perturbed copy of :attr:`model`; its world frame is M (``T_M_W = base exp(beta)``)."""
        theta = self._split(theta)
        m = self.model.copy()
        B = _se3(self.base_pose(theta, base))
        for k, j in enumerate(self.joint_ids):
            Mj = self.joint_placements[k] * pin.exp6(pin.Motion(theta[self.s_joint[k]])) * \
                pin.exp6(pin.Motion(theta[self.i_offset[k]] * self.motion[j]))
            if m.parents[j] == 0:
                Mj = B * Mj
            m.jointPlacements[j] = Mj
        for i in range(len(m.frames)):
            fr = m.frames[i]
            changed = False
            if i == self.tool_id:
                fr.placement = self.tool_placement * pin.exp6(pin.Motion(theta[self.s_tool]))
                changed = True
            if fr.parentJoint == 0 and i != 0:
                fr.placement = B * fr.placement
                changed = True
            if changed:
                m.frames[i] = fr
        return m

    def tool_poses(self, q, theta: np.ndarray | None = None, base: np.ndarray | None = None,
                   model: pin.Model | None = None) -> np.ndarray:
        """Tool poses ``T_M_tool (N, 4, 4)`` at readings ``q`` (``pin.framesForwardKinematics``)."""
        q = self.check_q(q)
        if model is None:
            model = self.perturbed_model(self.zero() if theta is None else theta, base)
        data = model.createData()
        out = np.empty((len(q), 4, 4))
        for k in range(len(q)):
            pin.framesForwardKinematics(model, data, q[k])
            out[k] = data.oMf[self.tool_id].homogeneous
        return out

    def tool_jacobian(self, q, theta: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Tool poses ``(N, 4, 4)`` and local tool twists per unit parameter ``(N, 6, n)``.

        ``T(theta + d) = T(theta) exp(G d)`` to first order, exactly at any ``theta``.
        """
        q = self.check_q(q)
        theta = self._split(theta)
        m = self.perturbed_model(theta, base)
        data = m.createData()
        N, n = len(q), self.n_parameters
        B = self.base_pose(theta, base)
        # frames of the chain in which the placement twists act (fixed per theta): for joint k,
        # A_k = oMi[parent] @ M_k exp(eps_k)  (the root joint also carries B)
        pre = []
        for k, j in enumerate(self.joint_ids):
            P = (self.joint_placements[k] * pin.exp6(pin.Motion(theta[self.s_joint[k]]))).homogeneous
            pre.append(B @ P if m.parents[j] == 0 else P)
        Jr_joint = np.stack([_jexp6(theta[s]) for s in self.s_joint])           # (k, 6, 6)
        Jr_base = _jexp6(theta[self.s_base])
        Jr_tool = _jexp6(theta[self.s_tool])
        parents = [m.parents[j] for j in self.joint_ids]
        T = np.empty((N, 4, 4))
        Pp = np.empty((N, self.n_joints, 4, 4))       # oMi of each joint's parent (identity for root joints)
        Jloc = np.empty((N, 6, m.nv))
        for i in range(N):
            pin.computeJointJacobians(m, data, q[i])          # forward kinematics + joint Jacobians
            pin.updateFramePlacement(m, data, self.tool_id)
            Jloc[i] = pin.getFrameJacobian(m, data, self.tool_id, pin.LOCAL)
            T[i] = data.oMf[self.tool_id].homogeneous
            for k, par in enumerate(parents):
                Pp[i, k] = data.oMi[par].homogeneous
        Tinv = se3.inv(T)
        G = np.zeros((N, 6, n))
        G[:, :, self.s_base] = adjoint(Tinv @ B) @ Jr_base
        Gj = adjoint(Tinv[:, None] @ Pp @ np.stack(pre)) @ Jr_joint               # (N, k, 6, 6)
        for k in range(self.n_joints):
            G[:, :, self.s_joint[k]] = Gj[:, k]
            G[:, :, self.i_offset[k]] = Jloc[:, :, self.idx_v[k]]
        G[:, :, self.s_tool] = Jr_tool
        return T, G


# ---------------------------------------------------------------------------------------------
# objective
# ---------------------------------------------------------------------------------------------
@dataclass(eq=False)
class SerialObjective:
    """Weighted forward residuals of measured tool poses (or positions) for parameter vectors."""

    robot: SerialRobot
    q: np.ndarray
    T_meas: np.ndarray | None = None
    p_meas: np.ndarray | None = None
    noise: Noise = LASER_TRACKER
    base: np.ndarray | None = None

    def __post_init__(self):
        self.q = self.robot.check_q(self.q)
        N = len(self.q)
        if (self.T_meas is None) == (self.p_meas is None):
            raise UserError("give measured tool poses T_meas (N, 4, 4) or positions p_meas (N, 3), not both")
        if self.T_meas is not None:
            self.T_meas = np.asarray(self.T_meas, dtype=float)
            if self.T_meas.shape != (N, 4, 4):
                raise DataError(f"T_meas must be ({N}, 4, 4) for {N} joint readings, got {self.T_meas.shape}")
            self.p_meas = self.T_meas[:, :3, 3].copy()
        else:
            self.p_meas = np.asarray(self.p_meas, dtype=float)
            if self.p_meas.shape != (N, 3):
                raise DataError(f"p_meas must be ({N}, 3) for {N} joint readings, got {self.p_meas.shape}")
        for arr, what in ((self.T_meas, "poses"), (self.p_meas, "positions")):
            if arr is not None and not np.all(np.isfinite(arr)):
                raise DataError(f"measured {what} contain NaN or infinite values")

    @property
    def position_only(self) -> bool:
        return self.T_meas is None

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def per_pose(self) -> int:
        return 3 if self.position_only else 6

    @property
    def m(self) -> int:
        return self.per_pose * self.n

    def subset(self, idx) -> "SerialObjective":
        idx = np.asarray(idx)
        return SerialObjective(self.robot, self.q[idx], None if self.T_meas is None else self.T_meas[idx],
                               None if self.T_meas is not None else self.p_meas[idx], self.noise, self.base)

    def _residuals_of(self, T: np.ndarray) -> np.ndarray:
        e_p = (T[:, :3, 3] - self.p_meas) / self.noise.position
        if self.position_only:
            return e_p.ravel()
        e_r = se3.log3(np.einsum("nji,njk->nik", self.T_meas[:, :3, :3], T[:, :3, :3])) / self.noise.rotation
        return np.concatenate([e_p, e_r], axis=1).ravel()

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Weighted residuals ``(m,)`` (layout per pose: x y z [rx ry rz])."""
        return self._residuals_of(self.robot.tool_poses(self.q, theta, self.base))

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """d(weighted residuals)/d(theta), ``(m, n)``, analytic."""
        T, G = self.robot.tool_jacobian(self.q, theta, self.base)
        Jp = np.einsum("nij,njk->nik", T[:, :3, :3], G[:, :3]) / self.noise.position
        if self.position_only:
            return Jp.reshape(self.m, -1)
        Rerr = np.einsum("nji,njk->nik", self.T_meas[:, :3, :3], T[:, :3, :3])
        Jl = np.stack([np.asarray(pin.Jlog3(R)) for R in Rerr])
        Jr = np.einsum("nij,njk->nik", Jl, G[:, 3:]) / self.noise.rotation
        return np.concatenate([Jp, Jr], axis=1).reshape(self.m, -1)

    def physical(self, r: np.ndarray) -> np.ndarray:
        """Per-pose residuals in m / rad, ``(N, per_pose)``."""
        rr = r.reshape(self.n, self.per_pose).copy()
        rr[:, :3] *= self.noise.position
        if not self.position_only:
            rr[:, 3:] *= self.noise.rotation
        return rr


# ---------------------------------------------------------------------------------------------
# identifiability
# ---------------------------------------------------------------------------------------------
def analyse_serial(J: np.ndarray, parameters: tuple[Parameter, ...], rtol: float = 1e-8) -> Identifiability:
    """:func:`identifiability.analyse` with a naming-independent preference order.

    ``analyse`` prefers dropping parameters by IWR element names (``q1``.. offsets, ``tip``, ...);
    joint names of a URDF could accidentally match those (a joint called ``q1`` would change
    which parameters are held, one called ``qa`` would crash).  The analysis is run on proxy
    names so that every serial joint/tool parameter has the same preference (model order: base
    first, then joints root to tip, then tool); the result carries the real parameters.

    Columns at round-off level (norm below ``ROUNDOFF`` times the largest column norm) are set
    to exact zeros first: ``analyse`` scales every nonzero column to unit norm, which would turn
    a column of round-off noise (e.g. the last joint's offset when the measured point lies on
    that joint's axis, position-only data) into a spurious identifiable direction.
    """
    J = np.array(J, dtype=float)
    norms = np.linalg.norm(J, axis=0)
    J[:, norms <= ROUNDOFF * max(norms.max(initial=0.0), 1e-300)] = 0.0
    proxies = tuple(p if p.element == BASE else dataclasses.replace(p, element=f"serial:{k}")
                    for k, p in enumerate(parameters))
    ident = analyse(J, proxies, rtol=rtol)
    return dataclasses.replace(ident, parameters=tuple(parameters))


def base_parameter_values(ident: Identifiability, theta: np.ndarray) -> np.ndarray:
    """Values of the identifiable combinations ``theta[I] - N[I] theta[D]`` (first order).

    Two parameter vectors that predict the same measurements (to first order) give the same
    values; for a fit (``theta[D] = 0``) they are ``theta[I]``.
    """
    theta = np.asarray(theta, dtype=float)
    N = ident.null_space
    out = theta[ident.identifiable].copy()
    if ident.dropped:
        out -= N[ident.identifiable] @ theta[ident.dropped]
    return out


# ---------------------------------------------------------------------------------------------
# calibration
# ---------------------------------------------------------------------------------------------
@dataclass(eq=False)
class SerialCalibration:
    """Result of :func:`calibrate_serial`."""

    robot: SerialRobot
    parameters: tuple
    theta: np.ndarray
    std: np.ndarray                     # nan for parameters held at nominal
    identifiability: Identifiability
    base_registered: np.ndarray         # T_M_W from the closed-form registration (the nominal base)
    noise: Noise
    position_only: bool
    fit: dict
    outliers: list = field(default_factory=list)

    @property
    def model(self) -> pin.Model:
        """The calibrated ``pin.Model`` (world frame = measurement frame M)."""
        return self.robot.perturbed_model(self.theta, self.base_registered)

    @property
    def nominal_model(self) -> pin.Model:
        """The nominal model with its base registered to the data (the "before" model)."""
        return self.robot.perturbed_model(self.robot.zero(), self.base_registered)

    @property
    def base(self) -> np.ndarray:
        """Calibrated ``T_M_W`` (4x4).  Base errors are not separable from the first joint's
        placement (both are held/fitted together); read the two as one transform."""
        return self.robot.base_pose(self.theta, self.base_registered)

    def predict(self, q) -> np.ndarray:
        """Calibrated tool poses ``T_M_tool (N, 4, 4)``."""
        return self.robot.tool_poses(q, model=self.model)

    def table(self, all_parameters: bool = False) -> list[dict]:
        """Identified parameters (value, std, unit) in SI; ``all_parameters`` adds the held ones."""
        rows = []
        ident = set(self.identifiability.identifiable)
        for i, p in enumerate(self.parameters):
            if i in ident or all_parameters:
                rows.append({"name": p.name, "value": float(self.theta[i]), "std": float(self.std[i]),
                             "unit": _unit(self.robot, p), "identified": i in ident})
        return rows

    def to_dict(self) -> dict:
        return {"robot": self.robot.name, "tool_frame": self.robot.tool_frame, "joints": self.robot.joint_names,
                "position_only": self.position_only, "noise": self.noise.to_dict(),
                "base_registered": self.base_registered.tolist(), "base": self.base.tolist(),
                "parameters": self.table(all_parameters=True), "identifiability": self.identifiability.to_dict(),
                "fit": self.fit, "outliers": self.outliers}


def _unit(robot: SerialRobot, p: Parameter) -> str:
    if p.kind == "offset" and p.element in robot.joint_names:
        return "rad" if robot.kinds[robot.joint_names.index(p.element)] == "revolute" else "m"
    return p.unit


def register_serial_base(robot: SerialRobot, q, p_meas: np.ndarray) -> np.ndarray:
    """Closed-form ``T_M_W``: Kabsch of the nominal tool positions onto the measured ones."""
    p_nom = robot.tool_poses(q)[:, :3, 3]
    return kabsch(p_nom, np.asarray(p_meas, dtype=float))


def _lm(obj: SerialObjective, theta0: np.ndarray, idx: np.ndarray, loss="linear", f_scale=1.0, max_nfev=100,
        counter=None):
    def full(x):
        th = theta0.copy()
        th[idx] = x
        return th

    def fun(x):
        if counter is not None:
            counter[0] += 1
        return obj.residuals(full(x))

    def jac(x):
        return obj.jacobian(full(x))[:, idx]

    res = least_squares(fun, theta0[idx], jac=jac, method="trf", x_scale="jac", loss=loss, f_scale=f_scale,
                        ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=max_nfev)
    return full(res.x), res


def calibrate_serial(robot: SerialRobot, q, T_meas: np.ndarray | None = None, p_meas: np.ndarray | None = None, *,
                     noise: Noise = LASER_TRACKER, base: np.ndarray | None = None, register: bool = True,
                     reject_outliers: bool = True, outlier_threshold: float = 6.0, rtol: float = 1e-8,
                     max_nfev: int = 100) -> SerialCalibration:
    """Calibrate ``robot`` from readings ``q (N, nq)`` and measured tool poses ``T_meas (N, 4, 4)``
    (in M) or positions ``p_meas (N, 3)``.

    ``base``: a known ``T_M_W`` to start from; by default (``register=True``) it is estimated in
    closed form from the data.  Outliers: a pose is rejected when its largest weighted residual
    exceeds ``outlier_threshold`` times the robust residual scale (never below the stated noise).
    """
    t0 = time.perf_counter()
    q = robot.check_q(q)
    obj = SerialObjective(robot, q, T_meas, p_meas, noise, None)
    if base is not None:
        B0 = np.asarray(base, dtype=float)
    else:
        B0 = register_serial_base(robot, q, obj.p_meas) if register else np.eye(4)
    obj.base = B0
    theta = robot.zero()
    ident = analyse_serial(obj.jacobian(theta), robot.parameters, rtol=rtol)
    idx = np.asarray(ident.identifiable, dtype=int)
    if obj.m <= len(idx):
        need = len(idx) // obj.per_pose + 1
        raise DataError(f"{obj.n} poses give {obj.m} residuals for {len(idx)} identifiable parameters of "
                        f"{robot.name!r} ({obj.per_pose} per pose): need at least {need} poses, preferably "
                        f"{3 * need} spread over the joint ranges")
    nfev = [0]
    theta, _ = _lm(obj, theta, idx, max_nfev=max_nfev, counter=nfev)
    r = obj.residuals(theta)
    keep = np.ones(obj.n, dtype=bool)
    outliers: list = []
    if reject_outliers and obj.n > 3:
        for _ in range(3):
            s = max(_robust_scale(r[np.repeat(keep, obj.per_pose)]), 1.0)
            theta_r, _ = _lm(obj.subset(np.nonzero(keep)[0]), theta, idx, loss="soft_l1", f_scale=3 * s,
                             max_nfev=max_nfev, counter=nfev)
            r_all = obj.residuals(theta_r)
            s = max(_robust_scale(r_all[np.repeat(keep, obj.per_pose)]), 1.0)
            z = np.max(np.abs(r_all.reshape(obj.n, obj.per_pose)), axis=1) / s
            new_keep = z <= outlier_threshold
            if np.array_equal(new_keep, keep):
                break
            keep = new_keep
            if keep.sum() * obj.per_pose <= len(idx):
                raise DataError(f"{int((~keep).sum())} of {obj.n} poses look like outliers; too few are left to "
                                "calibrate (check the data)")
            theta, _ = _lm(obj.subset(np.nonzero(keep)[0]), theta, idx, max_nfev=max_nfev, counter=nfev)
            r = obj.residuals(theta)
        if not keep.all():
            phys = obj.physical(r)
            s = max(_robust_scale(r[np.repeat(keep, obj.per_pose)]), 1.0)
            zz = np.max(np.abs(r.reshape(obj.n, obj.per_pose)), axis=1) / s
            for j in np.nonzero(~keep)[0]:
                outliers.append({"index": int(j), "score": float(zz[j]), "residuals": [float(x) for x in phys[j]],
                                 "units": "m (x,y,z), rad (rx,ry,rz)"})
    used = obj.subset(np.nonzero(keep)[0])
    r_used = used.residuals(theta)
    J = used.jacobian(theta)[:, idx]
    dof = max(used.m - len(idx), 1)
    chi2 = float(r_used @ r_used)
    s2 = chi2 / dof
    std = np.full(robot.n_parameters, np.nan)
    try:
        std[idx] = np.sqrt(np.maximum(np.diag(np.linalg.inv(J.T @ J)) * s2, 0))
    except np.linalg.LinAlgError:
        pass
    phys = used.physical(r_used)
    pn = np.linalg.norm(phys[:, :3], axis=1)
    fit = {"n_poses": int(obj.n), "n_used": int(keep.sum()), "n_residuals": int(used.m), "n_parameters":
           int(robot.n_parameters), "n_identified": int(len(idx)), "rank": int(ident.rank), "dof": int(dof),
           "chi2": chi2, "reduced_chi2": s2, "rms_weighted": float(np.sqrt(np.mean(r_used**2))),
           "pos_rms_m": float(np.sqrt(np.mean(pn**2))), "pos_max_m": float(pn.max()),
           "seconds": time.perf_counter() - t0, "function_evaluations": int(nfev[0]),
           "registered_base": bool(register and base is None)}
    if not used.position_only:
        rn = np.linalg.norm(phys[:, 3:], axis=1)
        fit["rot_rms_rad"] = float(np.sqrt(np.mean(rn**2)))
        fit["rot_max_rad"] = float(rn.max())
    return SerialCalibration(robot=robot, parameters=robot.parameters, theta=theta, std=std, identifiability=ident,
                             base_registered=B0, noise=noise, position_only=obj.position_only, fit=fit,
                             outliers=outliers)


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------
def serial_pose_errors(robot: SerialRobot, model: pin.Model, q, T_ref: np.ndarray | None = None,
                       p_ref: np.ndarray | None = None) -> dict:
    """Per-pose errors of ``model``: ``position (N,)`` m, ``rotation (N,)`` rad (nan without poses)."""
    T = robot.tool_poses(q, model=model)
    if T_ref is not None:
        T_ref = np.asarray(T_ref, dtype=float)
        p_ref = T_ref[:, :3, 3]
    dp = T[:, :3, 3] - np.asarray(p_ref, dtype=float)
    rot = se3.rotation_error(T[:, :3, :3], T_ref[:, :3, :3]) if T_ref is not None else np.full(len(T), np.nan)
    return {"position": np.linalg.norm(dp, axis=1), "rotation": rot, "position_vectors": dp, "predicted": T}


def summarize_serial(err: dict) -> dict:
    """rms/max statistics (keys of :data:`STATS_KEYS`, ``None`` when not measured)."""
    from iwr_calib.calibrate.validate import finite_max as mx
    from iwr_calib.calibrate.validate import finite_rms as rms

    return {"pos_rms_m": rms(err["position"]), "pos_max_m": mx(err["position"]), "rot_rms_rad": rms(err["rotation"]),
            "rot_max_rad": mx(err["rotation"]), "n_poses": int(len(err["position"]))}


def validate_serial(robot: SerialRobot, q, T_meas: np.ndarray | None = None, p_meas: np.ndarray | None = None, *,
                    calibration: SerialCalibration | None = None, register: bool = True) -> dict:
    """``{"before": stats, "after": stats}`` on held-out data (after is None without a calibration).

    "Before" is the nominal model with its base registered to these data in closed form (unless
    ``register=False``), so it measures the robot, not where the tracker stood.  ``T_meas`` /
    ``p_meas`` may also be true poses (simulation) to measure the model error itself.  Rotation
    statistics are ``None`` when not measured, and "after" ones also for a position-only
    calibration (its tool orientation is arbitrary).
    """
    q = robot.check_q(q)
    if (T_meas is None) == (p_meas is None):
        raise UserError("give measured tool poses T_meas (N, 4, 4) or positions p_meas (N, 3), not both")
    p = np.asarray(T_meas)[:, :3, 3] if T_meas is not None else np.asarray(p_meas)
    B = register_serial_base(robot, q, p) if register else np.eye(4)
    before = robot.perturbed_model(robot.zero(), B)
    out = {"before": summarize_serial(serial_pose_errors(robot, before, q, T_meas, p_meas)), "after": None}
    if calibration is not None:
        out["after"] = summarize_serial(serial_pose_errors(robot, calibration.model, q, T_meas, p_meas))
        if calibration.position_only:           # the tool orientation was neither measured nor fitted
            out["after"]["rot_rms_rad"] = out["after"]["rot_max_rad"] = None
    return out


# ---------------------------------------------------------------------------------------------
# simulation
# ---------------------------------------------------------------------------------------------
DEFAULT_TRACKER_BASE = se3.exp6(np.array([2.0, 0.5, -0.3, 0.05, -0.1, 2.1]))   # T_M_W: tracker ~2 m away


@dataclass(eq=False)
class SerialExperiment:
    """A simulated experiment; measured poses carry noise, ``*_truth`` are the true poses."""

    robot: SerialRobot
    theta_true: np.ndarray
    base_true: np.ndarray
    model_true: pin.Model
    q_id: np.ndarray
    T_id: np.ndarray
    q_va: np.ndarray
    T_va: np.ndarray
    truth_id: np.ndarray
    truth_va: np.ndarray
    noise: Noise | None

    @property
    def p_id(self) -> np.ndarray:
        return self.T_id[:, :3, 3]

    @property
    def p_va(self) -> np.ndarray:
        return self.T_va[:, :3, 3]


def random_errors(robot: SerialRobot, rng: np.random.Generator, translation: float = 0.5e-3,
                  rotation: float = np.deg2rad(0.1)) -> np.ndarray:
    """Uniform errors within +/-``translation`` (m) and +/-``rotation`` (rad) for every parameter."""
    tol = np.empty(robot.n_parameters)
    for i, p in enumerate(robot.parameters):
        tol[i] = rotation if _unit(robot, p) == "rad" else translation
    return rng.uniform(-1, 1, robot.n_parameters) * tol


def simulate_serial(robot: SerialRobot, *, n_identification: int = 60, n_validation: int = 30,
                    noise: Noise | None = LASER_TRACKER, translation_error: float = 0.5e-3,
                    rotation_error: float = np.deg2rad(0.1), theta_true: np.ndarray | None = None,
                    base_true: np.ndarray | None = None, margin: float = 0.0, seed: int = 0) -> SerialExperiment:
    """Random true errors, random configurations within the joint limits, tracker noise.

    The truth is ``robot.perturbed_model(theta_true, base_true)`` (``base_true`` defaults to a
    tracker about 2 m away, rotated ~120 deg); measured poses = true poses with ``noise``
    (position noise in M, rotation noise about the tool axes, :func:`simulate.add_noise`).
    """
    rng = np.random.default_rng(seed)
    theta = random_errors(robot, rng, translation_error, rotation_error) if theta_true is None else \
        robot._split(theta_true).copy()
    B = DEFAULT_TRACKER_BASE if base_true is None else np.asarray(base_true, dtype=float)
    m_true = robot.perturbed_model(theta, B)
    q = robot.random_configurations(n_identification + n_validation, rng, margin)
    T = robot.tool_poses(q, model=m_true)
    meas = add_noise(T, noise, rng)
    a, b = slice(0, n_identification), slice(n_identification, None)
    return SerialExperiment(robot=robot, theta_true=theta, base_true=B, model_true=m_true, q_id=q[a], T_id=meas[a],
                            q_va=q[b], T_va=meas[b], truth_id=T[a], truth_va=T[b], noise=noise)
