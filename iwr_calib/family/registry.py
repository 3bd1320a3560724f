"""Which robot family a ``--robot`` value or a calibration file names: one registry, asked once.

Each family is named by the module attribute that holds its :class:`~iwr_calib.family.protocol.RobotFamily`
object, imported only when first needed (``iwr_calib.iwr.family:FAMILY``): resolving a name loads
no Pinocchio model and parses no file but a calibration's JSON header.  A new family is one line
here (or a :func:`register` call, as the tests' planar arm does).

Resolution (:func:`resolve`): an explicit ``--robot`` goes to the first family that
:meth:`~iwr_calib.family.protocol.RobotFamily.claims` it, else to the IWR family (whose loader
names what it does not know); without ``--robot``, a calibration file's ``robot`` key names the
family; without either, the IWR.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING

from iwr_calib.errors import ConfigError

if TYPE_CHECKING:
    from iwr_calib.family.protocol import RobotFamily

#: family name (the ``robot`` key of its CAL.json) -> "module:attribute" of its family object.
FAMILIES: dict[str, str] = {
    "iwr": "iwr_calib.iwr.family:FAMILY",
    "serial": "iwr_calib.serial.family:FAMILY",
}

#: The family of commands given neither ``--robot`` nor a calibration.
DEFAULT = "iwr"

_loaded: dict[str, RobotFamily] = {}


def register(name: str, target: str) -> None:
    """Add (or replace) a family: ``target`` is ``"module:attribute"`` of its family object."""
    FAMILIES[name] = target
    _loaded.pop(name, None)


def unregister(name: str) -> None:
    """Remove a family added by :func:`register` (the built-in ones stay)."""
    if name in ("iwr", "serial"):
        raise ValueError(f"the built-in family {name!r} cannot be removed")
    FAMILIES.pop(name, None)
    _loaded.pop(name, None)


def family_named(name: str) -> RobotFamily:
    """The family object registered as ``name`` (:class:`ConfigError` for an unknown name)."""
    if name not in FAMILIES:
        raise ConfigError(f"unknown robot family {name!r} (known: {', '.join(FAMILIES)})")
    if name not in _loaded:
        module, _, attr = FAMILIES[name].partition(":")
        _loaded[name] = getattr(importlib.import_module(module), attr)
    return _loaded[name]


def calibration_family(path: str | Path) -> str | None:
    """The ``robot`` key of a calibration file, or None when it cannot be read (its family's loader
    then names the problem)."""
    from iwr_calib.errors import ConfigError
    from iwr_calib.jsonfile import read_json_file

    try:
        d = read_json_file(path)          # BOMs, UTF-16, nesting and size limits as every CAL.json read
    except (OSError, ConfigError):
        return None
    key = d.get("robot") if isinstance(d, dict) else None
    return key if isinstance(key, str) else None


def resolve(robot: str | Path | None = None, calibration: str | Path | None = None) -> RobotFamily:
    """The family of a command's ``--robot`` and calibration file (module docstring)."""
    if robot is not None:
        text = str(robot)
        if not text.strip():
            raise ConfigError("--robot: empty name (give iwr, thesis_dh, a config YAML, an example-robot-data "
                              "name or a URDF path)")
        for name in FAMILIES:
            if family_named(name).claims(text):
                return family_named(name)
        return family_named(DEFAULT)
    if calibration is not None and str(calibration).strip():
        key = calibration_family(calibration)
        if key in FAMILIES:
            return family_named(key)
    return family_named(DEFAULT)


def known_families() -> list[str]:
    """Names of the registered families."""
    return list(FAMILIES)


def family_of(family: RobotFamily | None, robot=None, calibration=None) -> RobotFamily:
    """``family`` when the caller resolved it (the command line does, once), else :func:`resolve`'s answer."""
    return family if family is not None else resolve(robot, calibration)


def load_calibration(family: RobotFamily, path: str | Path | None):
    """The family's calibration of ``--calibration``, or None without one (an empty path is a mistake)."""
    if path is None:
        return None
    if not str(path).strip():
        raise ConfigError("--calibration: empty path")
    return family.load_calibration(path)
