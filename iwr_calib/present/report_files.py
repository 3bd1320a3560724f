"""The pieces of a calibration report that both robot families share: the file names, the checks
of the outputs before anything is computed, the identification data found through the
provenance, the heading and the 3-D view section (of :mod:`iwr_calib.present.report`, the one
report of every family).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from iwr_calib.version import __version__
from iwr_calib.errors import DataError, OutputError, UserError
from iwr_calib.files import atomic_write_text, check_output_path, file_sha256
from iwr_calib.measure.csvio import UNITS
from iwr_calib.present import report_html as H

REPORT_NAME = "report.html"
VIEW_NAME = "view.html"


def identification_data(cal_path: Path, prov: dict, read):
    """The identification data named in the provenance, if still there with the same SHA-256:
    ``(read(path, units), path)`` for the first of :data:`UNITS` (the recorded ``units`` first)
    that ``read`` accepts, else ``(None, None)``."""
    src, sha = prov.get("source"), prov.get("sha256")
    if not src or not sha:
        return None, None
    order = sorted(UNITS, key=lambda u: u != prov.get("units"))
    for cand in (Path(src), cal_path.parent / Path(src).name, cal_path.parent / src):
        try:
            if cand.is_file() and file_sha256(cand) == sha:
                for units in order:
                    try:
                        return read(cand, units), cand
                    except UserError:
                        continue
        except (OSError, UserError):
            continue
    return None, None


def prepare_outputs(calibration_path, *, data, out_dir, force: bool, units: str, truth, view: bool, extra_inputs=()):
    """Check the options and the outputs of a report before anything is computed.

    Returns ``(cal_path, truth dict or None, inputs, report path, view path or None)``; raises
    :class:`~iwr_calib.errors.UserError` subclasses (an output that exists without ``force``, or is an input).
    """
    if units not in UNITS:
        raise UserError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    cal_path = Path(calibration_path)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: the report's output must be a directory, and this is a file")
    truth_d, truth_path = _load_truth(truth)
    inputs = [cal_path] + ([data] if data is not None else []) + ([truth_path] if truth_path else []) \
        + [p for p in extra_inputs if p]
    report_path = out_dir / REPORT_NAME
    view_path = out_dir / VIEW_NAME if view else None
    for o in [report_path] + ([view_path] if view_path else []):
        check_output_path(o, inputs=inputs, force=force)
    return cal_path, truth_d, inputs, report_path, view_path


def view_section(view_html: str | None, text: str, view_path: Path | None, *, force: bool, inputs) -> str:
    """Write the 3-D view page (when there is one) and return the body of the ``view`` section."""
    if view_path is None:
        return H.p("3-D view not requested.")
    if view_html is None:
        return H.p(f"No 3-D view: {text}")
    atomic_write_text(view_path, view_html, force=force, inputs=inputs)
    return (H.p(f"Offline meshcat scene ({VIEW_NAME}, next to this report): {text} Drag to turn, "
                "scroll to zoom; the layers can be switched in the scene's Open Controls panel.")
            + f'<iframe src="{VIEW_NAME}" title="3-D view"></iframe>'
            + f'<p class="note"><a href="{VIEW_NAME}">Open the 3-D view on its own page</a>.</p>')


def _load_truth(truth):
    if truth is None:
        return None, None
    if isinstance(truth, dict):
        return truth, None
    from iwr_calib.errors import UserError
    from iwr_calib.jsonfile import read_json_file

    p = Path(truth)
    try:
        d = read_json_file(p, "truth file")
    except FileNotFoundError:
        raise DataError(f"{p}: truth file not found") from None
    except UserError as err:
        raise DataError(str(err)) from None
    if not isinstance(d, dict) or not isinstance(d.get("parameters"), list):
        raise DataError(f"{p}: not a simulation truth file (no 'parameters' list)")
    return d, p


def heading(d: dict, cal_path: Path, sections: Sequence[str]) -> list[str]:
    """The report's title, its one-line origin and the navigation bar over ``sections``."""
    return [f"<h1>Calibration report: {H.esc(d.get('robot_name'))}, model {H.esc(d.get('model'))}</h1>",
            H.p(f"{cal_path.name}, made {(d.get('provenance') or {}).get('created', '?')}; report by iwr-calib "
                f"{__version__}. SI inside; mm and degrees here."),
            "<nav>" + "".join(f'<a href="#{s}">{s}</a>' for s in sections) + "</nav>"]
