"""``iwr-calib validate``: before/after accuracy on measurements."""

from __future__ import annotations

from iwr_calib.cli.common import add_common


def add(sub) -> None:
    s = sub.add_parser("validate", help="before/after accuracy on measurements")
    add_common(s, force=False, tip=True)
    s.add_argument("data")
    s.add_argument("--calibration")
    s.add_argument("--json", action="store_true")
    s.add_argument("--station", metavar="S", help="the file was measured from tracker station S of a multi-station "
                   "calibration (its rows in that station's frame)")
    s.set_defaults(func=run)


def run(args) -> int:
    import json

    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.validate import validate_file
    from iwr_calib.present.tables import format_before_after, format_targets

    family = resolve(args.robot, args.calibration)
    res = validate_file(args.data, args.calibration, robot=args.robot, units=args.units, tip=args.tip, family=family,
                        station=args.station)
    if args.json:
        print(json.dumps({k: res[k] for k in ("before", "after", "unclosed_rows", "coverage")}, indent=1))
    else:
        print(f"validation on {res['n_poses']} poses of {args.data} (before: nominal '{res['robot']}' with the "
              "base registered)")
        print(format_before_after(res, family=res["family"]))
        per = (res["after"] or res["before"]).get("targets")
        if per:
            print(format_targets(res))
        cov = res.get("coverage")
        if cov and cov["n"]:
            print(f"predicted uncertainty: {100 * cov['inside_95']:.1f} % of {cov['n']} held-out errors inside the 95 % "
                  f"ellipsoid (mean squared Mahalanobis distance {cov['mean_mahalanobis2']:.2f}; 3 when right), "
                  "measurement noise included")
    return 0
