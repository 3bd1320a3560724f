"""``iwr-calib predict``: forward kinematics of readings (exit 3 when some rows cannot be closed)."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("predict", help="forward kinematics of readings")
    add_common(s, tip=True)
    s.add_argument("input")
    s.add_argument("--out", required=True)
    s.add_argument("--calibration")
    s.add_argument("--uncertainty", action="store_true",
                   help="add each prediction's covariance from the calibration's (cov_xx..cov_zz of the tool, m^2; "
                        "_k per target; covr_.. of the rotation, rad^2)")
    s.add_argument("--station", metavar="S", help="poses in the frame of tracker station S of a multi-station "
                   "calibration (default: in M)")
    s.add_argument("--joints", action="store_true",
                   help="add the 15 passive joint columns of the exported URDF/MJCF (rad), named as its joints")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.predict import predict_file

    pred = predict_file(args.input, out_path(args.out), calibration=args.calibration, robot=args.robot,
                        units=args.units, force=args.force, joints=args.joints, tip=args.tip,
                        family=resolve(args.robot, args.calibration), station=args.station,
                        uncertainty=args.uncertainty)
    print(f"predicted {pred.n - pred.n_failed} of {pred.n} tool poses (SI: m, quaternion xyzw) -> {pred.path}")
    return 3 if pred.n_failed else 0
