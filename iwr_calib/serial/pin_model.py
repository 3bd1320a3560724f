"""The Pinocchio model under a :class:`~iwr_calib.serial.robot.SerialRobot`: where it comes from and
what of it the robot keeps.

* :func:`urdf_model`: Pinocchio's model of a URDF file, urdfdom's messages caught (one line);
* :func:`reduce_to_tip`: a model reduced to the joints that move a tip frame (the others locked),
  with an optional tool-offset frame;
* :func:`motion_subspace`: the unit twist of a 1-DOF joint.

It knows nothing of the robot: :mod:`iwr_calib.serial.robot` builds on it (and on
:mod:`iwr_calib.serial.sources`, where a robot's URDF comes from).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from iwr_calib.errors import ConfigError, InputError

@dataclass(frozen=True)
class TipChain:
    """What :func:`reduce_to_tip` keeps of a model: the reduced ``model``, its tip frame, the source
    model's configuration ``q_locked`` of the locked joints and ``source_q_index``, the source
    model's ``idx_q`` of each kept joint."""

    model: pin.Model
    tool_frame: str
    q_locked: np.ndarray
    source_q_index: np.ndarray


def _frame_list(model: pin.Model) -> str:
    names = [f.name for f in model.frames]
    return f"{', '.join(names[-8:])}{' ...' if len(names) > 8 else ''}"


def reduce_to_tip(model: pin.Model, tool_frame: str | None = None, *, joints=None, q_locked=None,
                  tool_offset: np.ndarray | None = None, name: str = "serial") -> TipChain:
    """``model`` reduced to the joints that move the tip frame ``tool_frame`` (default: the model's
    last frame), or to ``joints`` (names) of them; every other joint is locked at ``q_locked`` (a
    configuration of ``model``, default neutral).  ``tool_offset`` (4x4): an extra fixed transform from
    ``tool_frame`` to the measured point/frame, which becomes a new frame ``<tool_frame>_target`` (the
    tip).  ``name``: the robot's, for the messages (ConfigError)."""
    defaulted = tool_frame is None
    if tool_frame is None:
        tool_frame = model.frames[len(model.frames) - 1].name
    if not model.existFrame(tool_frame):
        raise ConfigError(f"tool frame {tool_frame!r} (--tip) is not in model {name!r} (frames: {_frame_list(model)})")
    src = model
    parent = model.frames[model.getFrameId(tool_frame)].parentJoint
    chain = [int(j) for j in model.supports[parent]][1:]
    if not chain:
        how = " (the default tip is the URDF's last frame)" if defaulted else ""
        ends = chain_ends(model)
        hint = f"; give --tip, e.g. {', '.join(ends)}" if ends else ""
        raise ConfigError(f"tip frame {tool_frame!r} of {name!r} is not moved by any joint{how}{hint}")
    if joints is None:
        keep = chain
    else:
        keep = []
        for nm in joints:
            if not model.existJointName(nm):
                raise ConfigError(f"joint {nm!r} is not in model {name!r}")
            jid = int(model.getJointId(nm))
            if jid not in chain:
                raise ConfigError(f"joint {nm!r} of {name!r} does not move the tip frame {tool_frame!r}")
            keep.append(jid)
    lock = [j for j in range(1, model.njoints) if j not in keep]
    q_ref = pin.neutral(model) if q_locked is None else np.asarray(q_locked, dtype=float)
    if q_ref.shape != (model.nq,):
        raise ConfigError(f"q_locked must have {model.nq} values (the configuration of model {name!r})")
    model = pin.buildReducedModel(model, lock, q_ref) if lock else model.copy()
    if tool_offset is not None:
        fr = model.frames[model.getFrameId(tool_frame)]
        T = np.asarray(tool_offset, dtype=float)
        new = pin.Frame(f"{tool_frame}_target", fr.parentJoint, fr.placement * pin.SE3(T[:3, :3], T[:3, 3]),
                        pin.FrameType.OP_FRAME)
        model.addFrame(new)
        tool_frame = new.name
    idx = np.array([src.joints[src.getJointId(model.names[j])].idx_q for j in range(1, model.njoints)])
    return TipChain(model=model, tool_frame=tool_frame, q_locked=q_ref, source_q_index=idx)


#: Words that name a tool frame in URDFs (only to order the suggestions of :func:`chain_ends`).
TOOL_WORDS = ("tool", "tcp", "flange", "ee", "end_effector")


def chain_ends(model: pin.Model, most: int = 4) -> list[str]:
    """Tip frames to suggest, each with its number of joints: frames moved by joints whose name has
    a word of :data:`TOOL_WORDS` (``arm_tool_link``), then the last frame of each joint that no
    other joint follows (the end of a chain); deepest first, at most ``most``."""
    def depth(f) -> int:
        return len(model.supports[int(f.parentJoint)]) - 1

    parents = {int(model.parents[j]) for j in range(1, model.njoints)}
    links = [f for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)]
    named = [f for f in links if depth(f) > 0
             and any(w in f.name.lower().replace("-", "_").split("_") or f.name.lower() == w for w in TOOL_WORDS)]
    last: dict[int, object] = {}
    for f in links:
        j = int(f.parentJoint)
        if j > 0 and j not in parents:
            last[j] = f
    picked = sorted(named, key=lambda f: -depth(f)) + sorted(last.values(), key=lambda f: -depth(f))
    out: list[str] = []
    for f in picked:
        text = f"{f.name} ({depth(f)} joints)"
        if text not in out:
            out.append(text)
    return out[:most]


def motion_subspace(m: pin.Model, j: int, name: str) -> np.ndarray:
    """Unit twist ``S`` of 1-DOF joint ``j`` of ``m`` (its transform is ``exp(q S)``); else ConfigError
    (``name``: the robot's, for the message)."""
    jm = m.joints[j]
    nm = m.names[j]
    if jm.nv != 1 or jm.nq not in (1, 2):
        raise ConfigError(f"joint {nm!r} of {name!r} is a {jm.shortname()} (nq={jm.nq}, nv={jm.nv}); only "
                          "1-DOF revolute, continuous and prismatic joints are supported")
    data = m.createData()
    S = None
    for a in (0.7, -0.3):
        q = pin.neutral(m)
        q[jm.idx_q:jm.idx_q + jm.nq] = [a] if jm.nq == 1 else [np.cos(a), np.sin(a)]
        pin.forwardKinematics(m, data, q)
        X = (data.oMi[m.parents[j]] * m.jointPlacements[j]).inverse() * data.oMi[j]
        xi = pin.log6(X).vector / a
        if S is None:
            S = xi
        elif not np.allclose(xi, S, atol=1e-9):
            S = None
            break
    ok = S is not None and (
        (np.linalg.norm(S[3:]) < 1e-9 and abs(np.linalg.norm(S[:3]) - 1) < 1e-9 and jm.nq == 1)
        or (np.linalg.norm(S[:3]) < 1e-9 and abs(np.linalg.norm(S[3:]) - 1) < 1e-9))
    if not ok:
        raise ConfigError(f"joint {nm!r} of {name!r} ({jm.shortname()}) is neither a revolute nor a "
                          "prismatic joint about a fixed axis through its frame")
    assert S is not None
    return np.where(np.abs(S) < 1e-12, 0.0, S)


def urdf_model(path: Path) -> pin.Model:
    """Pinocchio's model of the URDF; urdfdom's messages on stderr are caught and become the reason
    of the one-line :class:`InputError` (they are dropped when the model is built: a defect in an
    ``<inertial>`` or ``<visual>`` element does not touch the kinematics)."""
    from iwr_calib.native_stderr import native_stderr

    with native_stderr() as native:
        try:
            return pin.buildModelFromUrdf(str(path))
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError with long messages
            error = exc
    reason = native.first_error() or (str(error).splitlines()[0] if str(error) else type(error).__name__)
    raise InputError(f"{path}: cannot read the URDF ({reason})") from None
