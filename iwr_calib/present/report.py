"""``iwr-calib report``: a standalone HTML report of a calibration (CAL.json), for every robot family.

:func:`write_report` writes ``OUT/report.html`` (one file; figures embedded as base64 PNGs, CSS
inline, no script, no external URL: it opens offline) and ``OUT/view.html`` (the meshcat scene
of :mod:`iwr_calib.present.report_view`, offline too), shown in the report through ``<iframe src="view.html">``.

The page is the same for every family; the family (resolved once from the CAL.json, or handed
down by the job :mod:`iwr_calib.jobs.report`) says which sections it has
(``family.report_sections``, in order), reads the data (``report_data``), computes the errors
(``report_errors``, a :class:`~iwr_calib.family.report_records.ReportErrors`), writes the sections
that are its own (``report_section``: the summary, the compensation; the IWR's stiffness and
uncertainty map, a serial robot's prior) and draws its robots in the 3-D view
(``draw_report_robots``).  The shared sections (``id`` of each ``<section>``):
``validation`` (before/after table in the layout of thesis Table 9, mm and degrees, on the
``data`` given; without ``data``, on the identification data when the file named in the
provenance is still there with the same SHA-256, labelled as a fit, not a validation),
``pose-errors`` (per-pose bar charts and histograms, a table per measured target and per pose),
``parameters`` (identified errors and standard deviations in mm / mdeg, against the truth when
one is given), ``identifiability`` (rank, condition number, O1..O5, singular values,
unidentifiable directions in words), ``outliers``, ``convergence`` (differential evolution, when
used), ``posterior`` (MCMC summary and, when ``<CAL>.chain.npz`` exists, trace and corner plots),
``view`` and ``provenance`` (data file and SHA-256, versions, seed, creation time).

``pose-errors`` links every bar of the per-pose charts and every row of its per-pose table to
the 3-D view at that pose (``view.html#pose=N``, N the pose's number in the data file).  The 3-D
view steps through the poses one at a time, error vectors drawn x100 (``error_scale``).

The rooms: :mod:`~iwr_calib.present.report_html` (HTML blocks), :mod:`~iwr_calib.present.report_sections`
(the shared sections), :mod:`~iwr_calib.present.report_files` (outputs, identification data),
:mod:`~iwr_calib.family.report_records` (what a family hands over), this module (assembly).

"Before" is the nominal robot of the calibration with its base frame registered to the data in
closed form, exactly as ``iwr-calib validate``.  Outputs are written atomically, never over an
input, and over existing files only with ``force``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from iwr_calib.errors import ConfigError, DataError
from iwr_calib.files import atomic_write_text, file_sha256
from iwr_calib.present import report_html as H
from iwr_calib.present import report_sections as S
from iwr_calib.present.animation import Target
from iwr_calib.present.report_files import REPORT_NAME, VIEW_NAME, heading, identification_data, prepare_outputs, view_section
from iwr_calib.family.report_records import ReportPage
from iwr_calib.present.report_stiffness import stiffness_section
from iwr_calib.present.report_uncertainty import uncertainty_section
from iwr_calib.present.report_view import MAX_VIEW_POSES, pose_view_html
from iwr_calib.present.scene import DEFAULT_ERROR_SCALE

__all__ = ["write_report", "REPORT_NAME", "VIEW_NAME", "MAX_VIEW_POSES", "SHARED_SECTIONS",
           "prepare_outputs", "identification_data", "view_section", "heading"]


# ----------------------------------------------------------------------------- the shared sections
def _validation(page: ReportPage, what: str, label: str) -> tuple[str, str]:
    e = page.errors
    if e is None:
        return "Before / after calibration", H.p(
            "No data given (iwr-calib report CAL.json --data DATA.csv), and the identification data named in the "
            "calibration's provenance were not found with the same SHA-256: no before/after table.")
    body = [H.p(f"{what.capitalize()}. {e.explanation}"), S.ba_table(e.ba, page.family.name)]
    nb, na = e.ba["before"], e.ba["after"]
    if nb.get("n_closed", e.n) < e.n or (na and na.get("n_closed", e.n) < e.n):
        body.append(H.p(f"Loops closed: before {nb.get('n_closed')}, after {na.get('n_closed')} of {e.n} "
                        "poses (the others are left out of the statistics).", "note warn"))
    return f"Before / after calibration ({label})", "\n".join(body)


def _pose_errors(page: ReportPage, label: str, view: bool) -> tuple[str, str]:
    e = page.errors
    if e is None:
        return "Errors per pose", H.p("No data: no per-pose errors.")
    href = f"{VIEW_NAME}#pose={{}}" if view else "#pose-{}"
    first = f"Errors of {e.subject}: one bar group" if e.subject else "One bar group"
    of = f" ({H.esc(e.subject)})" if e.subject else ""
    return "Errors per pose", (
        H.p(f"{first} per pose, labelled with its number in the data file; before above, after below, each on its "
            "own scale. " + ("Click a bar group (or a pose number in the table) to open the 3-D view at that pose."
                             if view else "Each bar group links to its row of the table below."))
        + S.pose_error_plots(e.before, e.after, e.numbers, e.oriented, label, href=href, legs=e.legs)
        + "<h3>Errors per measured target</h3>" + S.target_table(e.targets)
        + f"<h3>Errors of each pose{of}</h3>"
        + S.pose_table(e.numbers, e.before, e.after, e.oriented, href if view else None))


def _posterior(page: ReportPage) -> tuple[str, str]:
    return "Posterior (MCMC)", S.posterior(page.d, page.cal_path)[0]


#: The sections written here for every family (a family may write any of them itself instead,
#: ``report_section``); ``validation``, ``pose-errors``, ``view`` and ``provenance`` need the writer's state.
SHARED_SECTIONS: dict[str, Callable[[ReportPage], tuple[str, str]]] = {
    "parameters": lambda page: ("Identified parameters", S.parameters(page.d, page.truth, None)),
    "identifiability": lambda page: ("Identifiability", S.identifiability(page.d)),
    "outliers": lambda page: ("Outliers", S.outliers(page.d)),
    "convergence": lambda page: ("Convergence (differential evolution)", S.convergence(page.d)),
    "posterior": _posterior,
    "stiffness": lambda page: ("Stiffness (the robot under load)", stiffness_section(page.d)),
    "uncertainty": lambda page: ("Predicted uncertainty over the workspace",
                                 uncertainty_section(page.family, page.rob, page.cal)),
}


# ----------------------------------------------------------------------------- entry point
def write_report(calibration_path, *, data=None, out_dir, force: bool = False, units: str = "si",
                 truth=None, view: bool = True, targets: Sequence = (),
                 error_scale: float = DEFAULT_ERROR_SCALE, family=None) -> Path:
    """Write ``out_dir/report.html`` (and ``out_dir/view.html``) for the calibration file
    ``calibration_path``; returns the report's path.

    ``data``: a measurement CSV (``units`` ``si`` or ``mm-deg``) of the calibration's robot to
    validate on (before/after table, per-pose errors, measured poses in the 3-D view).  ``truth``:
    a simulation truth (``truth.json`` of ``iwr-calib simulate`` or its dict) to compare the
    parameters with; a parameter entry's ``equivalent`` value, when present, is used instead of
    ``value``.  ``view=False`` skips the 3-D view.  ``targets``: further measured targets
    (:class:`~iwr_calib.present.animation.Target`, one point per data row, NaN when unseen, with
    the positions the nominal and calibrated robots predict) for the per-target table and the
    view.  ``error_scale``: error vectors of the 3-D view are drawn this many times their length
    (default 100).  ``family``: the robot family (:class:`~iwr_calib.family.protocol.RobotFamily`;
    default: the CAL.json's, resolved by :mod:`iwr_calib.family.registry`).  Raises
    :class:`~iwr_calib.errors.UserError` subclasses (``OutputError`` for an existing output without
    ``force`` or an output that is an input).
    """
    import contextlib

    from iwr_calib.errors import about

    with about(data) if data is not None else contextlib.nullcontext():   # data errors name --data's file
        return _write_report(calibration_path, data=data, out_dir=out_dir, force=force, units=units, truth=truth,
                             view=view, targets=targets, error_scale=error_scale, family=family)


def _write_report(calibration_path, *, data, out_dir, force: bool, units: str, truth, view: bool,
                  targets: Sequence, error_scale: float, family) -> Path:
    """:func:`write_report` (its docstring)."""
    from iwr_calib.family.registry import family_of

    if not str(calibration_path).strip():      # Path('') is '.', which would name the directory
        raise ConfigError("calibration: empty path")
    fam = family_of(family, None, calibration_path)
    cal_path, truth_d, inputs, report_path, view_path = prepare_outputs(
        calibration_path, data=data, out_dir=out_dir, force=force, units=units, truth=truth, view=view,
        extra_inputs=[S.chain_path(Path(calibration_path))])
    cal = fam.load_calibration(cal_path)
    d = cal.data
    rob = fam.robot_for(None, None, cal)

    dataset, data_sha, what, label, ident_path = None, None, "", "", None
    if data is not None:
        dataset = fam.report_data(rob, cal, data, units)
        data_sha = getattr(dataset, "sha256", None) or file_sha256(data)
        what, label = f"validation on {dataset.n} poses of {Path(data).name}", "validation data"
    else:
        dataset, ident_path = identification_data(cal_path, d.get("provenance") or {},
                                                  lambda path, u: fam.report_data(rob, cal, path, u))
        if dataset is not None:
            what = f"fit on the {dataset.n} identification poses of {ident_path.name} (not a validation)"
            label = "identification data"
    errors = None
    if dataset is not None:
        errors = fam.report_errors(rob, cal, dataset)
        for t in targets:
            if np.shape(t.measured) != (errors.n, 3):
                raise DataError(f"target {t.name!r}: {np.shape(t.measured)} points for the {errors.n} data rows")
        extra = [Target(t.name, t.measured, t.before, t.after) for t in targets]
        errors.targets = list(errors.targets) + extra
        errors.view_targets = list(errors.view_targets) + extra
    page = ReportPage(family=fam, rob=rob, cal=cal, cal_path=cal_path, d=d, truth=truth_d, data=dataset,
                      errors=errors)

    sections = tuple(fam.report_sections)
    parts = heading(d, cal_path, sections)
    for sid in sections:
        if sid == "view":
            scene_html, view_text = None, ""
            if view_path is not None:
                scene_html, view_text = pose_view_html(fam, rob, cal, errors, error_scale=error_scale,
                                                       title=f"iwr-calib: {d.get('robot_name')} calibrated "
                                                             f"({d.get('model')})")
            title, body = "3-D view", view_section(scene_html, view_text, view_path, force=force, inputs=inputs)
        elif sid == "provenance":
            title, body = "Provenance", S.provenance(d, cal_path, data, data_sha, ident_path)
        elif (own := fam.report_section(sid, page)) is not None:
            title, body = own
        elif sid == "validation":
            title, body = _validation(page, what, label)
        elif sid == "pose-errors":
            title, body = _pose_errors(page, label, view)
        elif sid in SHARED_SECTIONS:
            title, body = SHARED_SECTIONS[sid](page)
        else:
            raise TypeError(f"family {fam.name!r} lists the report section {sid!r} but does not write it")
        parts.append(H.section(sid, title, body))
    return atomic_write_text(report_path, H.document(f"iwr-calib report: {cal_path.name}", parts), force=force,
                             inputs=inputs)


def __getattr__(name: str):
    if name == "SECTIONS":         # release-0.x name: the IWR's sections
        from iwr_calib.family.registry import family_named

        return tuple(family_named("iwr").report_sections)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
