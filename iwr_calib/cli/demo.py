"""``iwr-calib demo``: simulate, calibrate and validate the thesis' POE experiment (Table 9)."""

from __future__ import annotations

import argparse

from iwr_calib.cli.common import count


def add(sub) -> None:
    s = sub.add_parser("demo", help="simulate, calibrate and validate the thesis' POE experiment")
    s.add_argument("--out", default="out")
    s.add_argument("--seed", type=count(0, "seed"), default=0)
    s.add_argument("--force", action="store_true", help="overwrite existing outputs")
    s.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)
    s.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path, require

    require("thesis.demo", "the demo command")
    from iwr_calib.thesis.demo import run_demo

    return run_demo(out_dir=out_path(args.out), seed=args.seed, force=args.force, quick=args.quick)
