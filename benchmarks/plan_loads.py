"""Plans under load (``plan --loads``): achieved held-out loaded-pose error against the prediction (docs/planning.md).

For each robot (the IWR, a UR5) and seed: plan N (configuration, load) pairs (``plan_poses`` with a
list of seven loads: no load, a force along each tool axis, a moment about each; 3 kN / 300 N m on
the IWR, 200 N / 20 N m on the UR5) from M candidates, then simulate a robot (random geometry
errors, secret stiffnesses: the ``simulate`` job's family functions), measure it with laser-tracker
noise on the plan and on random sets of N pairs from the same candidates, calibrate under load
(through the measurement CSV, CAL.json and ``predict``, as a user would) and compare the calibrated
and true robots' loaded tool positions at the held-out poses (each under a load drawn from the
list).  Also: a plan of the zero load alone (calibrated unloaded: no stiffness) evaluated on the same
loaded held-out poses.  Prints per robot the median achieved ratio plan/random, the predicted ratio,
achieved/predicted pooled (rms) and the zero-load plan's held-out loaded error.

    python benchmarks/plan_loads.py [--seeds 5] [--random-sets 3] [--poses 20] [--candidates 1400]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from iwr_calib.family.registry import resolve
from iwr_calib.jobs.plan_check import achieved_rms
from iwr_calib.plan.campaign import plan_poses
from iwr_calib.plan.loads import axis_loads


def achieved(fam, rob, poses, heldout, seed: int, tmp: Path) -> float:
    """Held-out loaded-pose rms position error (m) of a calibration of a simulated robot on ``poses``."""
    return achieved_rms(fam, rob, poses, heldout, seed, tmp, force=True)


def run(name: str, loads: np.ndarray, args, tmp: Path) -> dict:
    fam = resolve(name)
    rob = fam.load_robot(name)
    a_plan, a_rand, p_plan, p_rand, zero, ach, pred = [], [], [], [], [], [], []
    for seed in range(args.seeds):
        res = plan_poses(fam, rob, args.poses, candidates=args.candidates, heldout=args.heldout, seed=seed,
                         curve_points=0, n_random=20, loads=loads)
        pb = res.problem
        rng = np.random.default_rng(1000 + seed)
        a = achieved(fam, rob, pb.candidates.take(res.chosen), pb.heldout, 10_000 + 100 * seed, tmp)
        a_plan.append(a)
        p_plan.append(res.predicted_rms_m)
        ach.append(a)
        pred.append(res.predicted_rms_m)
        for k in range(args.random_sets):
            idx = rng.choice(pb.candidates.n, args.poses, replace=False)
            a = achieved(fam, rob, pb.candidates.take(idx), pb.heldout, 10_000 + 100 * seed + 1 + k, tmp)
            a_rand.append(a)
            p_rand.append(pb.predicted_rms(idx))
            ach.append(a)
            pred.append(pb.predicted_rms(idx))
        z = plan_poses(fam, rob, args.poses, candidates=args.candidates, heldout=args.heldout, seed=seed,
                       curve_points=0, n_random=2, loads=loads[:1])
        zero.append(achieved(fam, rob, z.problem.candidates.take(z.chosen), pb.heldout, 10_000 + 100 * seed, tmp))
    ach_a, pred_a = np.array(ach), np.array(pred)
    return {"robot": name, "plan_um": float(np.median(a_plan) * 1e6), "random_um": float(np.median(a_rand) * 1e6),
            "achieved_ratio": float(np.median(a_plan) / np.median(a_rand)),
            "predicted_ratio": float(np.median(p_plan) / np.median(p_rand)),
            "pooled": float(np.sqrt(np.mean(ach_a ** 2) / np.mean(pred_a ** 2))),
            "ratio_range": [float((ach_a / pred_a).min()), float((ach_a / pred_a).max())],
            "zero_load_um": float(np.median(zero) * 1e6)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--random-sets", type=int, default=3)
    ap.add_argument("--poses", type=int, default=20)
    ap.add_argument("--candidates", type=int, default=1400)
    ap.add_argument("--heldout", type=int, default=100)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for name, loads in (("iwr", axis_loads(3000.0, 300.0)), ("ur5", axis_loads(200.0, 20.0))):
            t0 = time.perf_counter()
            r = run(name, loads, args, Path(d))
            print(f"{r['robot']}: N = {args.poses}, {args.seeds} seeds x (plan + {args.random_sets} random sets): "
                  f"achieved plan {r['plan_um']:.3g} um vs random {r['random_um']:.3g} um (median; ratio "
                  f"{r['achieved_ratio']:.2f}, predicted {r['predicted_ratio']:.2f}); achieved/predicted pooled "
                  f"{r['pooled']:.2f} (per set {r['ratio_range'][0]:.2f}-{r['ratio_range'][1]:.2f}); plan of the zero "
                  f"load alone: {r['zero_load_um']:.3g} um under load; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
