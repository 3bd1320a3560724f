"""``iwr-calib report``: an HTML report of a calibration."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("report", help="HTML report of a calibration")
    add_common(s, robot=False)
    s.add_argument("calibration")
    s.add_argument("--data", help="validation data CSV")
    s.add_argument("--out", required=True, help="output directory")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path, require

    require("present.report", "the report command")
    from iwr_calib.jobs.report import report_file

    out = report_file(args.calibration, data=args.data, out_dir=out_path(args.out), force=args.force,
                      units=args.units)
    print(f"wrote {out}")
    return 0
