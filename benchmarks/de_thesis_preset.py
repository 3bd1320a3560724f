"""The thesis' own DE preset, timed here (issue 19 item 3): generations and seconds against its hours.

``DEOptions.thesis()`` (rand-to-best/1 of Storn's code = scipy's ``currenttobest1bin``, F 0.75,
CR 0.95, NP 600, the +/-0.5 box in the thesis' units, the stop SS < 1e-23 mm^2) with a wall-time
budget, on the thesis' Ch. 4.3 problem: 25 noise-free poses, the Table 7/8 preset errors, model
``poe60``, seed 0.  SS is the thesis' sum of squared leg residuals (Eqs. 30/36) in mm^2.

Writes ``benchmarks/de_thesis_preset.json`` (tracked; README and docs/thesis.md quote it, checked by
``tests/test_benchmark_quotes.py``).  Run:  ``.venv/bin/python benchmarks/de_thesis_preset.py [--seconds 120]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "benchmarks" / "de_thesis_preset.json"

from iwr_calib import load_robot  # noqa: E402
from iwr_calib.calibrate.de import DEOptions  # noqa: E402
from iwr_calib.calibrate.identify import calibrate  # noqa: E402
from iwr_calib.iwr.simulation import simulate  # noqa: E402

#: Generations at which SS is reported (and the last one).
MARKS = (1, 100, 1000)


def run(seconds: float) -> dict:
    robot = load_robot("iwr")
    ex = simulate(robot, model="poe60", errors="thesis", n_identification=25, n_validation=0, noise=None, seed=0)
    opts = dataclasses.replace(DEOptions.thesis(), max_seconds=seconds)
    history: list[dict] = []

    def progress(gen, _max, f):
        history.append({"generation": gen, "cost": f, "seconds": time.perf_counter() - t0})

    t0 = time.perf_counter()
    cal = calibrate(robot, ex.identification, model="poe60", method="de", de=opts, progress=progress,
                    reject_outliers=False)
    wall = time.perf_counter() - t0
    scale_mm2 = cal.noise.leg ** 2 * 1e6             # weighted cost (legs / sigma_leg) -> SS in mm^2
    ss = {str(h["generation"]): h["cost"] * scale_mm2 for h in history if h["generation"] in MARKS}
    last = history[-1]
    return {"problem": "poe60, 25 noise-free poses, Table 7/8 preset errors, seed 0",
            "options": "DEOptions.thesis(): currenttobest1bin, F 0.75, CR 0.95, NP 600, bound thesis, stop SS < 1e-23 mm^2",
            "budget_s": seconds, "generations": last["generation"], "seconds": round(wall, 1),
            "ms_per_generation": round(1e3 * last["seconds"] / last["generation"], 1),
            "ss_mm2": {**ss, str(last["generation"]): last["cost"] * scale_mm2},
            "reached_stop": bool(last["cost"] * scale_mm2 < 1e-23),
            "load_average": os.getloadavg(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                     capture_output=True, text=True).stdout.strip()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="wall-time budget (default 120 s)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    res = run(args.seconds)
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
