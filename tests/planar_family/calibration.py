"""The planar arm's calibration: its pose model for the shared engine, the fit, CAL.json and its schema.

The measured point is the tip (target 1, a point at the tip frame's origin, known): the shared
:class:`~iwr_calib.calibrate.target_objective.TargetProblem` of :class:`PlanarPoseModel` gives the
residuals (x, y, z per pose, divided by the stated noise; z is 0 in the model, so its rows only
carry the noise), :func:`iwr_calib.calibrate.engine.fit_problem` the LM fit, outliers and
covariance, :func:`iwr_calib.calibrate.identifiability.analyse` what is identifiable.  The start is
the closed-form registration (:func:`planar_family.kinematics.register_base`).

CAL.json (``robot: "planar"``): ``format``, ``version``, ``robot``, ``robot_name``, ``links``
(``a1``, ``a2`` nominal, m), ``parameters`` (the shared list: identity, value, std, identifiable),
``noise``, ``fit``, ``identifiability``, ``covariance``, ``provenance``; checked by :data:`SCHEMA`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iwr_calib.calibrate.calschema import FIT, IDENTIFIABILITY, NOISE, PARAMETER
from iwr_calib.errors import ConfigError
from iwr_calib.schema import Number, ListOf, Record, String, Integer, check
from planar_family import kinematics as K

FAMILY_NAME = "planar"
#: Error models: ``full`` (all six parameters), ``lengths`` (the base and the link lengths; offsets held at 0).
MODELS = ("full", "lengths")

SCHEMA = Record(
    required={"robot_name": String(choices=("planar2",)),
              "links": Record(required={"a1": Number(minimum=0.0, unit="m"), "a2": Number(minimum=0.0, unit="m")}),
              "parameters": ListOf(PARAMETER, min_length=K.N_PAR)},
    optional={"format": String(), "version": Integer(), "robot": String(), "noise": NOISE, "fit": FIT,
              "identifiability": IDENTIFIABILITY, "unidentifiable": ListOf(String()), "provenance": Record(nullable=True),
              "covariance": Record(required={"parameters": ListOf(String()), "matrix": ListOf(ListOf(Number()))},
                                   nullable=True)},
)


class PlanarPoseModel:
    """The tip (target 1) of ``q``'s poses as a function of ``theta`` (:class:`~iwr_calib.calibrate.target_objective.PoseModel`)."""

    parameters = K.PARAMETERS

    def __init__(self, rob: K.PlanarRobot, q: np.ndarray):
        self.rob, self.q = rob, np.atleast_2d(np.asarray(q, dtype=float))

    @property
    def n(self) -> int:
        return len(self.q)

    def target_poses(self, theta):
        T = K.tip_poses(self.rob, theta, self.q)
        return T[:, None], np.all(np.isfinite(self.q), axis=1)

    def target_jacobian(self, theta):
        T, G = K.tip_jacobian(self.rob, theta, self.q)
        return T[:, None], G[:, None]

    def subset(self, idx):
        return PlanarPoseModel(self.rob, self.q[np.asarray(idx)])


@dataclass(eq=False)
class PlanarCalibration:
    """A calibration of the planar arm (fresh from :func:`calibrate` or read by :func:`load`)."""

    robot: K.PlanarRobot
    theta: np.ndarray
    std: np.ndarray
    ident: object = None                           # the shared Identifiability of the fit
    fit: dict = field(default_factory=dict)
    noise: object = None
    covariance: dict | None = None
    document: dict = field(default_factory=dict)  # the CAL.json object (a loaded file, or the one written)
    path: Path | None = None
    parameters: tuple = K.PARAMETERS


def problem(rob: K.PlanarRobot, q: np.ndarray, targets, noise):
    """The shared target problem of the tip measured at readings ``q``."""
    from iwr_calib.calibrate.target_objective import TargetProblem

    return TargetProblem(PlanarPoseModel(rob, q), targets, noise)


def calibrate(rob: K.PlanarRobot, data, opts) -> PlanarCalibration:
    """Registration, identifiability and the shared engine's fit of ``data`` (a Dataset with target 1)."""
    from iwr_calib.calibrate.engine import fit_problem
    from iwr_calib.calibrate.identifiability import analyse
    from iwr_calib.calibrate.uncertainty import covariance_record

    td = data.targets
    pb = problem(rob, data.q, td, opts.noise)
    theta0 = K.register_base(rob, data.q, td.position[:, 0])
    held = [2, 3] if opts.model == "lengths" else []
    if held:
        theta0[2] = 0.0                   # the registered yaw is an offset: held at nominal too
    ident = analyse(pb.jacobian(theta0), K.PARAMETERS, fixed=held)
    idx = np.asarray(ident.identifiable, dtype=int)
    out = fit_problem(pb, idx, theta0=theta0, reject_outliers=opts.reject_outliers)
    fit = dict(out.stats, n_poses=int(data.n), n_used=int(out.keep.sum()), unclosed_rows=[])
    fit["outliers"] = [int(data.rows[o["pose"]]) for o in out.outliers if o["rejected"]]
    cov = covariance_record([K.PARAMETERS[i].name for i in out.idx], out.covariance, out.stats["reduced_chi2"],
                            "the planar arm's parameters")
    return PlanarCalibration(robot=rob, theta=out.theta, std=out.std, ident=ident, fit=fit,
                             noise=opts.noise, covariance=cov)


def to_dict(cal: PlanarCalibration, provenance: dict) -> dict:
    from iwr_calib.calibrate.calfile import FORMAT, VERSION, parameters_json

    ident = cal.ident
    return {"format": FORMAT, "version": VERSION, "robot": FAMILY_NAME, "robot_name": cal.robot.name,
            "links": {"a1": cal.robot.a1, "a2": cal.robot.a2},
            "parameters": parameters_json(K.PARAMETERS, cal.theta, cal.std, ident.identifiable),
            "noise": cal.noise.to_dict() if cal.noise is not None else None, "fit": _jsonable(cal.fit),
            "identifiability": ident.to_dict(), "unidentifiable": ident.descriptions(), "covariance": cal.covariance, "provenance": _jsonable(provenance)}


def _jsonable(d):
    return json.loads(json.dumps(d, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def save(cal: PlanarCalibration, path, *, force: bool, inputs, provenance: dict) -> Path:
    from iwr_calib.files import atomic_write_text

    cal.document = to_dict(cal, provenance)
    return atomic_write_text(path, json.dumps(cal.document, indent=1) + "\n", force=force, inputs=inputs)


def load(path) -> PlanarCalibration:
    """A planar CAL.json, checked by :data:`SCHEMA` (one-line :class:`ConfigError` naming the field)."""
    from iwr_calib.calibrate.calfile import read_json

    d = read_json(path)
    if d.get("robot") != FAMILY_NAME:
        raise ConfigError(f"{path}: robot {d.get('robot')!r}: not a calibration of the planar arm")
    check(SCHEMA, d, str(path))
    by_name = {p["name"]: p for p in d["parameters"]}
    missing = [p.name for p in K.PARAMETERS if p.name not in by_name]
    if missing:
        raise ConfigError(f"{path}: parameters: {', '.join(missing)} missing")
    theta = np.array([by_name[p.name]["value"] for p in K.PARAMETERS], dtype=float)
    std = np.array([np.nan if by_name[p.name].get("std") is None else by_name[p.name]["std"] for p in K.PARAMETERS])
    rob = K.PlanarRobot(d["robot_name"], float(d["links"]["a1"]), float(d["links"]["a2"]))
    return PlanarCalibration(robot=rob, theta=theta, std=std, fit=d.get("fit") or {}, document=d, path=Path(path),
                             covariance=d.get("covariance"))
