"""Convert the thesis' Solidworks Tables 11-12 (transcribed, mm/deg) to ``solidworks_ch5.csv`` (SI).

Usage::

    python data/make_solidworks_csv.py /work/shared/data/thesis_solidworks_tables_11_12.csv \
        [-o data/solidworks_ch5.csv]

Input columns: pose, set, q1_mm, q2_mm, q3_deg, q4_deg, d1_mm..d6_mm, r1_mm..r6_mm, phi_rad,
theta_rad, psi_rad, x_mm, y_mm, z_mm (values as printed in the thesis).
Output columns: pose, set, q1..q4 (m, m, rad, rad), l1..l6 (m, Table 11's d1..d6 in the
thesis' numbering), r1..r6 (m), thesis_phi, thesis_theta, thesis_psi (rad, as printed),
thesis_x, thesis_y, thesis_z (m).  Millimetres are converted exactly in decimal (317.67 mm ->
0.31767 m); degrees with ``math.radians`` at full double precision.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from decimal import Decimal, InvalidOperation
from pathlib import Path

OUT_COLUMNS = (
    ["pose", "set", "q1", "q2", "q3", "q4"]
    + [f"l{i}" for i in range(1, 7)]
    + [f"r{i}" for i in range(1, 7)]
    + ["thesis_phi", "thesis_theta", "thesis_psi", "thesis_x", "thesis_y", "thesis_z"]
)
# output column -> (input column, conversion)
_MAP = (
    {"q1": ("q1_mm", "mm"), "q2": ("q2_mm", "mm"), "q3": ("q3_deg", "deg"), "q4": ("q4_deg", "deg")}
    | {f"l{i}": (f"d{i}_mm", "mm") for i in range(1, 7)}
    | {f"r{i}": (f"r{i}_mm", "mm") for i in range(1, 7)}
    | {"thesis_phi": ("phi_rad", "rad"), "thesis_theta": ("theta_rad", "rad"),
       "thesis_psi": ("psi_rad", "rad")}
    | {"thesis_x": ("x_mm", "mm"), "thesis_y": ("y_mm", "mm"), "thesis_z": ("z_mm", "mm")}
)
SETS = ("identification", "verification")


def _convert(text: str, unit: str) -> str:
    value = Decimal(text.strip())
    if not value.is_finite():
        raise InvalidOperation
    if unit == "mm":
        s = format((value / 1000).normalize(), "f")
    elif unit == "deg":
        s = repr(math.radians(float(value)))
    else:
        s = format(value.normalize(), "f")
    return "0" if float(s) == 0.0 else s


def convert(src: Path, dst: Path) -> int:
    """Write ``dst`` from ``src``; returns the number of poses.  Raises SystemExit on bad input."""
    with src.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        need = {"pose", "set"} | {c for c, _ in _MAP.values()}
        missing = need - set(reader.fieldnames or ())
        if missing:
            raise SystemExit(f"{src}: missing column(s) {', '.join(sorted(missing))}")
        out_rows = []
        for line, row in enumerate(reader, start=2):
            if row["set"] not in SETS:
                raise SystemExit(f"{src}:{line}: set must be one of {SETS}, got {row['set']!r}")
            out = {"pose": str(int(row["pose"])), "set": row["set"]}
            for col, (incol, unit) in _MAP.items():
                try:
                    out[col] = _convert(row[incol], unit)
                except (InvalidOperation, ValueError):
                    raise SystemExit(f"{src}:{line}: column {incol}: not a number: {row[incol]!r}") from None
            out_rows.append(out)
    with dst.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=OUT_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(out_rows)
    return len(out_rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", type=Path, help="thesis_solidworks_tables_11_12.csv (mm, deg)")
    ap.add_argument("-o", "--output", type=Path, default=Path(__file__).with_name("solidworks_ch5.csv"))
    args = ap.parse_args(argv)
    if args.source.resolve() == args.output.resolve():
        raise SystemExit("output would overwrite the source")
    n = convert(args.source, args.output)
    print(f"wrote {n} poses to {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
