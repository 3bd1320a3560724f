"""Simulated calibration experiments (thesis Ch. 4.1 and 4.3).

A "true" robot is the nominal one perturbed by an error vector (the thesis' preset errors of
Tables 3/7/8, or random errors at given tolerances).  Random configurations inside the
workspace give the true tool poses; the leg readings follow from the true robot (inverse
kinematics), and the measured poses carry measurement noise (the thesis' laser tracker:
0.003 mm and 3e-6 rad standard deviations per axis).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.model import kinematics as K
from iwr_calib.calibrate import presets
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry
from iwr_calib.errors import UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Dataset, Noise
from iwr_calib.model.workspace import WorkspaceLimits, sample_configurations

if TYPE_CHECKING:
    from iwr_calib.model.robot import Robot


@dataclass
class Experiment:
    """A simulated experiment: truth, identification and validation datasets."""

    model: EM.ErrorModel
    theta_true: np.ndarray
    true_geometry: Geometry
    identification: Dataset
    validation: Dataset
    validation_truth: np.ndarray   # true tool poses of the validation set (N, 4, 4)
    identification_truth: np.ndarray
    noise: Noise | None


def true_errors(model: EM.ErrorModel, errors: str, rng: np.random.Generator) -> np.ndarray:
    """``"thesis"`` (Tables 3/7/8), ``"random"`` (uniform within the tolerances) or ``"none"``."""
    if errors == "thesis":
        return presets.thesis_errors(model)
    if errors == "random":
        return rng.uniform(-1, 1, model.n) * presets.tolerances(model)
    if errors == "none":
        return np.zeros(model.n)
    raise UserError(f"unknown errors {errors!r}: thesis, random or none")


def add_noise(T: np.ndarray, noise: Noise | None, rng: np.random.Generator) -> np.ndarray:
    """Measured poses: position noise in M and rotation noise about the tool axes."""
    if noise is None:
        return T.copy()
    n = len(T)
    out = T @ se3.exp6(np.column_stack([np.zeros((n, 3)), rng.normal(0, noise.rotation, (n, 3))]))
    out[:, :3, 3] += rng.normal(0, noise.position, (n, 3))
    return out


def simulate(robot, *, model: str = "full", errors: str = "random", n_identification: int = 50,
             n_validation: int = 25, noise: Noise | None = LASER_TRACKER, seed: int = 0,
             theta_true: np.ndarray | None = None, limits: WorkspaceLimits = WorkspaceLimits(),
             leg_noise: float = 0.0) -> Experiment:
    """Simulate an experiment on ``robot``; the truth is ``model.geometry(theta_true)``.

    ``limits`` sets the platform excursions of the random poses (wider rotations make leg
    offsets better observable).  ``noise`` perturbs the measured poses (as in the thesis);
    ``leg_noise`` (m, standard deviation) optionally perturbs the leg readings too.
    """
    rng = np.random.default_rng(seed)
    em = EM.make_error_model(model, robot.geometry, robot.config)
    theta = true_errors(em, errors, rng) if theta_true is None else np.asarray(theta_true, dtype=float)
    g_true = em.geometry(theta)
    cfg = sample_configurations(g_true, robot.ranges, n_identification + n_validation, rng, limits=limits)
    legs = K.leg_lengths(g_true, cfg.q, cfg.T_M_T)
    measured = add_noise(cfg.T_M_T, noise, rng)
    if leg_noise > 0:
        legs = legs + rng.normal(0, leg_noise, legs.shape)
    ident = slice(0, n_identification)
    valid = slice(n_identification, None)
    d_id = Dataset(q=cfg.q[ident], legs=legs[ident], T_M_T=measured[ident])
    d_va = Dataset(q=cfg.q[valid], legs=legs[valid], T_M_T=measured[valid])
    return Experiment(model=em, theta_true=theta, true_geometry=g_true, identification=d_id, validation=d_va,
                      validation_truth=cfg.T_M_T[valid], identification_truth=cfg.T_M_T[ident], noise=noise)


def write_dataset(path, data: Dataset, *, force: bool = False, inputs=()):
    """Write a simulated dataset (full poses) as a measurement CSV (SI, quaternions xyzw)."""
    from iwr_calib.measure.csvio import Measurements, write_measurements

    assert data.T_M_T is not None  # simulated datasets carry full poses
    meas = Measurements(q=data.q, legs=data.legs, position=data.T_M_T[:, :3, 3],
                        quat=se3.matrix_to_quat(data.T_M_T[:, :3, :3]))
    return write_measurements(path, meas, force=force, inputs=inputs)


def truth_dict(robot, ex: Experiment, *, errors: str, seed: int, equivalent: np.ndarray | None = None) -> dict:
    """The ``truth.json`` object of a simulated experiment (true errors, true geometry, true
    validation poses); ``equivalent`` adds the parameters an exact calibration would find."""
    from iwr_calib.calibrate.calfile import _clean
    from iwr_calib.model.geometry_config import geometry_to_config

    params = []
    for j, (p, v) in enumerate(zip(ex.model.parameters, ex.theta_true)):
        d = dict(p.to_dict(), value=float(v))
        if equivalent is not None:
            d["equivalent"] = float(equivalent[j])
        params.append(d)
    return _clean({
        "format": "iwr-calib/simulation-truth", "version": 1, "robot": robot.name, "model": ex.model.name,
        "errors": errors, "seed": seed, "noise": None if ex.noise is None else ex.noise.to_dict(),
        "parameters": params,
        "true_geometry": geometry_to_config(ex.true_geometry, robot.config, f"{robot.name}_true"),
        "validation_true_poses": [{"xyz": T[:3, 3].tolist(), "quat": se3.matrix_to_quat(T[:3, :3]).tolist()}
                                  for T in ex.validation_truth]})


def simulate_to_directory(out_dir, *, robot: str | None = None, model: str | None = None, errors: str = "random",
                          n_identification: int = 50, n_validation: int = 25, noise: Noise | None = None,
                          leg_noise: float = 0.0, seed: int = 0, force: bool = False) -> tuple[Robot, Experiment, list]:
    """Simulate a robot and write ``identification.csv``, ``validation.csv`` and ``truth.json`` to ``out_dir``.

    ``model`` defaults to the thesis' model of the config with ``errors="thesis"`` (``dh54`` for a
    DH carriage, else ``poe60``), else ``full``.  Returns the robot, the experiment and the written paths.
    """
    import json
    from pathlib import Path

    from iwr_calib.errors import OutputError, UserError
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.calibrate.pipeline import input_files, robot_for

    rob = robot_for(robot)
    thesis_model = "dh54" if "dh" in rob.config["carriage"] else "poe60"
    model = model or (thesis_model if errors == "thesis" else "full")
    if errors == "thesis" and model == "full":
        raise UserError("--errors thesis: the thesis' preset errors exist for its models only; "
                        "use --model dh54, dh36 (with a DH config such as --robot thesis_dh) or poe60")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory (--out names the output directory)")
    files = [out / "identification.csv", out / "validation.csv", out / "truth.json"]
    inputs = input_files(rob)
    for f in files:
        check_output_path(f, inputs=inputs, force=force)
    ex = simulate(rob, model=model, errors=errors, n_identification=n_identification, n_validation=n_validation,
                  noise=noise, seed=seed, leg_noise=leg_noise)
    write_dataset(files[0], ex.identification, force=force, inputs=inputs)
    write_dataset(files[1], ex.validation, force=force, inputs=inputs)
    truth = truth_dict(rob, ex, errors=errors, seed=seed)
    atomic_write_text(files[2], json.dumps(truth, indent=1) + "\n", force=force, inputs=inputs)
    return rob, ex, files
