"""The ``iwr-calib`` command line: the parser and the dispatch with its error contract.

Commands (names and options are a contract): ``show``, ``simulate``, ``calibrate``,
``predict``, ``compensate``, ``validate``, ``identifiability``, ``plan``, ``export``, ``report``, ``solidworks``, ``demo``, ``thesis``;
each lives in its own module of :mod:`iwr_calib.cli`, parses its options, calls one library
function and prints.

Exit status
-----------
* 0: success;
* 2: a user mistake (a bad file, option or data set): one line ``iwr-calib: error: ...`` on
  stderr that names the file and, for data files, the row and column (``--debug`` shows the
  traceback);
* 3: ``predict`` wrote its output, but the loops of some rows could not be closed (each such row
  is reported on stderr and its pose cells are left empty); ``compensate`` wrote its output,
  but some desired poses cannot be reached within the joint and leg ranges (each such row is
  reported on stderr and left out);
* 1: an internal error (a bug): one line, ``--debug`` shows the traceback;
* 130: interrupted.

Running out of memory is exit 2 with one line (``out of memory``).

Messages: warnings of the library (``logging``, logger ``iwr_calib``) are printed as
``iwr-calib: warning: ...`` on stderr; ``-q`` hides them and progress bars, ``-v`` adds
informational messages.

Files
-----
Outputs are written atomically (a temporary file in the same directory, then a rename), never
over an input (not even with ``--force``: the data, the ``--calibration`` and the ``--robot``
config count as inputs), and over an existing file only with ``--force``.  Every output of a
command is checked before anything is computed or written.  Input CSV files are SI (m, rad)
unless ``--units mm-deg``; outputs are always SI.

``--robot`` defaults to the robot config stored in ``--calibration`` when one is given (else
``iwr``); an explicit ``--robot`` must be the config the calibration was made for.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
import warnings

from iwr_calib.cli import calibrate, compensate, demo, export, identifiability, predict, report, show, simulate, solidworks
from iwr_calib.cli import iso9283, plan, thesis, validate
from iwr_calib.cli.common import Parser
from iwr_calib.errors import UserError

#: The command modules, in the order of ``--help``; each has ``add(subparsers)`` and ``run(args)``.
COMMANDS = [show, simulate, calibrate, predict, compensate, validate, identifiability, plan, export, report, solidworks,
            demo, thesis, iso9283]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of all commands."""
    from iwr_calib.version import __version__

    p = Parser(prog="iwr-calib", description="Kinematic model and calibration of the IWR hybrid robot",
               epilog="exit status: 0 ok, 2 bad input (one line on stderr), 3 predict with unclosable rows or "
                      "compensate with unreachable poses, "
                      "1 internal error")
    p.add_argument("--version", action="version", version=f"iwr-calib {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("-v", "--verbose", action="store_true", help="also print informational messages")
    p.add_argument("-q", "--quiet", action="store_true", help="no warnings, no progress bars")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS:
        module.add(sub)
    return p


@contextlib.contextmanager
def _quiet_numerics(enabled: bool):
    """Silence numpy's floating-point RuntimeWarnings: results are checked for finiteness instead."""
    if not enabled:
        yield
        return
    import numpy as np

    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _one_line(err: BaseException) -> str:
    """A user error's whole message on one line: newlines (in a file name, say) are shown escaped."""
    text = str(err).strip()
    if not text:
        return type(err).__name__
    return text.replace("\r", "\\r").replace("\n", "\\n")


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit status (see the module docstring)."""
    from iwr_calib.messages import console_handler

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = argv
    debug = bool(getattr(args, "debug", False)) or "--debug" in argv
    console_handler(logging.ERROR if args.quiet else logging.INFO if args.verbose else logging.WARNING)
    try:
        with _quiet_numerics(not debug):
            return int(args.func(args) or 0)
    except BrokenPipeError:
        with contextlib.suppress(Exception):  # stdout's reader went away: no more output
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 0
    except UserError as err:
        if debug:
            print(f"iwr-calib: error: {_one_line(err)}", file=sys.stderr)
            import traceback

            traceback.print_exc()
            return err.exit_code
        print(f"iwr-calib: error: {_one_line(err)}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("iwr-calib: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        if debug:
            import traceback

            traceback.print_exc()
        print("iwr-calib: error: out of memory: the data (or the requested computation) do not fit in the "
              "memory available; use a smaller file or fewer samples", file=sys.stderr)
        return 2
    except OSError as err:  # the file system (disk full, permissions) rather than the data
        if debug:
            raise
        where = f"{err.filename}: ".replace("\n", "\\n") if getattr(err, "filename", None) else ""
        print(f"iwr-calib: error: {where}{err.strerror or _first_line(err)}", file=sys.stderr)
        return 2
    except Exception as err:  # a bug: still one line, the traceback with --debug
        if debug:
            raise
        print(f"iwr-calib: internal error: {type(err).__name__}: {_first_line(err)} "
              "(this is a bug; rerun with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
