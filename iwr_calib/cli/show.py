"""``iwr-calib show``: an HTML (meshcat) view of the robot."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("show", help="write an HTML (meshcat) view of the robot")
    add_common(s, units=False, tip=True)
    s.add_argument("--out", default="robot.html")
    s.add_argument("--readings", help="comma-separated, SI (m, rad): the IWR's q1..q4,l1..l6 (default home), a serial "
                                      "robot's moving joints in URDF order (default zeros)")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.show import show_robot_file

    shown = show_robot_file(args.robot, args.readings, out_path(args.out), force=args.force, tip=args.tip,
                            family=resolve(args.robot))
    print("\n".join(shown.lines()))
    return 0
