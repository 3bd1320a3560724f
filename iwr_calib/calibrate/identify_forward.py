"""Calibrating the IWR from data under load and/or from several tracker stations (the forward objective).

The pose model is a chain: the IWR's exact kinematics (:class:`~iwr_calib.calibrate.iwr_poses.IWRPoseModel`),
under the rows' wrenches when the file has ``fx..mz`` (:class:`~iwr_calib.calibrate.loads.LoadedPoseModel`:
ten relative compliances ``s`` of q1..q4 and the legs' hose term follow the error model's
parameters; ``docs/stiffness.md``), then in each row's station frame when the file has a
``station`` column (:class:`~iwr_calib.calibrate.station_model.StationPoseModel`: six parameters
per station besides the reference, whose frame is M; ``docs/metrology.md``).  ``stiffness``
chooses which compliances may be fitted (``all``, ``carriage``, ``legs``, ``none``); the
identifiability analysis says which the loads determine and holds the others at nominal.  A
laser tracker's anisotropic noise (``--noise tracker:ALONG,ACROSS``) weights every measured point
by its own covariance in its station's frame.  Registration, outlier search and covariance are
the shared ones.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.calibration_result import Calibration, tangent_covariance, target_fit_statistics
from iwr_calib.calibrate.engine import fit_problem
from iwr_calib.calibrate.fit_start import (closable_subset, idle_joint_notes, registered_error_model,
                                          target_prior_and_fixed)
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.iwr_poses import IWRCompliance, IWRPoseModel
from iwr_calib.calibrate.loads import LoadedPoseModel, has_loads
from iwr_calib.calibrate.station_model import StationPoseModel
from iwr_calib.calibrate.objectives import LASER_TRACKER, Dataset, Noise, Objective
from iwr_calib.calibrate.target_objective import TargetProblem
from iwr_calib.errors import DataError, UserError

#: ``--stiffness`` values: which joints' compliances may be identified.
STIFFNESS_CHOICES = ("all", "carriage", "legs", "none")


def held_stiffness(stiffness: str, n_geometry: int) -> list[int]:
    """Indices (in the loaded model's parameters) of the compliances ``--stiffness`` holds at nominal."""
    if stiffness not in STIFFNESS_CHOICES:
        raise UserError(f"--stiffness {stiffness!r}: choose one of {', '.join(STIFFNESS_CHOICES)}")
    carriage = list(range(n_geometry, n_geometry + 4))
    legs = list(range(n_geometry + 4, n_geometry + 10))
    return {"all": [], "carriage": legs, "legs": carriage, "none": carriage + legs}[stiffness]


def forward_problem(robot, em: EM.ErrorModel, data: Dataset, noise: Noise, layout=None) -> TargetProblem:
    """The forward problem of ``em`` on ``data`` (module docstring): parameters em's, then ``s`` of q1..q4,
    l1..l6 when the data are loaded, then the stations' twists when ``layout`` (a station layout) is given."""
    obj = Objective(data, "forward", noise)
    T0 = data.T_M_T if (data.has_pose and not data.has_targets) else None
    if T0 is not None and layout is not None:          # measured in the stations' frames: the start in M
        T0 = layout.frames[layout.index] @ T0
    model: Any = IWRPoseModel(em, data.q, data.legs, tool_only=not data.has_targets, T0=T0)
    if has_loads(data.wrench):
        model = LoadedPoseModel(model, np.asarray(data.wrench, dtype=float), IWRCompliance(robot.stiffness))
    if layout is not None:
        model = StationPoseModel(model, layout)
    return TargetProblem(model, obj._measured, noise)


def stiffness_words(ident, n_geometry: int, held: list[int] | tuple[int, ...] = (), choice: str = "all") -> str:
    """Which stiffnesses these loads determine, in words: those fitted, those ``--stiffness choice`` holds
    (``held``: their indices in the parameters) and those the loads cannot separate from the geometry."""
    from iwr_calib.model.stiffness import STIFFNESS_NAMES

    names = [("lambda_" if i < 4 else "B_h,") + (STIFFNESS_NAMES[i][1:]) for i in range(10)]
    fitted = [names[i] for i in range(10) if n_geometry + i in ident.identifiable]
    by_option = [names[i] for i in range(10) if n_geometry + i in held]
    lost = [names[i] for i in range(10) if names[i] not in fitted and names[i] not in by_option]
    parts = []
    if fitted:
        parts.append(f"the loads in these data determine {', '.join(fitted)}")
    elif lost:
        parts.append("the loads in these data determine no stiffness")
    if by_option:
        parts.append(f"held at nominal by --stiffness {choice}: {', '.join(by_option)}")
    if lost:
        parts.append(f"held at nominal, not separable from the geometry and the other stiffnesses with these "
                     f"loads: {', '.join(lost)}")
    return "; ".join(parts)


def station_start(robot, data: Dataset, model: str, register, noise: Noise, reference: str | None):
    """``(error model, nominal, registered, layout)``: the robot registered on the reference station's rows,
    every other station's frame by Kabsch of its measured points onto the registered nominal's predictions."""
    from iwr_calib.calibrate.station_model import station_layout
    from iwr_calib.calibrate.stations import register_station, station_names
    from iwr_calib.model import kinematics as K

    assert data.station is not None   # several stations
    labels = np.array([str(x) for x in data.station], dtype=object)
    names = station_names(labels)
    ref = names[0] if reference is None else str(reference)
    if ref not in names:
        raise DataError(f"--reference-station {ref!r}: no row is measured from it (stations: {', '.join(names)})")
    ref_rows = np.nonzero(labels == ref)[0]
    if len(ref_rows) < 3:
        raise DataError(f"station {ref!r} (the reference): {len(ref_rows)} row(s), at least 3 are needed to register "
                        "the robot in its frame")
    em, nominal, do_register = registered_error_model(robot, data.subset(ref_rows), model, register, noise)
    g = em.geometry(em.zero())
    T = K.tool_poses(g, data.q, data.legs, raise_on_failure=False).T_M_T
    if data.targets is not None:
        pred = T[:, None] @ np.asarray(g.targets)[None]
        pp, pm = pred[..., :3, 3], data.targets.position
    else:
        pp, pm = T[:, None, :3, 3], np.asarray(data.position)[:, None]
    frames = {ref: np.eye(4)}
    for name in names:
        if name != ref:
            sel = labels == name
            frames[name] = register_station(pp[sel].reshape(-1, 3), pm[sel].reshape(-1, 3), name)
    return em, nominal, do_register, station_layout(labels, ref, frames)


def forward_analysis(robot, data: Dataset, *, model: str, noise: Noise, register: str | bool, rtol: float,
                     stiffness: str = "all", reference_station: str | None = None):
    """The forward problem of :func:`calibrate_forward` and its identifiability at the start (what
    ``iwr-calib identifiability`` reports and what the fit then frees): ``(closable data, unclosed rows,
    error model, nominal, registered, station layout, problem, Identifiability, held stiffness indices,
    target prior std)``."""
    data, unclosed = closable_subset(robot.geometry, data, "forward")
    layout = None
    if data.station is not None and len(set(map(str, data.station))) > 1:
        em, nominal, do_register, layout = station_start(robot, data, model, register, noise, reference_station)
    else:
        em, nominal, do_register = registered_error_model(robot, data, model, register, noise)
    problem = forward_problem(robot, em, data, noise, layout)
    params = problem.parameters
    n_g = em.n
    target_std, fixed = target_prior_and_fixed(em, data)
    held = held_stiffness(stiffness, n_g) if has_loads(data.wrench) else []
    ident = analyse(problem.jacobian(np.zeros(len(params))), params, rtol=rtol, fixed=sorted(set(fixed) | set(held)),
                    order=EM.drop_preference)
    gauge = EM.platform_gauge(em)
    ident.gauge = None if gauge is None else np.vstack([gauge, np.zeros((len(params) - n_g, gauge.shape[1]))])
    ident.notes.update(idle_joint_notes(em, data))
    for i in held:
        ident.notes[params[i].name] = f"held at nominal by --stiffness {stiffness}"
    return data, unclosed, em, nominal, do_register, layout, problem, ident, held, target_std


def calibrate_forward(robot, data: Dataset, *, model: str = "full", noise: Noise = LASER_TRACKER,
                      register: str | bool = "auto", reject_outliers: bool = True, outlier_threshold: float = 6.0,
                      rtol: float = 1e-8, stiffness: str = "all", prior_std: np.ndarray | None = None,
                      reference_station: str | None = None):
    """Calibrate ``robot`` (an IWR) with the forward objective of the module docstring: a
    :class:`~iwr_calib.calibrate.calibration_result.Calibration` whose parameters end with the compliances
    ``s`` (loaded data) and the stations' twists (several stations); ``stiffness`` holds ``s``,
    ``stations`` the stations' frames."""
    t_start = time.perf_counter()
    n_given = data.n
    data, unclosed, em, nominal, do_register, layout, problem, ident, held, target_std = forward_analysis(
        robot, data, model=model, noise=noise, register=register, rtol=rtol, stiffness=stiffness,
        reference_station=reference_station)
    params = problem.parameters
    n_g = em.n
    loaded = has_loads(data.wrench)
    theta0 = np.zeros(len(params))
    idx = ident.identifiable
    if int(problem.observed.sum()) <= len(idx):
        need = int(np.floor(len(idx) / problem.per_pose)) + 1
        what = " and ".join(w for w, on in (("stiffnesses", loaded), ("station frames", layout is not None)) if on)
        raise DataError(f"{data.n} poses give {int(problem.observed.sum())} residuals for {len(idx)} identifiable "
                        f"parameters of model {model!r} with {what or 'the tracker weights'}: need at least {need} "
                        f"poses, preferably {3 * need} spread over the workspace")
    prior = None
    if target_std is not None or prior_std is not None:
        prior = np.full(len(params), np.inf)
        if target_std is not None:
            prior[:n_g] = target_std
        if prior_std is not None:
            prior = np.where(np.isfinite(prior), prior, np.asarray(prior_std, dtype=float))
    out = fit_problem(problem, idx, theta0=theta0, prior_std=prior, reject_outliers=reject_outliers,
                      outlier_threshold=outlier_threshold)
    theta = out.theta
    n_s = 10 if loaded else 0
    if loaded:
        from iwr_calib.model.stiffness import stiffness_from_s

        stiffness_from_s(theta[n_g:n_g + 10], robot.stiffness)    # a compliance not positive: DataError naming it
    outliers = [{"row": int(data.rows[o["pose"]]), **{k: v for k, v in o.items() if k != "pose"}}
                for o in out.outliers]
    used = Dataset(q=data.q[out.keep], legs=data.legs[out.keep], targets=None if data.targets is None else
                   data.targets.subset(np.nonzero(out.keep)[0]))
    phys = out.used.physical(out.residuals)
    fit: dict = dict(out.stats, n_poses=int(n_given), seconds=time.perf_counter() - t_start,
                     registered_base=bool(do_register), prior=None, unclosed_rows=unclosed)
    if loaded:
        fit["stiffness"] = {"choice": stiffness, "words": stiffness_words(ident, n_g, held, stiffness)}
    if used.targets is not None:
        fit.update(target_fit_statistics(Objective(used, "forward", noise), phys))
    else:
        fit["pos_rms_m"] = float(np.sqrt(np.mean(np.sum(phys[:, :3] ** 2, 1))))
        if phys.shape[1] == 6:
            fit["rot_rms_rad"] = float(np.sqrt(np.mean(np.sum(phys[:, 3:] ** 2, 1))))
    return Calibration(robot_name=robot.name, robot_config=robot.config, model=model, objective="forward",
                       method="lm", noise=noise, parameters=params, theta=theta, std=out.std, identifiability=ident,
                       nominal=nominal, geometry=em.geometry(theta[:n_g]), fit=fit, outliers=outliers,
                       provenance={"source": data.source, "sha256": data.sha256},
                       targets=data.targets.targets if data.targets is not None else (),
                       stiffness=theta[n_g:n_g + 10].copy() if loaded else None,
                       stations=None if layout is None else stations_record(problem.model, theta, out.std, n_g + n_s),
                       covariance=tangent_covariance(em, theta, out, tuple(params[n_g:])))


def stations_record(model: Any, theta: np.ndarray, std: np.ndarray, start: int) -> dict:
    """The stations of a calibration (``model``: its :class:`StationPoseModel`): ``{"reference", "frames":
    {label: T_M_s}, "std": {label: (6,)}}``
    (std of the right twist of each frame, m and rad; the reference's frame is M itself)."""
    F = model.station_frames(theta)
    labels = model.layout.labels
    stds = {labels[0]: np.zeros(6)}
    for i, name in enumerate(labels[1:]):
        stds[name] = std[start + 6 * i:start + 6 * i + 6]
    return {"reference": labels[0], "frames": {name: F[i] for i, name in enumerate(labels)}, "std": stds}


def analyse_forward(robot, data: Dataset, *, model: str = "full", noise: Noise = LASER_TRACKER,
                    register: str | bool = "auto", rtol: float = 1e-8, stiffness: str = "all"):
    """``(Identifiability, "forward", unclosed rows)`` of the problem :func:`calibrate_forward` solves on
    ``data`` (under load: the compliances with the geometry, ``stiffness`` holding some)."""
    data, unclosed, *_, ident, _, _ = forward_analysis(robot, data, model=model, noise=noise, register=register,
                                                       rtol=rtol, stiffness=stiffness)
    return ident, "forward", unclosed
