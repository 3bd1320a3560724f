"""The files of a plan, for both robot families: their paths, the checks before any computing,
and everything written beside the plan CSV (JSON, accuracy curve CSV and PNG, view, report).

The names: ``OUT`` (the plan CSV), ``OUT.json`` beside it, ``<stem>_curve.csv``,
``<stem>_curve.png``, ``<stem>_view.html`` (``--view``), ``<stem>_report.html`` (``--report``);
see :mod:`iwr_calib.plan.job`.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from iwr_calib.errors import UserError


def output_paths(out: str, view: bool = False, report: str | bool | None = None) -> dict:
    """``{"plan", "json", "curve_csv", "curve_png"[, "view"][, "report"]}`` paths for ``--out``.

    ``report``: True for ``<stem>_report.html``, or the report's path.
    """
    p = Path(out)
    stem = p.with_suffix("") if p.suffix else p
    paths = {"plan": p, "json": stem.with_suffix(".json"), "curve_csv": Path(f"{stem}_curve.csv"),
             "curve_png": Path(f"{stem}_curve.png")}
    if view:
        paths["view"] = Path(f"{stem}_view.html")
    if report:
        paths["report"] = Path(f"{stem}_report.html") if report is True else Path(report)
    return paths


def check_outputs(out: str, paths: dict, inputs, force: bool) -> None:
    """Every output of a plan is writable, distinct and not an input (before anything is computed)."""
    from iwr_calib.files import check_output_path

    if str(paths["plan"]) in (str(paths["json"]), str(paths["curve_csv"])):
        raise UserError(f"--out {out}: give the plan a .csv name")
    names = [str(Path(p).resolve()) for p in paths.values()]
    if len(set(names)) != len(names):
        raise UserError(f"--report {paths.get('report')}: the report must not be another output of the plan")
    for p in paths.values():
        check_output_path(p, inputs=inputs, force=force)


def write_side_files(res, paths: dict, *, title: str, seed: int, settings: dict, force: bool, inputs) -> None:
    """Write everything beside the plan CSV: JSON, curve CSV and PNG, and the view / report asked for."""
    from iwr_calib.files import atomic_write_text
    from iwr_calib.present.plan_plots import plot_accuracy_curve

    d = res.to_dict()
    d["settings"].update(settings, files={k: str(v) for k, v in paths.items()})
    atomic_write_text(paths["json"], json.dumps(d, indent=1) + "\n", force=force, inputs=inputs)
    rows = [(e["n_poses"], e["n_new"], e["plan_rms_m"], e["random_median_rms_m"]) for e in res.curve]
    atomic_write_text(paths["curve_csv"], _csv_text(["n_poses", "n_new", "plan_rms_m", "random_median_rms_m"], rows),
                      force=force, inputs=inputs)
    plot_accuracy_curve(res.curve, planned=len(res.readings()), path=paths["curve_png"], force=force, inputs=inputs,
                        title=title)
    if "view" in paths:
        from iwr_calib.present.plan_view import plan_scene

        atomic_write_text(paths["view"], plan_scene(res, seed=seed).static_html(), force=force, inputs=inputs)
    if "report" in paths:
        from iwr_calib.present.plan_report import plan_report_html

        atomic_write_text(paths["report"], plan_report_html(res, seed=seed, plan_path=paths["plan"]),
                          force=force, inputs=inputs)


def _csv_text(header: list[str], rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if v is None else repr(float(v)) if isinstance(v, float) else v for v in r])
    return buf.getvalue()
