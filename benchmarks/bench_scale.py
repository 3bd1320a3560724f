"""Calibration at scale (issue 16): 1k, 10k, 100k simulated poses, full model, LM with outlier test.

Each size runs in its own process so that the peak resident memory (``ru_maxrss``, simulation
included) is that size's.  Prints one row per size; ``--sizes`` to choose.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
from iwr_calib.calibrate import identify as I
from iwr_calib.calibrate.validate import before_after
from iwr_calib.measure import simulate as S
from iwr_calib.model.robot import load_robot
n = int(sys.argv[1])
robot = load_robot("iwr")
ex = S.simulate(robot, model="full", errors="random", n_identification=n, n_validation=20, seed=1)
t0 = time.perf_counter()
cal = I.calibrate(robot, ex.identification, model="full")
dt = time.perf_counter() - t0
ba = before_after(robot.geometry, cal.geometry, ex.validation, reference=ex.validation_truth)
print(json.dumps({"poses": n, "residuals": 6 * n, "calibrate_s": dt, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "rank": cal.identifiability.rank, "held_out_um": ba["after"]["pos_rms_m"] * 1e6}))
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,10000,100000")
    args = ap.parse_args()
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS="1")
    print("| poses | residuals | calibrate (s) | peak memory (MB) | rank | held-out (um) |")
    print("|---|---|---|---|---|---|")
    for n in args.sizes.split(","):
        out = subprocess.run([sys.executable, "-c", CHILD, n], capture_output=True, text=True, env=env, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"| {r['poses']} | {r['residuals']} | {r['calibrate_s']:.1f} | {r['peak_mb']:.0f} | {r['rank']} | "
              f"{r['held_out_um']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
