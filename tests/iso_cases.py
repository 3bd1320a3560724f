"""The ISO 9283 tests' calibrated robots: a UR5 (example-robot-data) and an IWR, each simulated with a known truth
and calibrated, their CAL.json written; and the draws of true robots from a calibration's covariance.

Built from the families' public objects and from computations independent of the ISO code (the
simulations' true models, plain forward kinematics of perturbed parameters).
"""

from __future__ import annotations

import types

import numpy as np

#: The UR5's simulated tracker noise (m, rad) and the repeatability of the simulated tests (m, rad).
UR5_NOISE = (20e-6, 40e-6)


def ur5_calibrated(tmp_path, *, n_poses: int = 40, seed: int = 21):
    """A simulated UR5 (0.5 mm / 1 mrad errors per parameter, 20 um / 40 urad tracker noise) calibrated with the
    command line on ``n_poses`` full poses; its true model and its CAL.json read back by the family."""
    from compensation_cases import quiet
    from iwr_calib.calibrate.objectives import Noise
    from iwr_calib.serial.csvdata import write_serial_csv
    from iwr_calib.serial.family import FAMILY
    from iwr_calib.serial.load import example_robot_urdf, load_serial
    from iwr_calib.serial.simulate import simulate_serial

    urdf = str(example_robot_urdf("ur5"))
    robot = load_serial(urdf, "tool0")
    ex = simulate_serial(robot, n_identification=n_poses, n_validation=2, noise=Noise(position=UR5_NOISE[0],
                         rotation=UR5_NOISE[1]), translation_error=0.5e-3, rotation_error=1e-3, seed=seed)
    write_serial_csv(tmp_path / "id.csv", robot, ex.q_id, ex.T_id[:, None, :3, 3], ex.T_id[:, None, :3, :3])
    cal_path = tmp_path / "cal.json"
    quiet("calibrate", tmp_path / "id.csv", "--robot", urdf, "--tip", "tool0", "--out", cal_path, "--noise",
          f"{UR5_NOISE[0]},{UR5_NOISE[1]}")
    cal = FAMILY.load_calibration(cal_path)
    return types.SimpleNamespace(fam=FAMILY, urdf=urdf, robot=robot, ex=ex, cal_path=cal_path, cal=cal, rob=cal.robot)


def iwr_calibrated(tmp_path, *, seed: int = 4):
    """A simulated IWR (random full-model errors, laser-tracker noise, 30 poses) calibrated and written to
    CAL.json, read back by the family; its true geometry."""
    from iwr_calib.calibrate import identify as I
    from iwr_calib.calibrate.calfile import save_calibration
    from iwr_calib.iwr import simulation as S
    from iwr_calib.iwr.family import FAMILY
    from iwr_calib.measure.dataset import LASER_TRACKER
    from iwr_calib.model.robot import load_robot

    robot = load_robot("iwr")
    ex = S.simulate(robot, model="full", errors="random", n_identification=30, n_validation=1, noise=LASER_TRACKER,
                    seed=seed)
    fresh = I.calibrate(robot, ex.identification, model="full")
    cal_path = save_calibration(fresh, tmp_path / "iwr_cal.json")
    cal = FAMILY.load_calibration(cal_path)
    return types.SimpleNamespace(fam=FAMILY, robot=robot, ex=ex, cal_path=cal_path, cal=cal, rob=robot)


def true_tip_positions(case, readings: np.ndarray, draws: int, rng: np.random.Generator) -> np.ndarray:
    """``(draws, N, 3)`` tip positions in M at ``readings`` of true UR5s drawn from the calibration's parameter
    covariance (``theta_true = theta_cal + d``, ``d ~ N(0, C)``), by plain forward kinematics of each perturbed
    model (no Jacobian), minus the calibrated model's."""
    from iwr_calib.calibrate.uncertainty import read_covariance

    cal, rob = case.cal, case.rob
    C = read_covariance(cal.data["covariance"], [p.name for p in rob.parameters])
    w, V = np.linalg.eigh(C)
    L = V * np.sqrt(np.clip(w, 0.0, None))
    p0 = rob.target_poses(readings, model=cal.model, tip=True)[:, -1, :3, 3]
    out = np.empty((draws, len(readings), 3))
    for m in range(draws):
        theta = cal.theta + L @ rng.standard_normal(len(w))
        model = rob.perturbed_model(theta, cal.base_registered)
        out[m] = rob.target_poses(readings, model=model, tip=True)[:, -1, :3, 3] - p0
    return out
