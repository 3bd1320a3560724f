"""Which robot family ``--robot`` (or a calibration file) names: ``hybrid`` (IWR) or ``serial``.

Light on purpose (no Pinocchio import): the hybrid jobs call :func:`robot_family` first and hand
serial robots to :mod:`iwr_calib.serial.jobs`.
"""

from __future__ import annotations

from pathlib import Path

from iwr_calib.errors import ConfigError

#: ``--robot`` values that are the hybrid (IWR) family.
HYBRID_NAMES = ("iwr", "thesis_dh")
ERD_PREFIX = "example-robot-data:"


def robot_family(robot: str | Path | None, calibration: str | Path | None = None) -> str:
    """``"hybrid"`` (IWR configs, YAML robot configs, None) or ``"serial"`` (URDF, example-robot-data).

    Without ``robot``, a calibration file whose ``robot`` key is ``"serial"`` makes it serial.
    """
    if robot is None:
        return "serial" if calibration and _calibration_family(calibration) == "serial" else "hybrid"
    text = str(robot)
    low = text.lower()
    if low in HYBRID_NAMES or low.endswith((".yaml", ".yml")):
        return "hybrid"
    if low.endswith((".urdf", ".xml")) or text.startswith(ERD_PREFIX):
        return "serial"
    if "/" not in text and _erd_has(text):
        return "serial"
    return "hybrid"          # the hybrid loader names what it does not know


def _calibration_family(path) -> str | None:
    """The ``robot`` key of a calibration file (None when unreadable: the loaders name the problem)."""
    from iwr_calib.errors import UserError
    from iwr_calib.jsonfile import read_json_file

    try:
        d = read_json_file(path)        # a BOM, UTF-16; a RecursionError of deep nesting is a UserError
    except (OSError, UserError):
        return None
    return d.get("robot") if isinstance(d, dict) else None


def _erd_has(name: str) -> bool:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - optional dependency
        return False
    return name in ROBOTS


def refuse_serial_options(model: str | None = None, **options) -> None:
    """Options only serial robots have (``--tip``, ``--prior``, ``--model offsets``) given for the
    hybrid family: ConfigError."""
    given = [f"--{k.replace('_', '-')}" for k, v in options.items() if v is not None]
    if model == "offsets":
        given.append("--model offsets")
    if given:
        raise ConfigError(f"{', '.join(given)}: only for serial robots (--robot <example-robot-data name> or "
                          "<file.urdf>)")
