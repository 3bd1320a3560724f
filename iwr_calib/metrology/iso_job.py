"""The ``iwr-calib iso9283`` jobs: the figures of a test (ISO.json, and a report page) and the test plan.

* :func:`iso9283_file`: MEASURED.csv + CMD.csv (:mod:`iwr_calib.metrology.iso_files`) -> ISO.json
  (:func:`iwr_calib.metrology.iso9283.iso9283`), and with ``report`` a self-contained HTML page
  (:mod:`iwr_calib.present.iso_report`; default ``<ISO stem>_report.html`` next to ISO.json);
* :func:`iso9283_plan_file`: the five test positions and their readings -> CMD.csv
  (:mod:`iwr_calib.metrology.iso_plan`), columns ``position, x, y, z, qx, qy, qz, qw, q1..q4, l1..l6``.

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
from iwr_calib.metrology.iso_plan import IsoPlan

__all__ = ["iso9283_file", "iso9283_plan_file", "parse_pair", "IsoRun", "IsoPlanRun", "PLAN_COLUMNS"]

#: Columns of the plan (a contract).
PLAN_COLUMNS = ("position", "x", "y", "z", "qx", "qy", "qz", "qw") + tuple(f"q{k}" for k in range(1, 5)) + \
    tuple(f"l{k}" for k in range(1, 7))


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
        """The command line's summary (mm, as ISO 9283 tables are usually quoted)."""
        out = [f"{'position':>8} {'cycles':>6} {'AP_p (mm)':>10} {'RP_l (mm)':>10}"]
        for k, f in self.result["positions"].items():
            out.append(f"{k:>8} {f['n_cycles']:>6} {f['AP_p'] * 1e3:>10.4f} {f['RP_l'] * 1e3:>10.4f}")
        d = self.result["distance"]
        if d is not None:
            out.append(f"distance P{d['pair'][0]}-P{d['pair'][1]} ({d['n_cycles']} cycles): AD_p {d['AD_p'] * 1e3:.4f} mm, "
                       f"RD_p {d['RD_p'] * 1e3:.4f} mm")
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


def iso9283_file(measured_path: str, commanded_path: str, out: str, *, distance: str | tuple | None = None,
                 units: str = "si", report: str | bool | None = None, force: bool = False) -> IsoRun:
    """ISO.json (and with ``report`` the HTML page) from MEASURED.csv and CMD.csv.

    ``distance``: ``"A,B"`` or ``(A, B)`` (default P2-P4 when both are measured); ``units``: ``si`` or
    ``mm-deg`` (positions in mm); ``report``: True for ``<ISO stem>_report.html``, or a path.
    """
    from iwr_calib.files import atomic_write_text, check_output_path, file_sha256
    from iwr_calib.messages import logger, warn
    from iwr_calib.metrology.iso_files import read_commanded, read_measured

    pair = parse_pair(distance) if isinstance(distance, str) or distance is None else tuple(distance)
    inputs = [measured_path, commanded_path]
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
    result = {"standard": "ISO 9283 pose and distance characteristics", "units": {"length": "m", "angle": "rad"},
              "measured": {"path": str(measured_path), "sha256": file_sha256(measured_path)},
              "commanded": {"path": str(commanded_path), "sha256": file_sha256(commanded_path)},
              "orientation": bool(orient),
              "orientation_convention": ISO.ORIENTATION_CONVENTION if orient else None,
              "positions": figures["positions"], "distance": figures["distance"], "notes": notes}
    path = atomic_write_text(out, json.dumps(result, indent=2) + "\n", force=force, inputs=inputs)
    run = IsoRun(result=result, path=Path(path), report=None, measured=meas, commanded=cmd)
    if report_path is not None:
        from iwr_calib.present.iso_report import write_iso_report

        run.report = write_iso_report(run, report_path, force=force, inputs=inputs)
    return run


# ----------------------------------------------------------------------------- the plan
@dataclass
class IsoPlanRun:
    """What :func:`iso9283_plan_file` did: the plan and the CMD.csv written."""

    plan: IsoPlan
    path: Path
    robot: str

    def lines(self) -> list[str]:
        plan = self.plan
        how = "the largest that fits" if plan.searched else "as given"
        c = plan.centre
        return [f"ISO 9283 test positions for {self.robot}: cube of side {plan.side:g} m ({how}) centred at "
                f"({c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}) m; P1 centre, P2..P5 on its diagonal plane at 10 % of the "
                f"diagonal from the corners; readings SI -> {self.path}"]


def write_plan(path, plan, reading_columns: tuple[str, ...], *, force: bool, inputs) -> Path:
    """CMD.csv: ``position, x, y, z, qx, qy, qz, qw`` and the readings (exact float text)."""
    from iwr_calib.files import atomic_write_text
    from iwr_calib.measure.csv_table import column_cells, write_rows
    from iwr_calib.model import se3

    T = plan.poses
    values = np.column_stack([T[:, :3, 3], se3.matrix_to_quat(T[:, :3, :3]), plan.readings])
    cells = [column_cells(np.arange(1, len(T) + 1))] + [column_cells(values[:, j]) for j in range(values.shape[1])]
    columns = ["position", "x", "y", "z", "qx", "qy", "qz", "qw"] + list(reading_columns)
    return atomic_write_text(path, write_rows(columns, cells, plain=True), force=force, inputs=inputs)


def iso9283_plan_file(out: str, *, calibration: str | None = None, robot: str | None = None,
                      side: float | None = None, force: bool = False) -> IsoPlanRun:
    """CMD.csv with the five ISO 9283 test positions (in M) of the calibrated (or nominal) IWR and their
    readings; ``side`` (m) default the largest cube that fits (:mod:`iwr_calib.metrology.iso_plan`)."""
    from iwr_calib.calibrate.pipeline import input_files, load_calibration_file, robot_for
    from iwr_calib.files import check_output_path
    from iwr_calib.metrology.iso_plan import iso_plan, iwr_centre, iwr_reach
    from iwr_calib.serial.family import robot_family

    if robot_family(robot, calibration) == "serial":
        raise UserError("iso9283 --plan: serial robots are not supported yet (the IWR only); iso9283 MEASURED.csv "
                        "--commanded CMD.csv works for any robot")
    if side is not None and not (np.isfinite(side) and side > 0):
        raise UserError(f"--side {side!r}: the cube's side must be a positive length in m")
    cal = load_calibration_file(calibration)
    rob = robot_for(robot, cal)
    inputs = input_files(rob, calibration)
    check_output_path(out, inputs=inputs, force=force)
    geom = cal.geometry if cal is not None else rob.geometry
    plan = iso_plan(iwr_reach(geom, rob.ranges), iwr_centre(geom, rob.ranges), side)
    path = write_plan(out, plan, PLAN_COLUMNS[8:], force=force, inputs=inputs)
    return IsoPlanRun(plan=plan, path=Path(path), robot=rob.name)
