"""Checks of a URDF file before Pinocchio reads it: one-line messages naming the file and the joint.

Pinocchio's URDF parser (urdfdom) reports most defects only as "does not contain a valid URDF
model" while it prints the reason on the process's stderr (a missing ``<limit>``, an unknown
joint type, two roots...), accepts some silently (a ``mimic`` joint becomes an independent joint,
a link with two parents loses one of them) and crashes on a kinematic loop (a segfault).
:func:`check_urdf` reads the XML itself first and refuses, each with an
:class:`~iwr_calib.errors.InputError` ``FILE: joint NAME: problem``:

* a file above :data:`MAX_BYTES`, not XML, or whose root element is not ``<robot>`` (or has no name);
* no ``<link>`` at all, a link or joint without a name, two joints or two links of one name;
* a joint without a type or of an unknown type (:data:`JOINT_TYPES`), without ``<parent link>`` or
  ``<child link>``, or naming a link the file does not define;
* a number urdfdom reads that is not a finite number: ``origin`` (``xyz``, ``rpy``), ``axis``
  (moving joints only: a fixed or floating joint's axis means nothing and is not read), ``limit``
  (``lower``, ``upper``, ``effort``, ``velocity``), ``dynamics``, ``calibration``,
  ``safety_controller``, ``mimic`` (``multiplier``, ``offset``); an ``axis`` of zero length on a
  moving joint, a ``limit`` with ``lower > upper``;
* a revolute or prismatic joint without ``<limit>``, a ``<limit>`` without ``effort`` or
  ``velocity``, a ``<safety_controller>`` without ``k_velocity``, a ``<mimic>`` without ``joint``;
* the tree (:mod:`iwr_calib.serial.urdf_tree`): a kinematic loop (naming its joints), a link with
  two parent joints, two root links.

It returns the names of the ``mimic`` joints: :meth:`iwr_calib.serial.robot.SerialRobot.from_urdf` refuses
them among the moving joints (their reading is another joint's, the error model assumes independent
joints).  Whatever urdfdom still finds is caught at the file descriptor by
:func:`iwr_calib.native_stderr.native_stderr` and named in the message.  Units are the URDF's
(m, rad).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from iwr_calib.errors import InputError
from iwr_calib.serial.urdf_tree import check_tree

#: Largest URDF file read (bytes).
MAX_BYTES = 32 * 2**20

#: The joint types of the URDF specification.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: Joint types whose ``<axis>`` urdfdom reads (a planar joint's is the plane's normal).
AXIS_TYPES = ("revolute", "continuous", "prismatic", "planar")

_VECTORS = (("origin", "xyz", 3), ("origin", "rpy", 3), ("axis", "xyz", 3))
#: Optional scalar attributes urdfdom parses as numbers, per child element of a joint.
_SCALARS = (("limit", ("lower", "upper", "effort", "velocity")), ("dynamics", ("damping", "friction")),
            ("calibration", ("rising", "falling")),
            ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")),
            ("mimic", ("multiplier", "offset")))


def _floats(path: Path, where: str, text: str, n: int) -> list[float]:
    parts = text.split()
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{path}: {where}: {text.strip()!r} is not {n} finite number(s)")
    return vals


def _read_xml(path: Path) -> ET.Element:
    size = path.stat().st_size
    if size > MAX_BYTES:
        raise InputError(f"{path}: {size / 2**20:.0f} MiB is too large for a URDF (limit {MAX_BYTES // 2**20} MiB)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise InputError(f"{path}: cannot read the URDF (not XML: {err})") from None
    if root.tag != "robot":
        raise InputError(f"{path}: cannot read the URDF (the root element is <{root.tag}>, not <robot>)")
    if not root.get("name"):
        raise InputError(f"{path}: the <robot> element has no name attribute (the URDF needs <robot name=...>)")
    return root


def _check_names(path: Path, root: ET.Element) -> None:
    if root.find("link") is None:
        raise InputError(f"{path}: no <link> element: the robot is empty")
    for tag in ("link", "joint"):
        seen: set[str] = set()
        for el in root.findall(tag):
            name = el.get("name", "")
            if not name.strip():
                raise InputError(f"{path}: a <{tag}> without a name (every {tag} needs name=...)")
            if name in seen:
                raise InputError(f"{path}: {tag} {name!r} appears twice (names must be unique)")
            seen.add(name)


def _check_joint(path: Path, j: ET.Element, links: set[str]) -> None:
    name = j.get("name", "")
    kind = j.get("type")
    if kind is None:
        raise InputError(f"{path}: joint {name!r} has no type (type=\"revolute\", \"prismatic\", \"fixed\"...)")
    if kind not in JOINT_TYPES:
        raise InputError(f"{path}: joint {name!r}: unknown type {kind!r} (the URDF's are {', '.join(JOINT_TYPES)})")
    for end in ("parent", "child"):
        el = j.find(end)
        link = None if el is None else el.get("link")
        if not link:
            raise InputError(f"{path}: joint {name!r} has no <{end} link=...> (a joint joins a parent and a child link)")
        if link not in links:
            raise InputError(f"{path}: joint {name!r}: {end} link {link!r} is not a <link> of the file")
    for child, attr, n in _VECTORS:
        sub = j.find(child)
        if child == "axis" and kind not in AXIS_TYPES:
            continue                       # a fixed or floating joint's axis means nothing
        if sub is not None and sub.get(attr) is not None:
            v = _floats(path, f"joint {name!r}, <{child} {attr}>", sub.get(attr, ""), n)
            if child == "axis" and not any(v):
                raise InputError(f"{path}: joint {name!r}, <axis xyz>: the axis has zero length")
    for child, attrs in _SCALARS:
        sub = j.find(child)
        if sub is None:
            continue
        for a in attrs:
            if sub.get(a) is not None:
                _floats(path, f"joint {name!r}, <{child} {a}>", sub.get(a, ""), 1)
    lim = j.find("limit")
    if lim is None and kind in ("revolute", "prismatic"):
        raise InputError(f"{path}: joint {name!r} ({kind}) has no <limit> (a {kind} joint needs <limit lower=... "
                         "upper=... effort=... velocity=...>; a joint without limits is continuous)")
    if lim is not None:
        for a in ("effort", "velocity"):
            if lim.get(a) is None:
                raise InputError(f"{path}: joint {name!r}, <limit>: no {a} attribute (urdfdom requires effort and "
                                 "velocity)")
        if kind in ("revolute", "prismatic") and lim.get("lower") is not None and lim.get("upper") is not None:
            lo, hi = (float(lim.get(a, "")) for a in ("lower", "upper"))
            if lo > hi:
                raise InputError(f"{path}: joint {name!r}, <limit>: lower {lo:g} is above upper {hi:g}")
    safety = j.find("safety_controller")
    if safety is not None and safety.get("k_velocity") is None:
        raise InputError(f"{path}: joint {name!r}, <safety_controller>: no k_velocity attribute (urdfdom requires it)")
    mimic = j.find("mimic")
    if mimic is not None and not mimic.get("joint"):
        raise InputError(f"{path}: joint {name!r}, <mimic>: no joint attribute (the joint it follows)")


def check_urdf(path: str | Path) -> set[str]:
    """Check the URDF at ``path`` (see the module docstring); returns the names of its mimic joints."""
    path = Path(path)
    root = _read_xml(path)
    _check_names(path, root)
    links = {el.get("name", "") for el in root.findall("link")}
    joints = root.findall("joint")
    for j in joints:
        _check_joint(path, j, links)
    check_tree(path, [el.get("name", "") for el in root.findall("link")],
               [(j.get("name", ""), j.find("parent").get("link", ""), j.find("child").get("link", ""))  # type: ignore[union-attr]
                for j in joints])
    return {j.get("name", "") for j in joints if j.find("mimic") is not None}
