"""``iwr-calib iso9283``: ISO 9283 pose and distance characteristics of a test (MEASURED.csv against CMD.csv),
or with ``--plan`` the five test positions and the readings that reach them (any robot family), and with
``--repeatability`` their figures predicted before any measurement."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("iso9283", help="ISO 9283 pose accuracy/repeatability and distance figures of a test, or "
                       "(--plan) its five test positions")
    add_common(s, tip=True)
    s.add_argument("input", nargs="?", help="MEASURED.csv: cycle,position,x,y,z[,qx,qy,qz,qw] per attained pose (in M)")
    s.add_argument("--commanded", metavar="CMD.csv", help="the commanded positions: position,x,y,z[,qx,qy,qz,qw] "
                   "(the --plan file)")
    s.add_argument("--out", required=True, help="ISO.json (figures in m and rad); with --plan: CMD.csv (position, "
                   "x,y,z,qx,qy,qz,qw in M, then the readings: q1..q4, l1..l6 for the IWR, the joints of a serial "
                   "robot)")
    s.add_argument("--distance", metavar="A,B", help="the pair of positions of the distance figures (default 2,4)")
    s.add_argument("--report", nargs="?", const=True, default=None, metavar="HTML",
                   help="also write a self-contained HTML page (positions, scatter, figures): default "
                        "<ISO stem>_report.html")
    s.add_argument("--plan", action="store_true", help="write the five ISO 9283 test positions (P1 the centre of a "
                   "cube in the workspace, P2..P5 on its diagonal plane) and their readings to --out")
    s.add_argument("--predicted", metavar="PLAN.json", help="the plan's predicted figures to compare with the "
                   "measured ones (default: <CMD stem>.json beside CMD.csv when it predicts CMD.csv's positions)")
    s.add_argument("--calibration", help="with --plan: CAL.json (default: the nominal robot)")
    s.add_argument("--repeatability", metavar="SIGMA[,SIGMA_ROT]", help="with --plan and --calibration: predict the "
                   "figures before any measurement into <CMD stem>.json; SIGMA the per-axis standard deviation of "
                   "repeated positions (m), SIGMA_ROT of orientations (rad)")
    s.add_argument("--side", type=float, metavar="S", help="with --plan: the cube's side in m (default: the largest "
                   "cube that fits, to 1 cm)")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.errors import UserError
    from iwr_calib.jobs.iso9283 import iso9283_file, iso9283_plan_file

    if args.plan:
        given = [o for o, v in (("MEASURED.csv", args.input), ("--commanded", args.commanded),
                                ("--distance", args.distance), ("--report", args.report),
                                ("--predicted", args.predicted)) if v is not None]
        if given:
            raise UserError(f"iso9283 --plan: {', '.join(given)} belong to the analysis of a test, not to the plan")
        from iwr_calib.family.registry import resolve

        lines = iso9283_plan_file(out_path(args.out), calibration=args.calibration, robot=args.robot, tip=args.tip,
                                  side=args.side, repeatability=args.repeatability, force=args.force,
                                  family=resolve(args.robot, args.calibration)).lines()
    else:
        if args.input is None or args.commanded is None:
            raise UserError("iso9283: give MEASURED.csv and --commanded CMD.csv (or --plan to write the test positions)")
        given = [o for o, v in (("--calibration", args.calibration), ("--side", args.side), ("--robot", args.robot),
                                ("--tip", args.tip), ("--repeatability", args.repeatability)) if v is not None]
        if given:
            raise UserError(f"iso9283: {', '.join(given)} only with --plan")
        lines = iso9283_file(args.input, args.commanded, out_path(args.out), distance=args.distance, units=args.units,
                             report=args.report, force=args.force, predicted=args.predicted).lines()
    for line in lines:
        print(line)
    return 0
