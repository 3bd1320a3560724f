"""Building :class:`~iwr_calib.serial.robot.SerialRobot` s, and telling the robot families apart.

``--robot`` names either the hybrid family (the IWR configs ``iwr``, ``thesis_dh`` or a YAML
robot config) or a serial robot: an example-robot-data name (``ur10``, ``ur5``, ``kinova``...)
or a URDF path.  :func:`robot_family` decides which without loading anything heavy;
:func:`load_serial` builds the serial robot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from iwr_calib.errors import ConfigError, InputError, UserError
from iwr_calib.serial.family import ERD_PREFIX, HYBRID_NAMES, refuse_serial_options, robot_family  # noqa: F401
from iwr_calib.serial.robot import SerialRobot


def _frame_list(model: pin.Model) -> str:
    names = [f.name for f in model.frames]
    return f"{', '.join(names[-8:])}{' ...' if len(names) > 8 else ''}"


def robot_from_model(model: pin.Model, tool_frame: str | None = None, *, joints=None, q_locked=None,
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
    if tool_frame is None:
        tool_frame = model.frames[len(model.frames) - 1].name
    if not model.existFrame(tool_frame):
        raise ConfigError(f"tool frame {tool_frame!r} (--tip) is not in model {name!r} (frames: {_frame_list(model)})")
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
    return SerialRobot(model=model, tool_frame=tool_frame, name=name, source_model=src, source_q_index=idx,
                       target_placements=target_placements, q_locked=q_ref, source=source)


def _load_urdf_model(path: Path) -> pin.Model:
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


def robot_from_urdf(path, tool_frame: str | None = None, **kw) -> SerialRobot:
    """Load a URDF (kinematics only, no meshes); keywords as :func:`robot_from_model`."""
    from iwr_calib.serial.urdf_check import check_urdf

    p = Path(path)
    if not p.is_file():
        raise InputError(f"URDF file {str(p)!r} does not exist" if not p.exists() else
                         f"{p}: is not a URDF file (a directory or a special file)")
    kw.setdefault("name", p.stem)
    kw.setdefault("source", str(p.resolve()))
    mimic = check_urdf(p)
    try:
        robot = robot_from_model(_load_urdf_model(p), tool_frame, **kw)
        coupled = [nm for nm in robot.joint_names if nm in mimic]
        if coupled:
            raise ConfigError(f"joint {coupled[0]!r} is a mimic joint (its value follows another joint's); the "
                              "calibration needs independent joints: make it fixed, or a plain joint with its own "
                              "readings")
    except UserError as err:
        msg = str(err)
        raise type(err)(msg if msg.startswith(f"{p}:") else f"{p}: {msg}") from None
    return robot


def example_robot_urdf(name: str) -> Path:
    """The URDF file of example-robot-data robot ``name``."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:
        raise ConfigError("example-robot-data is not installed (pip install example-robot-data)") from None
    if name not in ROBOTS:
        raise ConfigError(f"example-robot-data has no robot {name!r}")
    loader = ROBOTS[name]()
    return Path(loader.df_path)


def robot_from_example_robot_data(name: str, tool_frame: str | None = None, **kw) -> SerialRobot:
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
    return robot_from_model(model, tool_frame, **kw)


def load_serial(robot: str, tip: str | None = None, *, n_targets: int = 1, joints=None,
                q_locked=None, target_placements=None) -> SerialRobot:
    """The serial robot of ``--robot`` (example-robot-data name or URDF path) and ``--tip``.

    ``n_targets`` targets at the tip frame (nominal placements ``target_placements (K, 4, 4)``,
    default the identity); ``joints`` restricts the moving joints (default: every joint that
    moves the tip).
    """
    P = np.repeat(np.eye(4)[None], max(int(n_targets), 1), axis=0) if target_placements is None else \
        np.asarray(target_placements, dtype=float)
    text = str(robot)
    if text.startswith(ERD_PREFIX):
        text = text[len(ERD_PREFIX):]
    else:
        p = Path(text)
        if p.suffix.lower() in (".urdf", ".xml") or p.exists():
            return robot_from_urdf(p, tip, target_placements=P, joints=joints, q_locked=q_locked)
    return robot_from_example_robot_data(text, tip, target_placements=P, joints=joints, q_locked=q_locked)


def source_urdf(robot: SerialRobot) -> Path:
    """The URDF file the robot was built from (for export)."""
    if robot.source.startswith(ERD_PREFIX):
        return example_robot_urdf(robot.source[len(ERD_PREFIX):])
    if robot.source:
        return Path(robot.source)
    raise ConfigError(f"robot {robot.name!r} was not built from a URDF; export needs one")

