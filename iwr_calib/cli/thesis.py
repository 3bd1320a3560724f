"""``iwr-calib thesis``: the thesis' tables side by side with ours (thesis value, ours, difference, reason)."""

from __future__ import annotations

from iwr_calib.cli.common import count


def add(sub) -> None:
    s = sub.add_parser("thesis", help="the thesis' tables 1-15 side by side with ours (values, differences, reasons)")
    s.add_argument("--json", action="store_true", help="print JSON (rows, Table 9 in both definitions, quoted numbers)")
    s.add_argument("--seed", type=count(0, "seed"), default=0)
    s.add_argument("--quick", action="store_true", help="skip the slow extras (figures); the numbers are the same")
    s.add_argument("--out", default="out/thesis", help="directory of the figure PNGs (figure11.png, figure18.png)")
    s.add_argument("--force", action="store_true", help="overwrite existing figures")
    s.set_defaults(func=run)


def run(args) -> int:
    import json

    from iwr_calib.cli.common import out_path
    from iwr_calib.thesis.tables import format_tables, thesis_tables

    res = thesis_tables(seed=args.seed, quick=args.quick, out_dir=None if args.quick else out_path(args.out),
                        force=args.force)
    if args.json:
        from iwr_calib.files import json_ready

        print(json.dumps(json_ready(res), indent=1))
    else:
        print(format_tables(res))
    return 0
