"""Calibration at scale (issue 16): 1k, 10k, 100k simulated poses, full model, LM with outlier test.

Each size runs in its own process so that the peak resident memory (``ru_maxrss``, simulation
included) is that size's.  Prints one row per size; ``--sizes`` to choose.  Then ``predict`` as a
whole command (``iwr-calib predict DATA --out P.csv``, nominal robot) on a simulated file of each
``--predict-sizes`` poses: median CPU (user + sys of the child), wall and peak memory of
``--runs`` runs after a warm-up (``--predict-sizes ''`` skips it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
from iwr_calib.calibrate import identify as I
from iwr_calib.calibrate.validate import before_after
from iwr_calib.iwr import simulation as S
from iwr_calib.model.robot import load_robot
n = int(sys.argv[1])
robot = load_robot("iwr")
ex = S.simulate(robot, model="full", errors="random", n_identification=n, n_validation=20, seed=1)
t0, c0 = time.perf_counter(), time.process_time()
cal = I.calibrate(robot, ex.identification, model="full")
dt, cpu = time.perf_counter() - t0, time.process_time() - c0
ba = before_after(robot.geometry, cal.geometry, ex.validation, reference=ex.validation_truth)
print(json.dumps({"poses": n, "residuals": 6 * n, "calibrate_s": dt, "cpu_s": cpu, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "rank": cal.identifiability.rank, "held_out_um": ba["after"]["pos_rms_m"] * 1e6}))
"""


_TIMER = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
          "subprocess.run(sys.argv[1:], check=True, capture_output=True); w = time.perf_counter() - t; "
          "u = resource.getrusage(resource.RUSAGE_CHILDREN); "
          "print(u.ru_utime + u.ru_stime, w, u.ru_maxrss / 1024.0)")


def _child(argv: list[str], env: dict) -> tuple[float, float, float]:
    """(cpu s, wall s, peak MiB) of one run of ``argv``, measured by a fresh parent of its own."""
    out = subprocess.run([sys.executable, "-c", _TIMER, *argv], env=env, check=True, capture_output=True, text=True)
    cpu, wall, peak = map(float, out.stdout.split())
    return cpu, wall, peak


def predict_rows(sizes: list[int], runs: int, env: dict) -> None:
    """The ``predict`` table: whole processes, medians of ``runs`` after a warm-up."""
    cli = [sys.executable, "-m", "iwr_calib"]
    print("\n| predict, poses | file (MB) | cpu (s) | wall (s) | peak memory (MB) | load average |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            sim = Path(tmp) / f"sim{n}"
            subprocess.run(cli + ["simulate", "--out", str(sim), "--poses", str(n), "--seed", "1"], env=env,
                           check=True, capture_output=True)
            data = sim / "identification.csv"
            argv = cli + ["predict", str(data), "--out", str(Path(tmp) / f"p{n}.csv"), "--force"]
            _child(argv, env)
            rows = [_child(argv, env) for _ in range(runs)]
            print(f"| {n} | {data.stat().st_size / 1e6:.1f} | {statistics.median(r[0] for r in rows):.2f} | "
                  f"{statistics.median(r[1] for r in rows):.2f} | {max(r[2] for r in rows):.0f} | "
                  f"{os.getloadavg()[0]:.1f} |", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--predict-sizes", default="10000,100000")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS="1")
    print("| poses | residuals | calibrate wall (s) | cpu (s) | peak memory (MB) | rank | held-out (um) | load average |")
    print("|---|---|---|---|---|---|---|---|")
    for n in [x for x in args.sizes.split(",") if x]:
        out = subprocess.run([sys.executable, "-c", CHILD, n], capture_output=True, text=True, env=env, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"| {r['poses']} | {r['residuals']} | {r['calibrate_s']:.1f} | {r['cpu_s']:.1f} | {r['peak_mb']:.0f} | "
              f"{r['rank']} | {r['held_out_um']:.3f} | {os.getloadavg()[0]:.1f} |", flush=True)
    if args.predict_sizes:
        predict_rows([int(x) for x in args.predict_sizes.split(",") if x], args.runs, env)
    return 0


if __name__ == "__main__":
    sys.exit(main())
