"""The IWR planning numbers quoted in docs/planning.md and the README, regenerated (writes plan_iwr.json).

    python benchmarks/plan_iwr.py            # about a minute on the 2 shared cores

* ``curve``: the accuracy curve of ``iwr-calib plan --poses 30`` (the command the docs quote): the
  plan's predicted held-out error at 15 poses, the random sets' curve around it and the number of
  random poses with the same predicted error (log-linear interpolation of the curve);
* ``achieved``: simulated robots (random errors, laser-tracker noise) calibrated on the planned poses
  and on random sets of the same size from the same candidates, as ``tests/test_plan.py`` does
  (seeds 0, 1: the test's setting; seeds 0, 1, 2: three seeds), median achieved ratio plan/random,
  predicted ratio, achieved/predicted RMS pooled;
* ``leg_noise`` and ``targets``: the settings of ``test_prediction_with_leg_reading_noise`` and
  ``test_plan_for_declared_targets`` (500 candidates, and 800 with two random sets).

``tests/test_plan_quotes.py`` checks the docs' quotes against this file and re-runs the command's
curve.  Values SI (m).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "plan_iwr.json"
COMMAND = ["plan", "--poses", "30"]


def curve() -> dict:
    """``iwr-calib plan --poses 30`` run as a command; its plan.json curve and what the docs take from it."""
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "iwr_calib", *COMMAND, "--out", f"{tmp}/plan.csv"], check=True,
                       capture_output=True, cwd=ROOT)
        plan = json.loads(Path(tmp, "plan.json").read_text())
    c = {p["n_poses"]: p for p in plan["curve"]}
    n = sorted(c)
    at15 = c[15]["plan_rms_m"]
    above = max(k for k in n if c[k]["random_median_rms_m"] > at15)
    below = min(k for k in n if c[k]["random_median_rms_m"] <= at15)
    r1, r2 = c[above]["random_median_rms_m"], c[below]["random_median_rms_m"]
    t = math.log(r1 / at15) / math.log(r1 / r2)
    n_equiv = above + t * (below - above)
    return {"command": "iwr-calib " + " ".join(COMMAND), "curve": plan["curve"], "plan_15_m": at15,
            "random_above": [above, r1], "random_below": [below, r2], "random_poses_for_plan_15": n_equiv,
            "ratio_poses": n_equiv / 15, "predicted_rms_m": plan["predicted_rms_m"],
            "random_median_m": plan["random_rms_m"]["median"], "ratio_plan_to_random": plan["ratio_plan_to_random"]}


def _conf(c):
    """``(q, legs, T_M_T)`` of planned IWR poses (the IWR's readings: q1..q4, l1..l6)."""
    return c.readings[:, :4], c.readings[:, 4:], c.tool


def _iwr():
    from iwr_calib.family.registry import resolve

    return resolve("iwr")


def _achieved(robot, pb, em, rng, idx) -> float:
    """Held-out RMS position error after calibrating a random true robot on candidates ``idx`` (tests/test_plan.py)."""
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
    from iwr_calib.iwr.simulation import add_noise, true_errors
    from iwr_calib.model import kinematics as K

    gt = em.geometry(true_errors(em, "random", rng))
    q, legs, T0 = _conf(pb.candidates.take(idx))
    hq, hl, hT = _conf(pb.heldout)
    T = K.tool_poses(gt, q, legs, T0).T_M_T
    data = Dataset(q=q, legs=legs, T_M_T=add_noise(T, LASER_TRACKER, rng))
    cal = calibrate(robot, data, reject_outliers=False)
    t_true = K.tool_poses(gt, hq, hl, hT).T_M_T[:, :3, 3]
    t_cal = K.tool_poses(cal.geometry, hq, hl, hT).T_M_T[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((t_true - t_cal) ** 2, axis=1))))


def achieved(robot, seeds) -> dict:
    """Plan vs random sets, achieved and predicted, as tests/test_plan.py (its seeds: (0, 1))."""
    from iwr_calib.plan.campaign import plan_poses

    out: dict = {"seeds": list(seeds)}
    ach, pred = [], []
    for n in (15, 30):
        plan_err, rand_err, pred_ratio = [], [], []
        for seed in seeds:
            res = plan_poses(_iwr(), robot, n, candidates=1000, heldout=200, seed=seed, curve_points=0, n_random=10)
            pb = res.problem
            pred_ratio.append(res.predicted_rms_m / res.random_median_m)
            rng = np.random.default_rng(1000 + seed)
            a = _achieved(robot, pb, pb.model.em, rng, res.chosen)
            plan_err.append(a)
            ach.append(a)
            pred.append(res.predicted_rms_m)
            for _ in range(3):
                idx = rng.choice(pb.candidates.n, n, replace=False)
                a = _achieved(robot, pb, pb.model.em, rng, idx)
                rand_err.append(a)
                ach.append(a)
                pred.append(pb.predicted_rms(idx))
        out[str(n)] = {"achieved_ratio": float(np.median(plan_err) / np.median(rand_err)),
                       "predicted_ratio": float(np.median(pred_ratio))}
    a, p = np.array(ach), np.array(pred)
    out["pooled_achieved_over_predicted"] = float(np.sqrt(np.mean(a ** 2) / np.mean(p ** 2)))
    out["median_achieved_over_predicted"] = float(np.median(a / p))
    out["calibrations"] = len(a)
    return out


def leg_noise(robot) -> dict:
    """tests/test_plan.py::test_prediction_with_leg_reading_noise, its numbers."""
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
    from iwr_calib.iwr.simulation import add_noise, true_errors
    from iwr_calib.model import kinematics as K
    from iwr_calib.plan.campaign import plan_poses

    res = plan_poses(_iwr(), robot, 30, candidates=600, heldout=150, seed=3, curve_points=0, n_random=5, leg_noise=1e-5)
    pb = res.problem
    em, rng = pb.model.em, np.random.default_rng(9)
    c = pb.candidates
    hq, hl, hT = _conf(pb.heldout)
    ach, pred = [], []
    for idx in [res.chosen] + [rng.choice(c.n, 30, replace=False) for _ in range(3)]:
        gt = em.geometry(true_errors(em, "random", rng))
        q, _, T0 = _conf(c.take(idx))
        T = K.tool_poses(gt, q, c.readings[idx, 4:], T0).T_M_T
        legs = K.leg_lengths(gt, q, T) + rng.normal(0, 1e-5, (30, 6))
        cal = calibrate(robot, Dataset(q=q, legs=legs, T_M_T=add_noise(T, LASER_TRACKER, rng)),
                        reject_outliers=False)
        p_true = K.tool_poses(gt, hq, hl, hT).T_M_T[:, :3, 3]
        p_cal = K.tool_poses(cal.geometry, hq, hl, hT).T_M_T[:, :3, 3]
        ach.append(np.mean(np.sum((p_true - p_cal) ** 2, axis=1)))
        pred.append(pb.predicted_rms(idx) ** 2)
    return {"pooled_achieved_over_predicted": float(np.sqrt(np.sum(ach) / np.sum(pred)))}


def targets(robot, candidates: int, n_random_sets: int) -> dict:
    """tests/test_plan.py::test_plan_for_declared_targets with ``candidates`` and that many random sets."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.measure import targets as TG
    from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
    from iwr_calib.iwr.simulation import true_errors
    from iwr_calib.model import kinematics as K
    from iwr_calib.plan.campaign import plan_poses

    def point(i, xyz):
        T = np.eye(4)
        T[:3, 3] = xyz
        return TG.Target(f"target{i}", i, "point", T)

    tg = (point(1, [0.1, 0.0, 0.05]), point(2, [-0.05, 0.09, 0.05]), point(3, [-0.05, -0.09, 0.05]))
    res = plan_poses(_iwr(), robot, 15, candidates=candidates, heldout=100, seed=0, curve_points=0, n_random=10, targets=tg)
    pb = res.problem
    em = EM.make_error_model("full", robot.geometry, robot.config)
    rng = np.random.default_rng(50)
    c = pb.candidates
    hq, hl, hT = _conf(pb.heldout)
    ach, pred = [], []
    for idx in [res.chosen] + [rng.choice(c.n, 15, replace=False) for _ in range(n_random_sets)]:
        gt = em.geometry(true_errors(em, "random", rng))
        P = np.array([t.placement for t in tg])
        P[:, :3, 3] += rng.normal(0, 1e-3, (3, 3))
        q, legs, T0 = _conf(c.take(idx))
        T = K.tool_poses(gt, q, legs, T0).T_M_T
        data = Dataset(q=q, legs=legs, targets=TG.observe(T, tg, P, sigma_p=LASER_TRACKER.position,
                                                                           rng=rng))
        cal = calibrate(robot, data, reject_outliers=False)
        t_true = K.tool_poses(gt, hq, hl, hT).T_M_T
        t_cal = K.tool_poses(cal.geometry, hq, hl, hT).T_M_T
        p_true = np.einsum("nij,kj->nki", t_true[:, :3], np.c_[P[:, :3, 3], np.ones(3)])
        p_cal = np.einsum("nij,kj->nki", t_cal[:, :3], np.c_[cal.geometry.targets[:, :3, 3], np.ones(3)])
        ach.append(float(np.sqrt(np.mean(np.sum((p_true - p_cal) ** 2, axis=-1)))))
        pred.append(float(pb.predicted_rms(idx)))
    return {"candidates": candidates, "predicted_plan_m": res.predicted_rms_m, "predicted_random_median_m":
            res.random_median_m, "achieved_m": ach, "predicted_m": pred,
            "pooled_achieved_over_predicted": float(np.sqrt(np.sum(np.square(ach)) / np.sum(np.square(pred))))}


def main() -> int:
    from iwr_calib.model.robot import load_robot

    t0 = time.perf_counter()
    robot = load_robot("iwr")
    out = {"curve": curve(), "achieved_test": achieved(robot, (0, 1)), "achieved_3_seeds": achieved(robot, (0, 1, 2)),
           "leg_noise": leg_noise(robot), "targets_test": targets(robot, 500, 1),
           "targets_800": targets(robot, 800, 2)}
    out["seconds"] = round(time.perf_counter() - t0, 1)
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUT} ({out['seconds']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
