"""``iwr-calib solidworks``: the thesis' Solidworks validation (Ch. 5.3) against Tables 13-15."""

from __future__ import annotations

import argparse


def add(sub) -> None:
    s = sub.add_parser("solidworks", help="reproduce the thesis' Solidworks validation (Ch. 5.3)")
    s.add_argument("--data", default=None, help="Solidworks CSV (default: the embedded data/solidworks_ch5.csv)")
    s.add_argument("--out", default="out/solidworks", help="output directory")
    s.add_argument("--model", choices=("full", "poe60"), default="full")
    s.add_argument("--json", action="store_true")
    s.add_argument("--force", action="store_true")
    s.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path, require

    require("thesis.solidworks", "the solidworks command")
    from iwr_calib.thesis.solidworks import run_solidworks

    return run_solidworks(data=args.data, out_dir=out_path(args.out), model=args.model, force=args.force,
                          as_json=args.json)
