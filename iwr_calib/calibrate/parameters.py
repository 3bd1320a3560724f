"""Structured identities of kinematic parameters.

A parameter is named by the element it perturbs, what kind of perturbation it is, and along
which axis, never by a string to be matched: ``Parameter("A3", "point", "x")`` is the x
coordinate error of universal joint A_3 (in H), ``Parameter("q2", "placement", "rx")`` a
rotation error about the local x axis of joint q2's placement.

Kinds and axes:

* ``placement``: a right-multiplied twist ``exp([v, w])`` of a placement; axes tx ty tz (m),
  rx ry rz (rad).  Elements ``base`` (S in M), ``q1..q4`` (joint placements), ``tip`` (H in q4).
* ``offset``: joint or leg offset, model value = reading + offset.  Elements ``q1..q4``
  (m or rad), ``l1..l6`` (m).  Axis ``""``.
* ``point``: coordinate error of a joint centre; elements ``A1..A6`` (in H), ``B1..B6`` (in T);
  axes x y z (m).
* ``dh``: Paul-convention DH parameter of carriage link 1..4 (element ``link1..link4``); axes
  theta, alpha (rad), d, a (m).
* ``twist``: component of a POE joint twist in S (element ``q1..q4``); axes vx vy vz (m for
  revolute joints, unitless for prismatic ones), wx wy wz (unitless).
* measured targets (element ``target1``, ...): ``point`` x y z (m, position in T) for a
  reflector, ``placement`` tx..rz (right twist of the pose in T) for a 6-DoF probe.
* ``compliance``: the relative compliance ``s`` of an actuated joint (dimensionless, unit ``1``):
  joint ``q1..q4`` (or a serial joint) ``1/k = (1 + s) / k_nominal``; leg ``l1..l6`` the hose
  term of Eq. 26, ``1/B_h = (1 + s) / B_h,nominal`` (:mod:`iwr_calib.model.stiffness`).  Axis ``""``.
"""

from __future__ import annotations

from dataclasses import dataclass

_DESCR = {"tx": "x translation", "ty": "y translation", "tz": "z translation",
          "rx": "rotation about x", "ry": "rotation about y", "rz": "rotation about z"}
_ELEMENT = {"base": "the robot base S (in M)", "tip": "the carriage tip (H in the q4 frame)",
            "tool": "the tool frame"}


@dataclass(frozen=True, order=True)
class Parameter:
    """One kinematic parameter: ``element``, ``kind``, ``axis`` (see the module docstring)."""

    element: str
    kind: str
    axis: str = ""
    joint_type: str = ""   # "revolute"/"prismatic" for joint offsets of robots other than the IWR

    @property
    def name(self) -> str:
        """Stable text key, e.g. ``A3.point.x``; used in files, never parsed for meaning."""
        return ".".join(p for p in (self.element, self.kind, self.axis) if p)

    @property
    def unit(self) -> str:
        if self.kind == "placement":
            return "rad" if self.axis.startswith("r") else "m"
        if self.kind == "offset":
            if self.joint_type:
                return "rad" if self.joint_type == "revolute" else "m"
            return "rad" if self.element in ("q3", "q4") else "m"
        if self.kind == "point":
            return "m"
        if self.kind == "dh":
            return "rad" if self.axis in ("theta", "alpha") else "m"
        if self.kind == "twist":
            return "1" if self.axis.startswith("w") else "m|1"
        if self.kind == "compliance":
            return "1"
        return ""

    @property
    def is_angle(self) -> bool:
        return self.unit == "rad"

    def describe(self) -> str:
        """Words for reports: ``"x of A_3 (universal joint of leg 3, in H)"``."""
        e, k, a = self.element, self.kind, self.axis
        if e.startswith("target"):
            what = f"{a} of the position" if k == "point" else _DESCR.get(a, a)
            return f"{what} of measured {e} in T"
        if k == "point":
            side = "universal joint" if e[0] == "A" else "spherical joint"
            frame = "H" if e[0] == "A" else "T"
            return f"{a} of {e[0]}_{e[1:]} ({side} of leg {e[1:]}, in {frame})"
        if k == "offset":
            return f"offset of {'leg ' + e[1:] if e[0] == 'l' else 'joint ' + e}"
        if k == "placement":
            where = _ELEMENT.get(e, f"the placement of joint {e}")
            return f"{_DESCR[a]} of {where}"
        if k == "dh":
            return f"DH {a} of carriage link {e[4:]}"
        if k == "twist":
            return f"twist component {a} of joint {e}"
        if k == "compliance":
            if e[0] == "l" and e[1:].isdigit() and not self.joint_type:
                return f"relative hose compliance of leg {e[1:]} (1/B_h = (1 + s) / B_h,nominal)"
            return f"relative compliance of joint {e} (1/k = (1 + s) / k_nominal)"
        return self.name

    def to_dict(self) -> dict:
        d = {"element": self.element, "kind": self.kind, "axis": self.axis, "name": self.name, "unit": self.unit}
        if self.joint_type:
            d["joint_type"] = self.joint_type
        return d

    @staticmethod
    def from_dict(d: dict) -> "Parameter":
        return Parameter(str(d["element"]), str(d["kind"]), str(d.get("axis", "")), str(d.get("joint_type", "")))
