"""Checks of a URDF file before Pinocchio reads it: one-line messages naming the file and the joint.

Pinocchio's URDF parser reports most defects as "does not contain a valid URDF model" (a NaN in an
origin, two joints of one name) or accepts them silently (a ``mimic`` joint becomes an independent
joint).  :func:`check_urdf` reads the XML itself and refuses, each with an
:class:`~iwr_calib.errors.InputError` ``FILE: joint NAME: problem``:

* a file above :data:`MAX_BYTES`, not XML, or whose root element is not ``<robot>``;
* two joints or two links of one name;
* an ``origin`` (``xyz``, ``rpy``), ``axis`` or ``limit`` (``lower``, ``upper``) value that is not
  a finite number, an ``axis`` of zero length, a ``limit`` with ``lower > upper``.

It returns the names of the ``mimic`` joints: :func:`iwr_calib.serial.load.robot_from_urdf` refuses
them among the moving joints (their reading is another joint's, the error model assumes independent
joints).  Units are the URDF's (m, rad).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from iwr_calib.errors import InputError

#: Largest URDF file read (bytes).
MAX_BYTES = 32 * 2**20

_VECTORS = (("origin", "xyz", 3), ("origin", "rpy", 3), ("axis", "xyz", 3))


def _floats(path: Path, where: str, text: str, n: int) -> list[float]:
    parts = text.split()
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{path}: {where}: {text.strip()!r} is not {n} finite number(s)")
    return vals


def check_urdf(path: str | Path) -> set[str]:
    """Check the URDF at ``path`` (see the module docstring); returns the names of its mimic joints."""
    path = Path(path)
    size = path.stat().st_size
    if size > MAX_BYTES:
        raise InputError(f"{path}: {size / 2**20:.0f} MiB is too large for a URDF (limit {MAX_BYTES // 2**20} MiB)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise InputError(f"{path}: cannot read the URDF (not XML: {err})") from None
    if root.tag != "robot":
        raise InputError(f"{path}: cannot read the URDF (the root element is <{root.tag}>, not <robot>)")
    for tag in ("link", "joint"):
        seen: set[str] = set()
        for el in root.findall(tag):
            name = el.get("name", "")
            if name in seen:
                raise InputError(f"{path}: {tag} {name!r} appears twice (names must be unique)")
            seen.add(name)
    mimic = set()
    for j in root.findall("joint"):
        name = j.get("name", "")
        for child, attr, n in _VECTORS:
            sub = j.find(child)
            if sub is not None and sub.get(attr) is not None:
                v = _floats(path, f"joint {name!r}, <{child} {attr}>", sub.get(attr, ""), n)
                if child == "axis" and not any(v):
                    raise InputError(f"{path}: joint {name!r}, <axis xyz>: the axis has zero length")
        lim = j.find("limit")
        if lim is not None and j.get("type") in ("revolute", "prismatic"):
            bounds = [_floats(path, f"joint {name!r}, <limit {a}>", lim.get(a, ""), 1)[0]
                      for a in ("lower", "upper") if lim.get(a) is not None]
            if len(bounds) == 2 and bounds[0] > bounds[1]:
                raise InputError(f"{path}: joint {name!r}, <limit>: lower {bounds[0]:g} is above upper {bounds[1]:g}")
        if j.find("mimic") is not None:
            mimic.add(name)
    return mimic
