"""What a measurement plan achieves, by simulation, for every robot family: the check of a plan's prediction.

A robot of the family is simulated (random geometry errors and secret joint stiffnesses, the
``simulate`` job's family functions, seeded), measured with laser-tracker noise at the planned
poses under their loads, and calibrated the way a user would: the measurement CSV (readings,
measured tool or first target, ``fx..mz``) written and read back, calibrated under load, CAL.json
saved and loaded, ``predict`` at the held-out poses under their loads.  The figure is the RMS of
the calibrated against the true loaded tool positions there (m, in M), which a plan predicts
(``PlanResult.predicted_rms_m``).  Used by ``benchmarks/plan_loads.py`` and the tests.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.family.records import CalibrateOptions, SimulateOptions
from iwr_calib.measure.csv_columns import WRENCH
from iwr_calib.measure.csv_write import write_measurement_csv
from iwr_calib.measure.dataset import LASER_TRACKER
from iwr_calib.measure.observation import add_noise
from iwr_calib.plan.loads import wrench_of

__all__ = ["achieved_rms"]


def achieved_rms(fam, rob, poses, heldout, seed: int, workdir: str | Path, *, force: bool = False) -> float:
    """Held-out loaded-pose RMS position error (m) of a calibration on ``poses`` (plan
    :class:`~iwr_calib.plan.problem.Candidates` carrying their loads) of a robot simulated with ``seed``,
    evaluated at ``heldout``; the files go to ``workdir`` (``measured<seed>.csv``, ``cal<seed>.json``;
    ``force``: replace them)."""
    rng = np.random.default_rng(seed)
    opts = SimulateOptions()
    opts.model = fam.simulation_model(rob, opts)
    true = fam.true_robot(rob, opts, rng)
    s_true = fam.true_stiffness(true.robot, rng)
    W = wrench_of(poses)
    pose = fam.true_poses(rob, true, poses.readings, wrench=W, stiffness=s_true)
    frames = pose.targets if true.targets else pose.tool[:, None]
    labels = [str(t.index) for t in true.targets] or [""]
    kinds = [t.kind for t in true.targets] or ["frame"]
    T = add_noise(frames[:, 0], LASER_TRACKER, rng)[:, None]
    path = Path(workdir) / f"measured{seed}.csv"
    write_measurement_csv(path, fam.reading_names(rob), poses.readings, T[..., :3, 3], T[..., :3, :3], labels, kinds,
                          extra={c: W[:, j] for j, c in enumerate(WRENCH)}, force=force)
    cal = fam.calibrate(rob, fam.read_data(rob, str(path)), CalibrateOptions(noise=LASER_TRACKER, reject_outliers=False))
    cal = fam.load_calibration(fam.save_calibration(cal, Path(workdir) / f"cal{seed}.json", force=force, inputs=[path],
                                                    provenance={}))
    Wh = wrench_of(heldout)
    p_true = fam.true_poses(rob, true, heldout.readings, wrench=Wh, stiffness=s_true).tool[:, :3, 3]
    p_cal = fam.predict(rob, cal, heldout.readings, wrench=Wh).tool[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((p_true - p_cal) ** 2, axis=1))))
