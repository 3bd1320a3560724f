"""``iwr-calib compensate``: the commands that put the (calibrated) robot at desired tool poses
(exit 3 when some rows cannot be reached; the others are written)."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("compensate", help="commands q1..q4,l1..l6 that reach desired tool poses")
    add_common(s)
    s.add_argument("input", help="POSES.csv: desired pose x,y,z,qx,qy,qz,qw in M per row [, q1..q4]")
    s.add_argument("--out", required=True, help="COMMANDS.csv: readings q1..q4,l1..l6 (SI) per reachable row")
    s.add_argument("--calibration", help="CAL.json (default: the nominal robot)")
    s.add_argument("--keep", metavar="Q,..", help="carriage joints held at the file's values (e.g. q1,q3); "
                   "the others are chosen (default: all four given in the file are used, else all are chosen)")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.deploy.compensate import compensate_file

    run_ = compensate_file(args.input, out_path(args.out), calibration=args.calibration, robot=args.robot,
                           units=args.units, keep=args.keep, force=args.force)
    how = f"carriage {','.join(run_.chosen)} chosen" if run_.chosen else "carriage as given"
    print(f"compensated {run_.n - run_.n_unreachable} of {run_.n} {run_.target} poses ({how}; readings SI: m, rad) "
          f"-> {run_.path}")
    return 3 if run_.n_unreachable else 0
