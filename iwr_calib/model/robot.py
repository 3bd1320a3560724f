"""Loading the IWR: xacro -> URDF -> Pinocchio model, loop-closure constraints, geometry.

>>> robot = load_robot("iwr")            # or "thesis_dh", or a path to a config YAML
>>> robot.model.nq, len(robot.constraints)
(25, 5)

The URDF is a tree (carriage, six legs cut open at B_2..B_6); the loops of
``robots/iwr_loops.yaml`` become :class:`pinocchio.PointAnchorConstraintModel` objects that tie
``leg{i}_end`` to ``platform_b{i}``.  Configuration vectors of the model are readings (see the
package docstring): the joint offsets of the config are folded into fixed joints.
"""

from __future__ import annotations

import functools
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from iwr_calib.model.config import (ACTUATED_JOINTS, CARRIAGE_JOINTS, LEG_JOINTS, XACRO_PATH, read_config, read_loops,
                     resolve_config, validate_config)
from iwr_calib.errors import ConfigError
from iwr_calib.model.geometry import Geometry

PASSIVE_JOINTS = tuple(f"leg{i}_u{k}" for i in range(1, 7) for k in (1, 2)) + ("leg1_s1", "leg1_s2", "leg1_s3")


def pose_from_xyz_rpy(xyz, rpy) -> np.ndarray:
    """4x4 pose from a translation (m) and URDF roll-pitch-yaw angles (rad), R = Rz Ry Rx."""
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(*map(float, rpy))
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


@functools.lru_cache(maxsize=16)
def _expand_xacro_cached(config_path: str, mtime: float) -> str:
    import xacro

    doc = xacro.process_file(str(XACRO_PATH), mappings={"config": config_path})
    return doc.toprettyxml(indent="  ")


def expand_urdf(config: str | Path = "iwr") -> str:
    """The URDF text of a robot config (built-in name or path), expanded by xacro."""
    path = resolve_config(config)
    read_config(path)  # validate first: xacro's own errors are obscure
    return _expand_xacro_cached(str(path), path.stat().st_mtime)


@dataclass(eq=False)
class Robot:
    """One IWR robot: Pinocchio model, loop constraints, actuated joints and geometry.

    Attributes
    ----------
    name, config, config_path: the geometry config it was built from (validated).
    model: the 25-DOF tree model (joint values = readings).
    visual_model: Pinocchio geometry model of the URDF visuals.
    constraints: the 5 loop closures as ``PointAnchorConstraintModel``.
    actuated: the 10 actuated joint names ``q1..q4, l1..l6``; ``actuated_idx_q`` their
        indices in the configuration vector; ``passive_idx_q`` those of the 15 passive joints.
    geometry: the :class:`Geometry` (base, carriage placements, A_i, B_i, offsets, home).
    ranges: reading ranges per actuated joint (m or rad).
    urdf: the expanded URDF text.
    """

    name: str
    config: dict
    config_path: Path
    model: pin.Model
    visual_model: pin.GeometryModel
    constraints: list
    loops: list
    geometry: Geometry
    ranges: dict
    urdf: str

    actuated: tuple[str, ...] = ACTUATED_JOINTS

    @property
    def actuated_idx_q(self) -> np.ndarray:
        return np.array([self.model.idx_qs[self.model.getJointId(n)] for n in self.actuated])

    @property
    def passive_idx_q(self) -> np.ndarray:
        return np.array([self.model.idx_qs[self.model.getJointId(n)] for n in PASSIVE_JOINTS])

    @property
    def tool_frame(self) -> int:
        return self.model.getFrameId("tool")

    @property
    def hexapod_base_frame(self) -> int:
        return self.model.getFrameId("hexapod_base")

    def frame_id(self, name: str) -> int:
        """Frame id by name; ConfigError when the model has no such frame."""
        if not self.model.existFrame(name):
            raise ConfigError(f"robot {self.name!r} has no frame {name!r}")
        return self.model.getFrameId(name)

    def home_readings(self) -> np.ndarray:
        """The 10 readings of the home configuration: carriage 0, legs closing the loops."""
        g = self.geometry
        B_home = (g.home[:3, :3] @ g.B.T).T + g.home[:3, 3]
        legs = np.linalg.norm(B_home - g.A, axis=1) - g.leg_offsets
        return np.concatenate([np.zeros(4), legs])

    def configuration(self, readings: np.ndarray, passive: np.ndarray | None = None) -> np.ndarray:
        """25-DOF configuration vector from 10 readings and 15 passive angles (default 0)."""
        q = pin.neutral(self.model)
        q[self.actuated_idx_q] = readings
        if passive is not None:
            q[self.passive_idx_q] = passive
        return q

    def with_geometry(self, geometry: Geometry) -> "Robot":
        """The same robot with another geometry written into a copy of its model."""
        model = geometry.apply_to(self.model)
        return Robot(name=self.name, config=self.config, config_path=self.config_path, model=model,
                     visual_model=self.visual_model, constraints=build_constraints(model, self.loops),
                     loops=self.loops, geometry=geometry, ranges=self.ranges, urdf=self.urdf)


def build_constraints(model: pin.Model, loops: list[dict]) -> list:
    """Loop-closure constraints (3-D point anchors) between the frames named in ``loops``."""
    out = []
    for loop in loops:
        f1 = model.frames[model.getFrameId(loop["frame1"])]
        f2 = model.frames[model.getFrameId(loop["frame2"])]
        c = pin.PointAnchorConstraintModel(model, f1.parentJoint, f1.placement, f2.parentJoint, f2.placement)
        c.name = loop.get("name", loop["frame1"])
        out.append(c)
    return out


def _ranges(cfg: dict) -> dict:
    rows = cfg["carriage"]["joints"] if "joints" in cfg["carriage"] else cfg["carriage"]["dh"]
    ranges = {row["name"]: tuple(row["range"]) for row in rows}
    for name in LEG_JOINTS:
        ranges[name] = tuple(cfg["hexapod"]["leg_range"])
    return ranges


def robot_from_urdf(urdf: str, cfg: dict, path: Path) -> Robot:
    """Build a :class:`Robot` from an expanded URDF and its (validated) config."""
    model = pin.buildModelFromXML(urdf)
    visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    missing = [n for n in ACTUATED_JOINTS if not model.existJointName(n)]
    if missing:
        raise ConfigError(f"{path}: URDF lacks actuated joints {missing}")
    loops = read_loops()
    home = pose_from_xyz_rpy(cfg["hexapod"]["home"]["xyz"], cfg["hexapod"]["home"]["rpy"])
    geometry = Geometry.from_model(model, home)
    return Robot(name=cfg["name"], config=cfg, config_path=path, model=model, visual_model=visual,
                 constraints=build_constraints(model, loops), loops=loops, geometry=geometry,
                 ranges=_ranges(cfg), urdf=urdf)


def load_robot(config: str | Path = "iwr") -> Robot:
    """Load an IWR robot from a built-in config name (``"iwr"``, ``"thesis_dh"``) or a YAML path.

    Raises :class:`~iwr_calib.errors.ConfigError` for a missing or malformed config.
    """
    cfg, path = read_config(config)
    urdf = _expand_xacro_cached(str(path), path.stat().st_mtime)
    return robot_from_urdf(urdf, cfg, path)


def load_robot_from_dict(cfg: dict, source: str = "<config>") -> Robot:
    """Load a robot from an in-memory config dict (validated like a file)."""
    cfg = validate_config(cfg, source)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.yaml"
        path.write_text(yaml.safe_dump(cfg, sort_keys=False))
        import xacro

        urdf = xacro.process_file(str(XACRO_PATH), mappings={"config": str(path)}).toprettyxml(indent="  ")
    return robot_from_urdf(urdf, cfg, Path(source))


__all__ = ["Robot", "load_robot", "load_robot_from_dict", "expand_urdf", "build_constraints", "CARRIAGE_JOINTS",
           "PASSIVE_JOINTS"]
