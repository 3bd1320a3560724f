"""``iwr-calib export``: a calibrated robot as config YAML and URDF."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("export", help="calibrated robot as config YAML and URDF")
    add_common(s, robot=False, units=False)
    s.add_argument("calibration")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--name", help="file name stem (default from the calibration)")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.deploy.export import export_calibration

    for path in export_calibration(args.calibration, out_path(args.out), name=args.name, force=args.force):
        print(f"wrote {path}")
    return 0
