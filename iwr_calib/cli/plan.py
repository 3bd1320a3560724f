"""``iwr-calib plan``: choose the configurations to measure and predict the accuracy they give."""

from __future__ import annotations

from iwr_calib.cli.common import add_common, count, out_path


def _positive(text: str) -> float:
    import argparse

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 1:
        raise argparse.ArgumentTypeError(f"{v:g} must be above 1")
    return v


def add(sub) -> None:
    from iwr_calib.plan.region import REGION_HELP

    s = sub.add_parser("plan", help="choose the configurations to measure (optimal experimental design)",
                       description="Choose N configurations (q1..q4, l1..l6 of the IWR, or the moving joints of a "
                                   "serial robot) to measure for a calibration, and predict the held-out accuracy of "
                                   "the plan and of random sets; writes OUT, OUT's .json, <stem>_curve.csv and "
                                   "<stem>_curve.png (and <stem>_view.html with --view, <stem>_report.html with "
                                   "--report).")
    add_common(s, tip=True)
    s.add_argument("--poses", type=count(1, "number of poses"), required=True, help="number of new poses N")
    s.add_argument("--out", type=out_path, required=True, help="the plan CSV (q1..q4, l1..l6, or the serial robot's joint names; SI)")
    s.add_argument("--criterion", choices=("d", "a", "e", "o1", "i"), default="d",
                   help="d: D-optimal (default), a: A-optimal, e: E-optimal, o1: observability index O1, "
                        "i: the predicted held-out error itself")
    s.add_argument("--candidates", type=count(10, "number of candidates"), default=2000,
                   help="candidate configurations sampled (default 2000)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--fixed", default=None, help="measurement CSV whose configurations stay in the plan")
    s.add_argument("--exclude", default=None, help=f"limit the planned readings: {REGION_HELP}")
    s.add_argument("--model", default=None,
                   help="error model: full (default), dh54, dh36, poe60 (IWR); full or offsets (serial robots)")
    s.add_argument("--position-only", action="store_true", help="plan for measured positions (no orientation)")
    s.add_argument("--noise", default="laser-tracker",
                   help="measurement noise: laser-tracker, or SIGMA[,SIGMA_ROT[,SIGMA_LEG]] (m, rad, m); "
                        "legs (IWR) are noise-free unless SIGMA_LEG is given")
    s.add_argument("--targets", default=None,
                   help="targets YAML: plan for measuring these reflectors/probes on the platform (serial robots: "
                        "on the tip frame), as calibrate --targets")
    s.add_argument("--max-condition", type=_positive, default=None,
                   help="IWR: largest condition number of the hexapod leg Jacobian (default 20)")
    s.add_argument("--loads", default=None, metavar="LOADS.csv",
                   help="a CSV of the loads you can apply (columns fx,fy,fz,mx,my,mz: N, N m on the tool (tip) frame, "
                        "moment about its origin; one load per row, a row of zeros = no load): plan (configuration, "
                        "load) pairs so that the joint stiffnesses become identifiable; OUT gets the fx..mz columns")
    s.add_argument("--stiffness", choices=("all", "carriage", "legs", "none"), default=None,
                   help="with --loads: which joint stiffnesses the plan makes identifiable, as calibrate --stiffness "
                        "(default all; serial robots: all or none)")
    s.add_argument("--curve-points", type=count(0, "number of points"), default=8,
                   help="plan sizes on the accuracy curve (default 8; 0: the plan's size only)")
    s.add_argument("--view", action="store_true",
                   help="also write <stem>_view.html: planned and random tool poses in 3-D (meshcat, offline)")
    s.add_argument("--report", nargs="?", const=True, default=None, metavar="HTML",
                   help="also write a self-contained HTML report of the plan (summary, accuracy curve, 3-D scene "
                        "of planned vs random poses): HTML, default <stem>_report.html")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.plan import plan_file
    from iwr_calib.measure.dataset import parse_noise

    family = resolve(args.robot)
    noise = parse_noise(args.noise, allow_none=False)
    assert noise is not None   # allow_none=False
    parts = [p for p in args.noise.split(",")] if args.noise != "laser-tracker" else []
    leg_noise = float(parts[2]) if len(parts) == 3 else 0.0
    res, paths = plan_file(args.out, args.poses, robot=args.robot, criterion=args.criterion,
                           candidates=args.candidates, seed=args.seed, fixed=args.fixed, exclude=args.exclude,
                           model=args.model, position_only=args.position_only, noise=noise, leg_noise=leg_noise,
                           targets=args.targets, units=args.units, curve_points=args.curve_points,
                           max_condition=args.max_condition, view=args.view, report=args.report, tip=args.tip,
                           force=args.force, family=family, loads=args.loads, stiffness=args.stiffness)
    for line in res.lines():
        print(line)
    for p in paths.values():
        print(f"wrote {p}")
    return 0
