"""The ``iwr-calib iso9283`` jobs: the figures of a test (ISO.json, and a report page) and the test plan.

* :func:`iso9283_file`: MEASURED.csv + CMD.csv (:mod:`iwr_calib.metrology.iso_files`) -> ISO.json
  (:func:`iwr_calib.metrology.iso9283.iso9283`), and with ``report`` a self-contained HTML page
  (:mod:`iwr_calib.present.iso_report`; default ``<ISO stem>_report.html`` next to ISO.json).  Family
  independent: the files hold positions in M only.  The figures predicted before the test (the
  plan's PLAN.json) are compared when given (``predicted``) or found beside CMD.csv
  (``<CMD stem>.json``, used when it predicts CMD.csv's positions; otherwise a warning and a note);
  ISO.json then carries them under ``predicted``;
* :func:`iso9283_plan_file` (:mod:`iwr_calib.jobs.iso_plan`): the five test positions of
  any robot family and their readings -> CMD.csv, and the predicted figures.

Every output is checked (never over an input; over an existing file only with ``force``) before
anything is computed, and written atomically.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.errors import DataError, UserError
from iwr_calib.metrology import iso9283 as ISO
from iwr_calib.metrology.iso_files import IsoPositions
from iwr_calib.jobs.iso_plan import PLAN_COLUMNS, IsoPlanRun, iso9283_plan_file

__all__ = ["iso9283_file", "iso9283_plan_file", "parse_pair", "IsoRun", "IsoPlanRun", "PLAN_COLUMNS"]


def parse_pair(text: str | None) -> tuple[int, int] | None:
    """``--distance A,B`` -> ``(A, B)`` (two different whole position numbers); None for None."""
    if text is None:
        return None
    parts = [t.strip() for t in str(text).split(",")]
    try:
        a, b = (int(t) for t in parts)
    except ValueError:
        raise UserError(f"--distance {text!r}: give two positions A,B (whole numbers, e.g. --distance 2,4)") from None
    if a == b:
        raise UserError(f"--distance {text!r}: the two positions must differ")
    return a, b


def default_report_path(out) -> Path:
    """``<ISO stem>_report.html`` next to ISO.json."""
    p = Path(out)
    return p.with_name(p.stem + "_report.html")


@dataclass
class IsoRun:
    """What :func:`iso9283_file` did: the result (ISO.json's content), the attained data, the outputs."""

    result: dict
    path: Path
    report: Path | None
    measured: IsoPositions | None = None
    commanded: IsoPositions | None = None

    def lines(self) -> list[str]:
        """The command line's summary (mm, as ISO 9283 tables are usually quoted); predicted figures beside the
        measured ones when a prediction was compared."""
        pred = self.result.get("predicted")
        pp = pred["positions"] if pred else {}
        head = f"{'position':>8} {'cycles':>6} {'AP_p (mm)':>10} {'RP_l (mm)':>10}"
        out = [head + (f" {'predicted AP_p mean / 95 % (mm)':>32} {'RP_l (mm)':>10}" if pred else "")]
        for k, f in self.result["positions"].items():
            line = f"{k:>8} {f['n_cycles']:>6} {f['AP_p'] * 1e3:>10.4f} {f['RP_l'] * 1e3:>10.4f}"
            if k in pp:
                g = pp[k]
                line += f" {g['AP_p'] * 1e3:>21.4f} / {g['AP_p_95'] * 1e3:<8.4f} {g['RP_l'] * 1e3:>10.4f}"
            out.append(line)
        d = self.result["distance"]
        if d is not None:
            line = (f"distance P{d['pair'][0]}-P{d['pair'][1]} ({d['n_cycles']} cycles): AD_p {d['AD_p'] * 1e3:.4f} mm, "
                    f"RD_p {d['RD_p'] * 1e3:.4f} mm")
            pd = pred.get("distance") if pred else None
            if pd is not None and pd.get("pair") == d["pair"]:
                line += (f"; predicted |AD_p| mean {pd['AD_p'] * 1e3:.4f} mm (95 % {pd['AD_p_95'] * 1e3:.4f} mm), "
                         f"RD_p {pd['RD_p'] * 1e3:.4f} mm")
            out.append(line)
        if pred:
            out.append(f"predicted figures from {pred['path']}")
        out.append(f"ISO 9283 figures (SI: m, rad) -> {self.path}" + (f"; report -> {self.report}" if self.report else ""))
        return out


def _pair_for(measured, pair: tuple[int, int] | None, notes: list) -> tuple[int, int] | None:
    have = set(measured.labels())
    if pair is not None:
        for k in pair:
            if k not in have:
                raise DataError(f"--distance {pair[0]},{pair[1]}: position {k} is not measured in {measured.source} "
                                f"(positions {', '.join(map(str, sorted(have)))})")
        chosen = pair
    elif set(ISO.DEFAULT_PAIR) <= have:
        chosen = ISO.DEFAULT_PAIR
    else:
        notes.append(f"no distance characteristics: positions {ISO.DEFAULT_PAIR[0]} and {ISO.DEFAULT_PAIR[1]} are not "
                     "both measured (--distance A,B for another pair)")
        return None
    a, b = chosen
    common = np.intersect1d(measured.cycle[measured.position == a], measured.cycle[measured.position == b])
    if len(common) < 2:
        raise DataError(f"{measured.source}: positions {a} and {b} share {len(common)} cycle"
                        f"{'s' if len(common) != 1 else ''}; the distance repeatability needs at least 2")
    return chosen


def _prediction(given: str | None, commanded_path: str, out: str) -> tuple[Path | None, bool]:
    """``(the prediction file to compare, whether it was given)``: ``given``, else ``<CMD stem>.json`` when it
    is a prediction file (its ``format``) other than ``out``, else None."""
    from iwr_calib.metrology.iso_files import is_prediction_file, prediction_path

    if given is not None:
        if not str(given).strip():
            raise UserError("--predicted: empty path")
        return Path(given), True
    auto = prediction_path(commanded_path)
    if auto.resolve() != Path(out).resolve() and is_prediction_file(auto):
        return auto, False
    return None, False


def _predicted_block(path: Path | None, explicit: bool, cmd, notes: list) -> dict | None:
    """ISO.json's ``predicted``: the prediction's figures (checked against CMD.csv), or None (a found file that
    predicts another plan, or is no prediction, is left out with a warning and a note)."""
    from iwr_calib.errors import InputError
    from iwr_calib.files import file_sha256
    from iwr_calib.messages import warn
    from iwr_calib.metrology.iso_files import read_prediction

    if path is None:
        return None
    try:
        d = read_prediction(path, cmd)
    except InputError as err:
        if explicit:
            raise
        notes.append(f"{path} beside the commanded file was not compared: {err}")
        warn(f"{err}; not compared (give --predicted PLAN.json for another file)")
        return None
    return {"path": str(path), "sha256": file_sha256(path), "positions": d["positions"],
            "distance": d.get("distance"), "orientation": bool(d.get("orientation")),
            "assumptions": d.get("assumptions"), "notes": d.get("notes", [])}


def iso9283_file(measured_path: str, commanded_path: str, out: str, *, distance: str | tuple | None = None,
                 units: str = "si", report: str | bool | None = None, force: bool = False,
                 predicted: str | None = None) -> IsoRun:
    """ISO.json (and with ``report`` the HTML page) from MEASURED.csv and CMD.csv.

    ``distance``: ``"A,B"`` or ``(A, B)`` (default P2-P4 when both are measured); ``units``: ``si`` or
    ``mm-deg`` (positions in mm); ``report``: True for ``<ISO stem>_report.html``, or a path;
    ``predicted``: the plan's predicted figures (PLAN.json), default ``<CMD stem>.json`` when it exists
    (module docstring).
    """
    from iwr_calib.files import atomic_write_text, check_output_path, file_sha256
    from iwr_calib.messages import logger, warn
    from iwr_calib.metrology.iso_files import read_commanded, read_measured

    pair = parse_pair(distance) if isinstance(distance, str) or distance is None else tuple(distance)
    pred_path, explicit = _prediction(predicted, commanded_path, out)
    inputs = [measured_path, commanded_path] + ([str(pred_path)] if pred_path is not None else [])
    check_output_path(out, inputs=inputs, force=force)
    report_path = None
    if report:
        report_path = default_report_path(out) if report is True else Path(str(report))
        if Path(report_path).resolve() == Path(out).resolve():
            raise UserError(f"--report {report_path}: the same file as --out")
        check_output_path(report_path, inputs=inputs, force=force)
    cmd = read_commanded(commanded_path, units=units)
    meas = read_measured(measured_path, cmd, units=units)
    notes: list[str] = []
    orient = meas.has_orientation and cmd.has_orientation
    if meas.has_orientation and not cmd.has_orientation:
        notes.append(f"{commanded_path} has no qx,qy,qz,qw: orientation figures left out")
        warn(f"{commanded_path}: no commanded orientation (qx,qy,qz,qw): the orientation figures are left out")
    few = [k for k in meas.labels() if np.count_nonzero(meas.position == k) < ISO.ISO_CYCLES]
    if few:
        notes.append(f"positions {', '.join(map(str, few))} have fewer than the {ISO.ISO_CYCLES} cycles ISO 9283 asks for")
        logger.info(f"{measured_path}: {notes[-1]}")
    chosen = _pair_for(meas, pair, notes)
    commanded = {int(k): (cmd.p[i], cmd.R[i] if orient and cmd.R is not None else None)
                 for i, k in enumerate(cmd.position.tolist())}
    attained = {}
    for k in meas.labels():
        sel = np.flatnonzero(meas.position == k)
        attained[k] = (meas.cycle[sel], meas.p[sel], meas.R[sel] if orient and meas.R is not None else None)
    figures = ISO.iso9283(commanded, attained, chosen)
    prediction = _predicted_block(pred_path, explicit, cmd, notes)
    result = {"standard": "ISO 9283 pose and distance characteristics", "units": {"length": "m", "angle": "rad"},
              "measured": {"path": str(measured_path), "sha256": file_sha256(measured_path)},
              "commanded": {"path": str(commanded_path), "sha256": file_sha256(commanded_path)},
              "orientation": bool(orient),
              "orientation_convention": ISO.ORIENTATION_CONVENTION if orient else None,
              "positions": figures["positions"], "distance": figures["distance"], "predicted": prediction,
              "notes": notes}
    path = atomic_write_text(out, json.dumps(result, indent=2) + "\n", force=force, inputs=inputs)
    run = IsoRun(result=result, path=Path(path), report=None, measured=meas, commanded=cmd)
    if report_path is not None:
        from iwr_calib.present.iso_report import write_iso_report

        run.report = write_iso_report(run, report_path, force=force, inputs=inputs)
    return run
