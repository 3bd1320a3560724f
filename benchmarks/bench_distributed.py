"""Distributed engines (issue 16 item 7): Dask vs one process, for a DE population and for a fleet.

    .venv/bin/python benchmarks/bench_distributed.py [--workers 2] [--generations 4] [--fleet 6] [--rounds 3]

Rows (written to ``benchmarks/results/distributed.json`` and ``distributed.md``):

* ``de_pop3000``: DE seconds per generation, poe60 on 100 noisy poses (thesis preset errors,
  robot ``thesis_dh``), population 3000, for ``workers=1``, ``workers=N`` (library fork pool),
  a ``dask.distributed.LocalCluster`` of N single-threaded worker processes (``Client``), and
  ``client.map``; the best DE cost must be the same for all (checked, printed).
* ``fleet``: ``calibrate`` (LM, model ``full``, 100 poses) of ``--fleet`` robots' data sets (each
  simulated with its own random errors and seed): in a loop in this process vs ``client.map`` over
  the cluster (the data sets are scattered first).  Same thetas checked.

Speed-up = one-process time / engine time, each the best of ``--rounds`` interleaved repeats. The
cluster's start-up (~2-5 s) is not counted, the first generation (warm-up) is left out of the DE
timing. BLAS threads are 1 everywhere. The machine is shared: the 1-minute load average and the
cores two busy processes actually get (``run.parallel_capacity``, before and after) are recorded
next to the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402


def de_seconds_per_generation(problem, workers, generations: int, population: int):
    from iwr_calib.calibrate.de import DEOptions
    from iwr_calib.calibrate.identify import calibrate

    robot, data = problem
    opts = DEOptions(population=population, maxiter=generations, workers=workers, seed=0, tol=0.0)
    cal = calibrate(robot, data, model="poe60", method="de", de=opts, reject_outliers=False)
    t = [h["seconds"] for h in cal.history]
    per_gen = (t[-1] - t[0]) / max(len(t) - 1, 1)       # generation 1 (warm-up, pool start) left out
    return per_gen, cal.history[-1]["cost"], cal.theta


def _warm_imports() -> None:
    import iwr_calib.calibrate.identify  # noqa: F401


def calibrate_one(item):
    """One robot of the fleet: (robot config name, dataset) -> theta (module level: picklable)."""
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.model.robot import load_robot

    name, data = item
    return calibrate(load_robot(name), data, model="full", method="lm", reject_outliers=False).theta


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--population", type=int, default=3000)
    ap.add_argument("--fleet", type=int, default=6)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved repeats; the best is kept")
    ap.add_argument("--out", default=str(HERE / "results"))
    a = ap.parse_args()

    import distributed
    from run import parallel_capacity  # benchmarks/run.py: cores two busy processes get right now

    from iwr_calib.calibrate.objectives import LASER_TRACKER
    from iwr_calib.iwr.simulation import simulate
    from iwr_calib.model.robot import load_robot

    res: dict = {"workers": a.workers, "cpus": os.cpu_count(), "load_before": os.getloadavg()[0],
                 "parallel_capacity_before": parallel_capacity()}
    dh = load_robot("thesis_dh")
    ex = simulate(dh, model="poe60", errors="thesis", n_identification=100, n_validation=1, noise=LASER_TRACKER,
                  seed=0)
    problem = (dh, ex.identification)
    iwr = load_robot("iwr")
    fleet = [("iwr", simulate(iwr, model="full", errors="random", n_identification=100, n_validation=1,
                              noise=LASER_TRACKER, seed=100 + k).identification) for k in range(a.fleet)]

    with distributed.LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        client.run(_warm_imports)                            # imports outside the timing
        de: dict = {}
        variants = (("1 process", 1), (f"fork pool ({a.workers})", a.workers),
                    (f"dask Client ({a.workers} workers)", client), ("dask client.map", client.map))
        for rnd in range(a.rounds):                          # interleaved rounds, best kept (shared machine)
            for name, w in variants:
                s, cost, theta = de_seconds_per_generation(problem, w, a.generations + 1, a.population)
                v = de.setdefault(name, {"rounds": [], "best_cost": cost, "theta": theta})
                v["rounds"].append(s)
                v["same"] = v.get("same", True) and np.array_equal(theta, v["theta"])
                print(f"round {rnd + 1}: DE population {a.population}: {name:28s} {s:7.3f} s/generation  "
                      f"(best cost {cost:.6g})", flush=True)
        for v in de.values():
            v["sec_per_generation"] = min(v["rounds"])
        base = de["1 process"]["sec_per_generation"]
        same = all(v["same"] and np.array_equal(v["theta"], de["1 process"]["theta"]) for v in de.values())
        res["de_pop3000"] = {"population": a.population, "generations_timed": a.generations, "same_result": same,
                             "rounds": a.rounds,
                             "variants": {k: {"sec_per_generation": v["sec_per_generation"], "rounds": v["rounds"],
                                              "speedup": base / v["sec_per_generation"],
                                              "best_cost": v["best_cost"]} for k, v in de.items()}}

        calibrate_one(fleet[0])                              # warm-up (numba, caches) in this process
        client.gather(client.map(calibrate_one, fleet[:a.workers], pure=False))   # warm-up on the workers
        t_serial, t_dask = [], []
        for _ in range(a.rounds):
            t0 = time.perf_counter()
            serial = [calibrate_one(item) for item in fleet]
            t_serial.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            dist = client.gather(client.map(calibrate_one, client.scatter(fleet), pure=False))
            t_dask.append(time.perf_counter() - t0)
        rounds_serial, rounds_dask = t_serial, t_dask
        t_serial, t_dask = min(t_serial), min(t_dask)
        res["fleet"] = {"robots": a.fleet, "poses_each": 100, "model": "full", "method": "lm",
                        "serial_s": t_serial, "dask_s": t_dask, "speedup": t_serial / t_dask,
                        "rounds_serial_s": rounds_serial, "rounds_dask_s": rounds_dask,
                        "same_result": all(np.array_equal(x, y) for x, y in zip(serial, dist))}
        print(f"fleet of {a.fleet} calibrations (full, 100 poses, LM): one process {t_serial:.2f} s, "
              f"dask {t_dask:.2f} s, speed-up {t_serial / t_dask:.2f}", flush=True)
    res["load_after"] = os.getloadavg()[0]
    res["parallel_capacity_after"] = parallel_capacity()
    cap = f"{res['parallel_capacity_before']:.2f} / {res['parallel_capacity_after']:.2f}"
    print(f"same result: DE {res['de_pop3000']['same_result']}, fleet {res['fleet']['same_result']}; "
          f"load average {res['load_before']:.1f} -> {res['load_after']:.1f} on {res['cpus']} CPUs; "
          f"2-process capacity before/after {cap} cores")

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "distributed.json").write_text(json.dumps(res, indent=1) + "\n")
    lines = ["| row | engine | time | speed-up |", "|---|---|---|---|"]
    for k, v in res["de_pop3000"]["variants"].items():
        lines.append(f"| DE, population {a.population} (poe60, 100 poses) | {k} | {v['sec_per_generation']:.3f} "
                     f"s/generation | {v['speedup']:.2f} |")
    f = res["fleet"]
    lines.append(f"| fleet: {a.fleet} x calibrate (full, 100 poses) | 1 process | {f['serial_s']:.2f} s | 1.00 |")
    lines.append(f"| fleet: {a.fleet} x calibrate (full, 100 poses) | dask ({a.workers} workers) | "
                 f"{f['dask_s']:.2f} s | {f['speedup']:.2f} |")
    lines.append(f"\nload average {res['load_before']:.1f} -> {res['load_after']:.1f} on {res['cpus']} CPUs; "
                 f"2-process capacity before/after {cap} cores (2.0 = two free cores); "
                 f"same results: DE {res['de_pop3000']['same_result']}, fleet {f['same_result']}")
    (out / "distributed.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
