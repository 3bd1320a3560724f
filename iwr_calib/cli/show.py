"""``iwr-calib show``: an HTML (meshcat) view of the robot."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("show", help="write an HTML (meshcat) view of the robot")
    add_common(s, units=False)
    s.add_argument("--out", default="robot.html")
    s.add_argument("--readings", help="q1..q4,l1..l6 comma-separated (m, rad); default home")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.errors import ConfigError
    from iwr_calib.family.registry import resolve
    from iwr_calib.present.show import show_readings

    family = resolve(args.robot)
    if family.name != "iwr":
        raise ConfigError(f"show --robot {args.robot}: the view of readings (q1..q4, l1..l6) is the IWR's; a "
                          f"{family.name} robot is drawn in the 3-D view of 'iwr-calib report'")

    shown = show_readings(args.robot, args.readings, out_path(args.out), force=args.force)
    print("\n".join(shown.lines()))
    return 0
