"""Timing of the IWR kinematics (plain script).

    python benchmarks/bench_kinematics.py [--config iwr] [--repeats 7] [--quick]

Times, per pose, the forward kinematics (kinematics.tool_poses: batched Newton on the six leg
equations; closure.close_loops: Pinocchio loop closure on the 25-DOF model), the inverse
kinematics (kinematics.leg_lengths) and the carriage forward kinematics (batched numpy vs a
Python loop over pin.forwardKinematics).  Each entry is the median over ``--repeats`` runs of
the time of one call divided by the number of poses, wall clock and CPU (process) time; the
target is checked on the CPU time, which other processes on a shared machine do not inflate.  Prints a table and writes
benchmarks/results/kinematics.json.  Target: batched FK < 50 us per pose.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from iwr_calib.model import closure as C
from iwr_calib.model import kinematics as K
from iwr_calib.model import workspace as W
from iwr_calib.model.robot import load_robot

TARGET_US = 50.0
OUT = Path(__file__).resolve().parent / "results" / "kinematics.json"


def timed(fn, repeats: int, n_poses: int, inner: int = 1) -> dict:
    """Median wall and CPU time per pose (us) over ``repeats`` runs of ``inner`` calls each.

    The CPU time (time.process_time) is the one to compare with the target on a shared machine:
    wall time also counts the time other processes hold the CPU.
    """
    fn()  # warm-up (caches, first allocation)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(inner):
            fn()
        wall.append((time.perf_counter() - t0) / inner / n_poses * 1e6)
        cpu.append((time.process_time() - c0) / inner / n_poses * 1e6)
    return {"us_per_pose": statistics.median(wall), "min": min(wall), "max": max(wall),
            "cpu_us_per_pose": statistics.median(cpu), "repeats": repeats, "n_poses": n_poses}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="iwr")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="fewer poses and repeats (smoke test)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    reps = 3 if args.quick else args.repeats
    sizes = (100, 1000) if args.quick else (1000, 10000)

    robot = load_robot(args.config)
    g = robot.geometry
    big = W.sample_configurations(g, robot.ranges, max(sizes), seed=0)
    rows = {}

    def add(key, label, res):
        res["label"] = label
        rows[key] = res
        print(f"{label:<62s} {res['us_per_pose']:>10.2f} {res['cpu_us_per_pose']:>10.2f} {res['min']:>10.2f}"
              f" {res['n_poses']:>6d}", flush=True)

    print(f"iwr-calib kinematics benchmark, config {args.config!r}, median of {reps} repeats")
    print(f"{'':<62s} {'wall':>10s} {'cpu':>10s} {'wall min':>10s} {'poses':>6s}   (us per pose)")
    print("-" * 104)
    q1, l1 = big.q[:1], big.legs[:1]
    add("fk_single_newton", "FK single pose, kinematics.tool_poses (N=1)",
        timed(lambda: K.tool_poses(g, q1, l1), reps, 1, inner=20))
    rd = big.readings()
    n_cl = 10 if args.quick else 30
    add("fk_single_closure", "FK single pose, closure.close_loops (Pinocchio)",
        timed(lambda: [C.close_loops(robot, rd[k]) for k in range(n_cl)], reps, n_cl))
    iters = {}
    for n in sizes:
        q, legs = big.q[:n], big.legs[:n]
        iters[n] = K.tool_poses(g, q, legs).iterations
        add(f"fk_batch_{n}", f"FK batched, kinematics.tool_poses (N={n}, {iters[n]} iterations)",
            timed(lambda: K.tool_poses(g, q, legs), reps, n))
    for n in sizes:
        q, T = big.q[:n], big.T_M_T[:n]
        add(f"ik_batch_{n}", f"IK batched, kinematics.leg_lengths (N={n})",
            timed(lambda: K.leg_lengths(g, q, T), reps, n))
    n = max(sizes)
    add(f"carriage_batch_{n}", f"carriage FK batched, kinematics.carriage_poses (N={n})",
        timed(lambda: K.carriage_poses(g, big.q[:n]), reps, n))

    model, data = robot.model, robot.model.createData()
    n_loop = 200 if args.quick else 2000
    Q = np.array([robot.configuration(r) for r in rd[:n_loop]])
    fid = robot.hexapod_base_frame

    def pin_loop():
        for qv in Q:
            pin.forwardKinematics(model, data, qv)
            pin.updateFramePlacement(model, data, fid)

    add(f"carriage_pin_loop_{n_loop}", f"carriage FK, pin.forwardKinematics loop (N={n_loop}, 25 joints)",
        timed(pin_loop, reps, n_loop))
    # check the two carriage FKs agree (so the timing compares like with like)
    Tb = K.carriage_poses(g, big.q[:n_loop])
    pin.forwardKinematics(model, data, Q[-1])
    pin.updateFramePlacement(model, data, fid)
    assert np.allclose(data.oMf[fid].homogeneous, Tb[-1], atol=1e-12)

    print("-" * 104)
    worst = max(rows[f"fk_batch_{n}"]["cpu_us_per_pose"] for n in sizes)
    verdict = "meets" if worst < TARGET_US else "MISSES"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"batched FK {worst:.2f} us/pose CPU (slowest batch size): {verdict} the {TARGET_US:.0f} us/pose target"
          f"  [load average {load:.2f} on {os.cpu_count()} CPUs]")
    out = {"config": args.config, "repeats": reps, "target_us_per_pose": TARGET_US,
           "batched_fk_cpu_us_per_pose": {str(n): rows[f"fk_batch_{n}"]["cpu_us_per_pose"] for n in sizes},
           "meets_target": bool(worst < TARGET_US), "load_average_1min": load, "cpu_count": os.cpu_count(),
           "newton_iterations": {str(k): v for k, v in iters.items()},
           "python": sys.version.split()[0], "numpy": np.__version__, "pinocchio": pin.__version__,
           "machine": platform.machine(), "processor": platform.processor() or platform.machine(),
           "results": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
