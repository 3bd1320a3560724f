"""``iwr-calib export``: a calibrated (or the nominal) robot as config YAML, URDF, loops file and MJCF."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("export", help="robot as config YAML, URDF, loops file and MJCF (MuJoCo), in frame M")
    add_common(s, units=False, tip=True)
    s.add_argument("calibration", nargs="?", help="CAL.json to export (or --nominal)")
    s.add_argument("--nominal", action="store_true", help="export the nominal robot of --robot (default iwr)")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--name", help="file name stem (default from the calibration or the config)")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.export import export_calibration

    family = resolve(args.robot if args.nominal else None, args.calibration)
    for path in export_calibration(args.calibration, out_path(args.out), name=args.name, force=args.force,
                                   nominal=args.nominal, robot=args.robot, tip=args.tip, family=family):
        print(f"wrote {path}")
    return 0
