"""``iwr-calib identifiability``: rank, identifiable parameters and lost directions of data."""

from __future__ import annotations

from iwr_calib.cli.common import MODELS, add_common


def add(sub) -> None:
    s = sub.add_parser("identifiability", help="rank, identifiable parameters and lost directions")
    add_common(s, force=False, tip=True)
    s.add_argument("data")
    s.add_argument("--targets", help="YAML of the measured targets (reflectors, probes) on the platform")
    s.add_argument("--model", default=None, help="error model (default: the family's, full): " + ", ".join(MODELS))
    s.add_argument("--objective", choices=("auto", "inverse", "forward"), default="auto")
    s.add_argument("--noise", default="laser-tracker")
    s.add_argument("--json", action="store_true")
    s.add_argument("--singular-values", action="store_true", help="include singular values in --json output")
    s.set_defaults(func=run)


def run(args) -> int:
    import json

    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.identifiability import identifiability_file
    from iwr_calib.measure.dataset import parse_noise

    noise = parse_noise(args.noise, allow_none=False, tracker=True)
    assert noise is not None   # allow_none=False
    ident, d = identifiability_file(args.data, robot=args.robot, units=args.units, model=args.model,
                                    objective=args.objective, noise=noise,
                                    targets=args.targets, tip=args.tip, family=resolve(args.robot))
    if args.json:
        if not args.singular_values:
            d.pop("singular_values", None)
        print(json.dumps(d, indent=1))
        return 0
    print(f"model {d['model']}, {d['objective']} objective, {d['n_poses']} poses: rank {ident.rank} of "
          f"{ident.n_parameters} (condition number {ident.condition_number:.3g})")
    if d["joints_never_moved"]:
        print(f"joints never moved in these data: {', '.join(d['joints_never_moved'])}")
    print("observability: " + ", ".join(f"{k} = {v:.3g}" for k, v in ident.observability.items()))
    if "stiffness" in d:
        s = d["stiffness"]
        print("stiffness: the loads determine " + (", ".join(s["determined"]) or "no joint's compliance")
              + (f"; not separable from the geometry: {', '.join(s['not_determined'])}" if s["not_determined"] else ""))
    if ident.dropped:
        print(f"{len(ident.dropped)} unidentifiable direction(s):")
        for s in ident.descriptions():
            print(f"  - {s}")
    return 0
