"""Start-up benchmark: a 60-pose ``iwr-calib calibrate`` as a whole process (issue 16, item 6).

    .venv/bin/python benchmarks/bench_startup.py [--runs 5] [--poses 60]

Simulates a data set once, runs the command once to warm the caches (URDF cache, .pyc), then
``--runs`` times, and prints the median CPU seconds (user + sys, the OS's accounting of the child),
wall seconds and peak RSS; also with the URDF cache off (``IWR_CALIB_CACHE_DIR=off``) and with
numpy imported before iwr_calib (``-c "import numpy; ..."``: BLAS threads must still be 1), and
with compiled bytecode cached (the other rows run with ``PYTHONDONTWRITEBYTECODE=1``).
On a shared machine quote the CPU figure: wall time includes waiting for a core.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(argv: list[str], env: dict) -> tuple[float, float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{argv}: exit {proc.returncode}: {proc.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, after.ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--poses", type=int, default=60)
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with tempfile.TemporaryDirectory() as tmp:
        sim = Path(tmp) / "sim"
        subprocess.run([sys.executable, "-m", "iwr_calib", "simulate", "--out", str(sim), "--poses",
                        str(args.poses), "--seed", "1"], env=env, check=True, capture_output=True)
        cal = [sys.executable, "-m", "iwr_calib", "calibrate", str(sim / "identification.csv"), "--out",
               str(Path(tmp) / "cal.json"), "--force"]
        numpy_first = [sys.executable, "-c", "import numpy, sys; from iwr_calib.cli import main; "
                       "sys.exit(main(sys.argv[1:]))"] + cal[3:]
        # .pyc files: an installed package has them; PYTHONDONTWRITEBYTECODE=1 (set in some shells and
        # sandboxes) compiles every iwr_calib module at each start.  Both, so the figure is not ambiguous.
        no_pyc = dict(env, PYTHONDONTWRITEBYTECODE="1")
        pyc = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
        pyc["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pyc")
        variants = [("calibrate (URDF cache warm, no .pyc)", cal, no_pyc),
                    ("calibrate, URDF cache off, no .pyc", cal, dict(no_pyc, IWR_CALIB_CACHE_DIR="off")),
                    ("calibrate, numpy imported first", numpy_first, no_pyc),
                    ("calibrate, .pyc cached", cal, pyc)]
        print(f"{args.poses}-pose calibrate, whole process, median of {args.runs} runs after a warm-up")
        print(f"load average {os.getloadavg()[0]:.1f}")
        print(f"{'variant':40s} {'cpu s':>7s} {'wall s':>7s} {'peak MiB':>9s}")
        for name, argv, e in variants:
            _run(argv, e)
            rows = [_run(argv, e) for _ in range(args.runs)]
            cpu = statistics.median(r[0] for r in rows)
            wall = statistics.median(r[1] for r in rows)
            print(f"{name:40s} {cpu:7.3f} {wall:7.3f} {max(r[2] for r in rows):9.1f}", flush=True)
        print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
