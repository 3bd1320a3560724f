"""What every command shares: the one-line-error parser, option types and common options."""

from __future__ import annotations

import argparse
import importlib.util

from iwr_calib.errors import OutputError, UserError


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2)."""

    def error(self, message: str):
        self.exit(2, f"iwr-calib: error: {message} (see '{self.prog} --help')\n")


def count(low: int, what: str = "number", high: int | None = None):
    """argparse type: an integer >= ``low`` (and <= ``high`` when given)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole {what}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is below the minimum {low}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"{value} is above the maximum {high}")
        return value

    parse.__name__ = what
    return parse


#: ``--model`` values of the built-in families, for help texts only: the option takes any name and the robot's
#: family refuses one it has not (``check_model``, one line), so a family added by ``family.registry.register``
#: keeps its own error models.
MODELS = ("full", "dh54", "dh36", "poe60", "dh54-linear", "offsets")


def add_common(sp, robot: bool = True, units: bool = True, force: bool = True, tip: bool = False) -> None:
    """``--robot`` (and ``--tip``), ``--units``, ``--force`` and the hidden per-command ``--debug``."""
    if robot:
        sp.add_argument("--robot", default=None,
                        help="robot: iwr, thesis_dh or a YAML config (the hybrid IWR), or a serial robot: an "
                             "example-robot-data name (ur10, ur5, kinova...) or a URDF path (default: the "
                             "calibration's, else iwr)")
    if tip:
        sp.add_argument("--tip", default=None,
                        help="serial robots: the frame the measured targets are fixed to (default: tool0 of "
                             "example-robot-data robots, else the URDF's last frame)")
    if units:
        sp.add_argument("--units", choices=("si", "mm-deg"), default="si",
                        help="units of input CSV files: si (m, rad) or mm-deg (mm, deg); outputs are SI")
    if force:
        sp.add_argument("--force", action="store_true", help="overwrite existing outputs (never inputs)")
    sp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def out_path(path: str, option: str = "--out") -> str:
    """An output path option must not be empty."""
    if not str(path).strip():
        raise OutputError(f"{option}: empty path")
    return path


def require(module: str, what: str) -> None:
    """A missing optional part of the installation is a user-facing error, not a traceback."""
    if importlib.util.find_spec(f"iwr_calib.{module}") is None:
        raise UserError(f"{what} is not available in this installation (module iwr_calib.{module} is missing)")
