"""Planned vs random poses for serial robots: achieved held-out error and the prediction (docs/planning.md).

For each seed: plan N poses (``plan_poses``, criterion d, full model) from M candidates,
then calibrate simulated robots (random errors 0.5 mm / 1 mrad per parameter, the tracker ~2 m
away, laser-tracker noise 3 um / 3 urad) with ``calibrate_serial`` on the plan and on random
N-pose sets from the same candidates, and compare the calibrated and true robots' tip positions
at the held-out poses.  Prints the median achieved ratio plan/random, the predicted ratio and
achieved/predicted (pooled rms and median of the per-calibration ratios).

    python benchmarks/plan_serial.py [--robot ur10] [--position-only] [--seeds 10] [--random-sets 5]
        [--candidates 2000] [--exclude SPEC] [--truths 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from iwr_calib.calibrate.objectives import LASER_TRACKER
from iwr_calib.measure.observation import add_noise
from iwr_calib.family.registry import resolve
from iwr_calib.plan.campaign import plan_poses
from iwr_calib.plan.region import parse_region
from iwr_calib.serial.calibration import calibrate_serial
from iwr_calib.serial.simulate import DEFAULT_TRACKER_BASE, random_errors


def achieved(rob, pb, idx, rng, position_only: bool, truths: int = 1) -> float:
    """Held-out rms tip-position error (m), rms over ``truths`` simulated robots."""
    return float(np.sqrt(np.mean([_achieved(rob, pb, idx, rng, position_only) ** 2 for _ in range(truths)])))


def _achieved(rob, pb, idx, rng, position_only: bool) -> float:
    truth = rob.perturbed_model(random_errors(rob, rng, 0.5e-3, 1e-3), DEFAULT_TRACKER_BASE)
    q = pb.candidates.readings[idx]
    meas = add_noise(rob.tool_poses(q, model=truth), LASER_TRACKER, rng)
    kw = {"p_meas": meas[:, :3, 3]} if position_only else {"T_meas": meas}
    cal = calibrate_serial(rob, q, reject_outliers=False, **kw)
    p_true = rob.tool_poses(pb.heldout.readings, model=truth)[:, :3, 3]
    p_cal = rob.tool_poses(pb.heldout.readings, model=cal.model)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((p_true - p_cal) ** 2, axis=1))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ur10")
    ap.add_argument("--position-only", action="store_true")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--random-sets", type=int, default=5)
    ap.add_argument("--candidates", type=int, default=2000)
    ap.add_argument("--exclude", default=None)
    ap.add_argument("--poses", default="15,30")
    ap.add_argument("--truths", type=int, default=1, help="simulated robots per pose set (rms of their errors)")
    a = ap.parse_args()
    fam = resolve(a.robot)
    rob = fam.load_robot(a.robot)
    region = parse_region(a.exclude, fam.plan_region(rob))
    t0 = time.perf_counter()
    for n in (int(x) for x in a.poses.split(",")):
        A, P, plan_a, rand_a, pred_ratio = [], [], [], [], []
        for seed in range(a.seeds):
            res = plan_poses(fam, rob, n, candidates=a.candidates, heldout=300, seed=seed, curve_points=0,
                                    n_random=20, position_only=a.position_only, region=region)
            pb = res.problem
            pred_ratio.append(res.predicted_rms_m / res.random_median_m)
            rng = np.random.default_rng(1000 + seed)
            x = achieved(rob, pb, res.chosen, rng, a.position_only, a.truths)
            plan_a.append(x)
            A.append(x)
            P.append(res.predicted_rms_m)
            for _ in range(a.random_sets):
                idx = rng.choice(pb.candidates.n, n, replace=False)
                x = achieved(rob, pb, idx, rng, a.position_only, a.truths)
                rand_a.append(x)
                A.append(x)
                P.append(pb.predicted_rms(idx))
        A, P = np.array(A), np.array(P)
        print(f"{rob.name} {'positions' if a.position_only else 'full poses'} N={n} "
              f"({a.seeds} seeds x plan + {a.random_sets} random sets, {a.truths} robot(s) each, {a.candidates} candidates"
              f"{', region ' + a.exclude if a.exclude else ''}): achieved median plan {np.median(plan_a) * 1e6:.2f} um, "
              f"random {np.median(rand_a) * 1e6:.2f} um, ratio {np.median(plan_a) / np.median(rand_a):.2f}; "
              f"predicted ratio {np.median(pred_ratio):.2f}; achieved/predicted pooled "
              f"{np.sqrt(np.mean(A ** 2) / np.mean(P ** 2)):.2f}, median {np.median(A / P):.2f} "
              f"[{time.perf_counter() - t0:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
