"""Simulated calibration experiments of the IWR (thesis Ch. 4.1 and 4.3), and its part of ``simulate``.

A "true" robot is the nominal one perturbed by an error vector of an error model
(:mod:`iwr_calib.calibrate.errormodels`): the thesis' preset errors of Tables 3/7/8
(:func:`iwr_calib.calibrate.presets.thesis_errors`), or random errors within the tolerances
(:func:`tolerances`).  Random configurations inside the workspace give the true tool poses; the
leg readings follow from the true robot (inverse kinematics), and the measured poses carry
measurement noise (:mod:`iwr_calib.measure.observation`; the thesis' laser tracker: 0.003 mm and
3e-6 rad standard deviations per axis).

Measured targets (``--targets``: reflectors, probes fixed to the platform) get true placements
``P_k + e`` (points: ``e`` uniform within +/-0.5 mm per axis) or ``P_k exp(tau)`` (frames: +/-0.5
mm, +/-0.1 deg), none for ``known`` targets, with every kind of ``--errors`` but ``none`` (the
thesis has no preset errors for them).

The library API (:func:`simulate`, :class:`Experiment`, :func:`true_errors`, :func:`add_noise`,
:func:`write_dataset`, :func:`truth_dict`) is also importable from its old place,
``iwr_calib.measure.simulate``.  The functions after them are the IWR family's part of the shared
``simulate`` job (:mod:`iwr_calib.jobs.simulate`).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate import presets
from iwr_calib.errors import ConfigError, UserError
from iwr_calib.family.protocol import Prediction, TrueRobot
from iwr_calib.measure.dataset import LASER_TRACKER, Dataset, Noise
from iwr_calib.measure.observation import add_noise, pose_list
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry
from iwr_calib.model.workspace import WorkspaceLimits, sample_configurations

__all__ = ["Experiment", "add_noise", "simulate", "tolerances", "true_errors", "truth_dict", "write_dataset"]

#: Tolerances of the true errors of measured targets (m for positions, rad for rotations).
TARGET_TOLERANCE = {"m": 0.5e-3, "rad": np.deg2rad(0.1)}
#: ``--errors`` values of the IWR.
ERRORS = ("thesis", "random", "none")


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


def _n_target_parameters(model: EM.ErrorModel) -> int:
    """How many of the model's parameters (the last ones) place measured targets."""
    return len(EM.target_parameters(model.nominal))


def tolerances(model: EM.ErrorModel) -> np.ndarray:
    """Tolerance per parameter for random errors: :func:`iwr_calib.calibrate.presets.tolerances` for
    the robot, :data:`TARGET_TOLERANCE` for measured targets."""
    tol = presets.tolerances(model)
    nt = _n_target_parameters(model)
    for j in range(model.n - nt, model.n):
        tol[j] = TARGET_TOLERANCE[model.parameters[j].unit]
    return tol


def true_errors(model: EM.ErrorModel, errors: str, rng: np.random.Generator, targets=()) -> np.ndarray:
    """``"thesis"`` (Tables 3/7/8), ``"random"`` (uniform within :func:`tolerances`) or ``"none"``.

    Measured targets of the model (``targets``: their declarations, for ``known``) get random
    errors unless ``none`` (the thesis has none for them); known targets none.
    """
    nt = _n_target_parameters(model)
    if errors == "thesis":
        robot_part = SimpleNamespace(parameters=model.parameters[:model.n - nt], n=model.n - nt)
        theta = np.concatenate([presets.thesis_errors(robot_part),                 # type: ignore[arg-type]
                                rng.uniform(-1, 1, nt) * tolerances(model)[model.n - nt:]])
    elif errors == "random":
        theta = rng.uniform(-1, 1, model.n) * tolerances(model)
    elif errors == "none":
        theta = np.zeros(model.n)
    else:
        raise UserError(f"unknown errors {errors!r}: thesis, random or none")
    start = model.n - nt
    for t in targets:
        dim = EM.TARGET_DIM[t.kind]
        if t.known:
            theta[start:start + dim] = 0.0
        start += dim
    return theta


def _true_robot(robot, model: str, errors: str, rng: np.random.Generator, targets=(),
                theta_true: np.ndarray | None = None) -> TrueRobot:
    from iwr_calib.measure.targets import with_targets

    nominal = with_targets(robot.geometry, tuple(targets)) if targets else robot.geometry
    em = EM.make_error_model(model, nominal, robot.config)
    theta = true_errors(em, errors, rng, targets) if theta_true is None else np.asarray(theta_true, dtype=float)
    g_true = em.geometry(theta)
    return TrueRobot(robot=robot, model=em.name, theta=theta, parameters=tuple(em.parameters), targets=tuple(targets),
                     true_placements=np.asarray(g_true.targets, dtype=float).reshape(-1, 4, 4),
                     detail=SimpleNamespace(error_model=em, geometry=g_true))


def _sample(robot, truth: TrueRobot, n: int, rng: np.random.Generator,
            limits: WorkspaceLimits = WorkspaceLimits()) -> tuple[np.ndarray, np.ndarray]:
    cfg = sample_configurations(truth.detail.geometry, robot.ranges, n, rng, limits=limits)
    legs = K.leg_lengths(truth.detail.geometry, cfg.q, cfg.T_M_T)
    return np.concatenate([cfg.q, legs], axis=1), cfg.T_M_T


def add_leg_noise(readings: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Readings ``q1..q4,l1..l6 (N, 10)`` with Gaussian noise ``sigma`` (m) on the legs."""
    out = np.array(readings, dtype=float)
    out[:, 4:] = out[:, 4:] + rng.normal(0, sigma, out[:, 4:].shape)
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
    truth = _true_robot(robot, model, errors, rng, theta_true=theta_true)
    readings, T = _sample(robot, truth, n_identification + n_validation, rng, limits)
    measured = add_noise(T, noise, rng)
    if leg_noise > 0:
        readings = add_leg_noise(readings, leg_noise, rng)
    ident = slice(0, n_identification)
    valid = slice(n_identification, None)
    d_id = Dataset(q=readings[ident, :4], legs=readings[ident, 4:], T_M_T=measured[ident])
    d_va = Dataset(q=readings[valid, :4], legs=readings[valid, 4:], T_M_T=measured[valid])
    return Experiment(model=truth.detail.error_model, theta_true=truth.theta, true_geometry=truth.detail.geometry,
                      identification=d_id, validation=d_va, validation_truth=T[valid], identification_truth=T[ident],
                      noise=noise)


def write_dataset(path, data: Dataset, *, force: bool = False, inputs=()):
    """Write a simulated dataset (full poses) as a measurement CSV (SI, quaternions xyzw)."""
    from iwr_calib.measure.csvio import Measurements, write_measurements

    assert data.T_M_T is not None  # simulated datasets carry full poses
    meas = Measurements(q=data.q, legs=data.legs, position=data.T_M_T[:, :3, 3],
                        quat=se3.matrix_to_quat(data.T_M_T[:, :3, :3]))
    return write_measurements(path, meas, force=force, inputs=inputs)


def _parameters(parameters, theta: np.ndarray, equivalent: np.ndarray | None = None) -> list[dict]:
    out = []
    for j, (p, v) in enumerate(zip(parameters, theta)):
        d = dict(p.to_dict(), value=float(v))
        if equivalent is not None:
            d["equivalent"] = float(equivalent[j])
        out.append(d)
    return out


def _true_geometry(robot, geometry: Geometry) -> dict:
    from iwr_calib.model.geometry_config import geometry_to_config

    return geometry_to_config(geometry, robot.config, f"{robot.name}_true")


def truth_dict(robot, ex: Experiment, *, errors: str, seed: int, equivalent: np.ndarray | None = None) -> dict:
    """The ``truth.json`` object of a simulated experiment (true errors, true geometry, true
    validation poses); ``equivalent`` adds the parameters an exact calibration would find."""
    from iwr_calib.files import json_ready

    return json_ready({
        "format": "iwr-calib/simulation-truth", "version": 1, "robot": robot.name, "model": ex.model.name,
        "errors": errors, "seed": seed, "noise": None if ex.noise is None else ex.noise.to_dict(),
        "parameters": _parameters(ex.model.parameters, ex.theta_true, equivalent),
        "true_geometry": _true_geometry(robot, ex.true_geometry),
        "validation_true_poses": pose_list(ex.validation_truth)})


# ---------------------------------------------------------------------------- the simulate job's part
def simulation_model(rob, opts) -> str:
    """The error model of the truth: ``opts.model``, else the thesis' model of the config with
    ``--errors thesis`` (``dh54`` for a DH carriage, else ``poe60``), else ``full``."""
    if opts.errors not in ERRORS:
        raise ConfigError(f"--errors {opts.errors}: the IWR has the simulated errors {', '.join(ERRORS)}")
    thesis_model = "dh54" if "dh" in rob.config["carriage"] else "poe60"
    model = opts.model or (thesis_model if opts.errors == "thesis" else "full")
    if opts.errors == "thesis" and model == "full":
        raise UserError("--errors thesis: the thesis' preset errors exist for its models only; "
                        "use --model dh54, dh36 (with a DH config such as --robot thesis_dh) or poe60")
    return model


def true_robot(rob, opts, rng: np.random.Generator) -> TrueRobot:
    """The true IWR: ``opts.model``'s error model around the nominal geometry (carrying ``opts.targets``)
    at errors :func:`true_errors` drawn from ``rng``."""
    return _true_robot(rob, opts.model, opts.errors, rng, opts.targets)


def sample_readings(rob, truth: TrueRobot, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Readings ``q1..q4,l1..l6 (n, 10)`` of random platform poses inside the leg stroke of the true
    robot (:func:`iwr_calib.model.workspace.sample_configurations`), and those tool poses in M."""
    return _sample(rob, truth, n, rng)


def true_poses(rob, truth: TrueRobot, readings: np.ndarray, *, tool: np.ndarray | None = None,
               wrench: np.ndarray | None = None, stiffness: np.ndarray | None = None) -> Prediction:
    """The true tool and target poses in M (forward kinematics of the true geometry unless ``tool``);
    under ``wrench (N, 6)`` the loaded poses of the true stiffness ``stiffness`` (s of q1..q4, l1..l6)."""
    g = truth.detail.geometry
    readings = np.asarray(readings, dtype=float)
    if wrench is not None:
        from iwr_calib.model.elastostatics import loaded_tool_poses

        T = loaded_tool_poses(g, readings[:, :4], readings[:, 4:], wrench, stiffness, rob.stiffness, tool).T_M_T
    else:
        T = tool if tool is not None else K.tool_poses(g, readings[:, :4], readings[:, 4:]).T_M_T
    P = truth.true_placements
    return Prediction(tool=T, targets=T[:, None] @ P[None], converged=np.ones(len(T), dtype=bool),
                      target_names=tuple(t.name for t in truth.targets),
                      target_kinds=tuple(t.kind for t in truth.targets))


def truth_block(rob, truth: TrueRobot) -> dict:
    """The IWR's keys of ``truth.json``: ``robot`` (the config's name), ``robot_name``, ``parameters``
    (identities and true ``value``, SI), ``true_geometry`` (the true robot as a robot config)."""
    return {"robot": rob.name, "robot_name": rob.name, "parameters": _parameters(truth.parameters, truth.theta),
            "true_geometry": _true_geometry(rob, truth.detail.geometry)}


def true_stiffness(rob, rng: np.random.Generator) -> np.ndarray:
    """Secret relative compliances ``s`` of q1..q4, l1..l6 for a loaded simulation: uniform in
    [-0.4, 0.6] (stiffnesses from 0.63x to 1.67x the robot's nominal)."""
    return rng.uniform(-0.4, 0.6, 10)


def stiffness_truth(rob, s: np.ndarray) -> dict:
    """truth.json's ``stiffness``: ``s`` and per joint the true stiffness (lambda_1..4; the legs' B_h)."""
    from iwr_calib.model.stiffness import STIFFNESS_NAMES, carriage_units, stiffness_from_s

    v = stiffness_from_s(np.asarray(s), rob.stiffness)
    values = np.concatenate([v.carriage, v.hose_bulk])
    units = list(carriage_units()) + ["Pa"] * 6
    return {"s": [float(x) for x in s],
            "joints": [{"joint": n, "quantity": "stiffness" if j < 4 else "hose_bulk_modulus",
                        "value": float(values[j]), "unit": units[j]} for j, n in enumerate(STIFFNESS_NAMES)]}
