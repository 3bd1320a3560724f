"""``iwr-calib compensate``: the commands that put the (calibrated) robot at desired tool poses
(the IWR, or a serial robot by inverse kinematics; exit 3 when some rows cannot be reached; the
others are written)."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("compensate", help="commands (IWR: q1..q4,l1..l6; serial robots: the joints) that reach "
                       "desired tool poses")
    add_common(s, tip=True)
    s.add_argument("input", help="POSES.csv: desired pose x,y,z,qx,qy,qz,qw in M per row [, q1..q4] (serial "
                   "robots: the tip's pose or position x,y,z[,qx..qw], or target k's xk,yk,zk[,qxk..qwk])")
    s.add_argument("--out", required=True, help="COMMANDS.csv: readings q1..q4,l1..l6 (serial robots: one column "
                   "per moving joint), SI, per reachable row")
    s.add_argument("--calibration", help="CAL.json (default: the nominal robot)")
    s.add_argument("--keep", metavar="Q,..", help="carriage joints held at the file's values (e.g. q1,q3); "
                   "the others are chosen (default: all four given in the file are used, else all are chosen)")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.compensate import compensate_file

    run_ = compensate_file(args.input, out_path(args.out), calibration=args.calibration, robot=args.robot,
                           units=args.units, keep=args.keep, force=args.force, tip=args.tip,
                           family=resolve(args.robot, args.calibration))
    print(run_.line())
    return 3 if run_.n_unreachable else 0
