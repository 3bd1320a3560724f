"""Calibration with measured targets: time for 60 poses with 1 and 3 targets (issue 11).

Simulated robot with random errors (full model), laser-tracker noise, the tracker 3 m away and
rotated, 20 % of target readings missing; ``calibrate`` (closed-form start, LM, outlier test)
timed as a library call, median of 3.  Writes ``benchmarks/results/targets.md``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from iwr_calib.calibrate import errormodels as EM  # noqa: E402
from iwr_calib.calibrate.identify import calibrate  # noqa: E402
from iwr_calib.measure import targets as TG  # noqa: E402
from iwr_calib.measure.dataset import Dataset  # noqa: E402
from iwr_calib.model import kinematics as K  # noqa: E402
from iwr_calib.model import se3  # noqa: E402
from iwr_calib.model.robot import load_robot  # noqa: E402
from iwr_calib.model.workspace import sample_configurations  # noqa: E402


def case(n_targets: int, kinds: tuple[str, ...], n_poses: int = 60, seed: int = 0):
    robot = load_robot("iwr")
    rng = np.random.default_rng(seed)
    tg = tuple(TG.default_target(k + 1, kinds[k % len(kinds)]) for k in range(n_targets))
    P = np.array([se3.exp6(np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-1, 1, 3) * (t.kind == "frame")]))
                  for t in tg])
    em = EM.make_error_model("full", robot.geometry, robot.config)
    theta = rng.normal(0, 3e-4, em.n)
    theta[:6] = [3.0, -0.5, 0.4, 0.5, -1.2, 1.0]
    cfg = sample_configurations(robot.geometry, robot.ranges, n_poses, seed)
    T = K.tool_poses(em.geometry(theta), cfg.q, cfg.legs).T_M_T
    td = TG.observe(T, tg, P, sigma_p=3e-6, sigma_r=3e-6, missing=0.2 if n_targets > 1 else 0.0, rng=rng)
    return robot, Dataset(q=cfg.q, legs=cfg.legs, targets=td)


def main() -> int:
    rows = []
    for label, n, kinds in (("1 point target (reflector)", 1, ("point",)), ("1 frame target (6-DoF probe)", 1, ("frame",)),
                            ("3 point targets", 3, ("point",))):
        robot, data = case(n, kinds)
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            cal = calibrate(robot, data, model="full")
            times.append(time.perf_counter() - t0)
        rows.append((label, float(np.median(times)), cal.identifiability.rank, cal.identifiability.n_parameters,
                     cal.fit["pos_rms_m"]))
    lines = ["| targets, 60 poses | calibrate (s, median of 3) | rank / parameters | fit rms (mm) |",
             "|---|---|---|---|"]
    lines += [f"| {a} | {t:.2f} | {r} / {n} | {e * 1e3:.4f} |" for a, t, r, n, e in rows]
    text = "\n".join(lines) + "\n"
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "targets.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
