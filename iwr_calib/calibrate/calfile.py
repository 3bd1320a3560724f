"""CAL.json: the calibration file (a contract: keys are kept and extended, never renamed).

Top-level keys: ``format`` ("iwr-calib/calibration"), ``version`` (1), ``robot`` ("iwr"),
``robot_name``, ``robot_config`` (the nominal config it was calibrated from), ``model``,
``objective``, ``method``, ``noise``, ``parameters`` (list of {element, kind, axis, name, unit,
value, std, identifiable}; SI units), ``identifiable`` (names), ``unidentifiable``
(descriptions), ``identifiability`` (rank, condition number, observability indices...),
``fit``, ``outliers`` (1-based data rows with their residuals), ``base`` (pose of the robot
base frame in the measurement frame: ``xyz`` m, ``quat`` xyzw), ``nominal_base``,
``geometry`` (the calibrated robot as a robot config), ``posterior`` (MCMC summary or null),
``history`` (DE convergence), ``provenance`` (data file and hash, versions, seed, time).
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.version import __version__
from iwr_calib.model import se3
from iwr_calib.model.config import ROBOT_FAMILY, validate_config
from iwr_calib.errors import ConfigError
from iwr_calib.model.geometry_config import geometry_from_config, geometry_to_config
from iwr_calib.model.geometry import Geometry
from iwr_calib.files import atomic_write_text, json_ready

FORMAT = "iwr-calib/calibration"
VERSION = 1


def pose_dict(T: np.ndarray) -> dict:
    """A pose ``T (4, 4)`` as CAL.json writes it: ``{"xyz": [x, y, z] (m), "quat": [qx, qy, qz, qw]}``."""
    return {"xyz": [float(x) for x in T[:3, 3]], "quat": [float(x) for x in se3.matrix_to_quat(T[:3, :3])]}


def versions() -> dict:
    import pinocchio
    import scipy

    return {"iwr_calib": __version__, "pinocchio": pinocchio.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "python": platform.python_version()}


def parameters_json(parameters, theta: np.ndarray, std: np.ndarray, identifiable) -> list[dict]:
    """The ``parameters`` list of CAL.json: identity, value and std (SI; None when not finite), identifiable."""
    ids = {int(i) for i in identifiable}
    out = []
    for j, p in enumerate(parameters):
        d = p.to_dict()
        d.update({"value": float(theta[j]), "std": float(std[j]) if np.isfinite(std[j]) else None,
                  "identifiable": j in ids})
        out.append(d)
    return out


def calibration_to_dict(cal, extra_provenance: dict | None = None) -> dict:
    """The CAL.json object of a :class:`~iwr_calib.calibrate.identify.Calibration`."""
    ident = cal.identifiability
    params = parameters_json(cal.parameters, cal.theta, cal.std, ident.identifiable)
    geometry_cfg = geometry_to_config(cal.geometry, cal.robot_config, f"{cal.robot_name}_calibrated",
                                      f"{cal.robot_name} calibrated with model {cal.model} ({cal.method})")
    prov = dict(cal.provenance)
    prov.update(versions())
    prov["created"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    prov.update(extra_provenance or {})
    return json_ready({
        "format": FORMAT, "version": VERSION, "robot": ROBOT_FAMILY, "robot_name": cal.robot_name,
        "robot_config": cal.robot_config, "model": cal.model, "objective": cal.objective, "method": cal.method,
        "noise": cal.noise.to_dict(), "parameters": params,
        "identifiable": [cal.parameters[i].name for i in ident.identifiable],
        "unidentifiable": ident.descriptions(),
        "identifiability": {k: v for k, v in ident.to_dict().items() if k not in ("identifiable", "unidentifiable")},
        "fit": cal.fit, "outliers": cal.outliers, "base": pose_dict(cal.geometry.base),
        "nominal_base": pose_dict(cal.nominal.base), "geometry": geometry_cfg, "posterior": cal.posterior,
        "history": cal.history, "provenance": prov, "targets": targets_of(cal),
        "stiffness": stiffness_block(cal), "stations": stations_block(getattr(cal, "stations", None)),
        "covariance": getattr(cal, "covariance", None)})


def save_calibration(cal, path: str | Path, *, force: bool = False, inputs=(), extra_provenance=None) -> Path:
    """Write CAL.json atomically (refusing to overwrite inputs, or existing files without force)."""
    text = json.dumps(calibration_to_dict(cal, extra_provenance), indent=1)
    return atomic_write_text(path, text + "\n", force=force, inputs=inputs)


@dataclass
class LoadedCalibration:
    """A calibration read back: the raw dict, the calibrated geometry, the nominal config."""

    data: dict
    geometry: Geometry
    robot_config: dict
    path: Path

    @property
    def base(self) -> np.ndarray:
        return self.geometry.base

    @property
    def station_frames(self) -> dict | None:
        """The tracker stations' frames in M of a multi-station calibration (label -> 4x4), else None."""
        return stations_of(self.data)

    @property
    def stiffness(self) -> np.ndarray | None:
        """The identified relative compliances ``s`` of q1..q4, l1..l6 (None: not calibrated under load;
        predictions under load then use the nominal stiffness of ``robot_config``)."""
        block = self.data.get("stiffness")
        return None if not block else np.asarray(block["s"], dtype=float)


def read_json(path: str | Path) -> dict:
    """The JSON object of a calibration file (any robot family); :class:`ConfigError` when it is
    missing, unreadable, nested too deep (:func:`iwr_calib.jsonfile.read_json_file`) or not an
    iwr-calib calibration."""
    from iwr_calib.jsonfile import read_json_file

    path = Path(path)
    try:
        d = read_json_file(path)        # UTF-8 (BOM or not) or UTF-16; size and nesting limits
    except FileNotFoundError:
        raise ConfigError(f"{path}: calibration file not found") from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise ConfigError(f"{path}: not an iwr-calib calibration file "
                          f"(format {d.get('format') if isinstance(d, dict) else None!r})")
    return d


def load_calibration(path: str | Path, expect_robot: str | None = None) -> LoadedCalibration:
    """Read CAL.json; :class:`ConfigError` if malformed, of another version or another robot.

    Every field is checked against :data:`iwr_calib.calibrate.calschema.CALIBRATION_SCHEMA` (types,
    shapes, finiteness, units): a violation names the file and the field.
    """
    if not str(path).strip():      # Path('') is '.', the current directory
        raise ConfigError("calibration: empty path")
    path = Path(path)
    d = read_json(path)
    if d.get("version") != VERSION:
        raise ConfigError(f"{path}: calibration file version {d.get('version')!r} is not supported (this is version {VERSION})")
    if d.get("robot") != ROBOT_FAMILY:
        raise ConfigError(f"{path}: calibration is for robot {d.get('robot')!r}, not {ROBOT_FAMILY!r}")
    for key in ("geometry", "robot_config", "parameters", "base"):
        if key not in d:
            raise ConfigError(f"{path}: calibration file lacks '{key}'")
    from iwr_calib.calibrate.calschema import CALIBRATION_SCHEMA
    from iwr_calib.schema import check

    check(CALIBRATION_SCHEMA, d, str(path))
    geom_cfg = validate_config(d["geometry"], f"{path}: geometry")
    nominal_cfg = validate_config(d["robot_config"], f"{path}: robot_config")
    if expect_robot and nominal_cfg.get("name") != expect_robot:
        raise ConfigError(f"{path}: calibration was made for robot config {nominal_cfg.get('name')!r}, "
                          f"not {expect_robot!r}")
    geometry = geometry_from_config(geom_cfg)
    targets = d.get("targets") or []
    if targets:
        from iwr_calib.measure.targets import Target, with_targets

        if not isinstance(targets, list):
            raise ConfigError(f"{path}: targets: expected a list of targets")
        geometry = with_targets(geometry, tuple(Target.from_dict(
            {k: v for k, v in (x.items() if isinstance(x, dict) else []) if k in ("name", "kind", "placement", "known")},
            f"{path}: targets[{i}]") for i, x in enumerate(targets)))
    return LoadedCalibration(data=d, geometry=geometry, robot_config=nominal_cfg, path=path)


def targets_of(cal) -> list[dict]:
    """The ``targets`` entry of CAL.json: name, kind, placement in T (xyz m, quat xyzw), std of the fit."""
    g = cal.geometry
    if not g.n_targets:
        return []
    declared = {t.name: t for t in getattr(cal, "targets", ())}
    out = []
    for k, name in enumerate(g.target_names):
        P = g.targets[k]
        std = {}
        for j, prm in enumerate(cal.parameters):
            if prm.element == name and np.isfinite(cal.std[j]):
                std[prm.axis] = float(cal.std[j])
        t = declared.get(name)
        out.append({"name": name, "kind": g.target_kinds[k],
                    "placement": {"xyz": [float(x) for x in P[:3, 3]],
                                  "quat": [float(x) for x in se3.matrix_to_quat(P[:3, :3])]},
                    "known": bool(t.known) if t else False,
                    "std": std or None,
                    "prior_std": None if t is None or t.std is None else [float(s) for s in t.std]})
    return out


def stiffness_block(cal) -> dict | None:
    """CAL.json's ``stiffness``: the relative compliances ``s`` of q1..q4, l1..l6 with their std, and per
    joint the stiffness (lambda_1..4 in N/m, N/m, N m/rad, N m/rad; the legs' hose bulk modulus B_h in Pa)
    next to its nominal; None for a calibration of unloaded data."""
    s = getattr(cal, "stiffness", None)
    if s is None:
        return None
    from iwr_calib.model.stiffness import STIFFNESS_NAMES, carriage_units, spec_from_config, stiffness_from_s

    spec = spec_from_config(cal.robot_config.get("stiffness"))
    idx = {p.name: j for j, p in enumerate(cal.parameters)}
    std = np.array([cal.std[idx[f"{n}.compliance"]] for n in STIFFNESS_NAMES])
    ident = {cal.parameters[i].name for i in cal.identifiability.identifiable}
    v = stiffness_from_s(np.asarray(s), spec, np.where(np.isfinite(std), std, np.nan))
    values = np.concatenate([v.carriage, v.hose_bulk])
    stds = np.concatenate([v.carriage_std, v.hose_bulk_std])
    nominal = np.concatenate([spec.carriage, spec.hose_bulk])
    units = list(carriage_units()) + ["Pa"] * 6
    joints = [{"joint": n, "quantity": "stiffness" if j < 4 else "hose_bulk_modulus", "value": float(values[j]),
               "std": float(stds[j]) if np.isfinite(stds[j]) else None, "nominal": float(nominal[j]),
               "unit": units[j], "identified": f"{n}.compliance" in ident} for j, n in enumerate(STIFFNESS_NAMES)]
    return {"parametrization": "s: 1/k = (1 + s) / k_nominal (q1..q4); 1/B_h = (1 + s) / B_h,nominal (l1..l6)",
            "s": [float(x) for x in s], "s_std": [float(x) if np.isfinite(x) else None for x in std],
            "joints": joints, "choice": (cal.fit.get("stiffness") or {}).get("choice"),
            "words": (cal.fit.get("stiffness") or {}).get("words")}


def stations_block(stations: dict | None) -> dict | None:
    """CAL.json's ``stations``: the reference station's label and every station's frame in M (xyz m,
    quat xyzw) with the std of its right twist (tx..rz: m, rad); None for a single station."""
    if not stations:
        return None
    out = {}
    for name, T in stations["frames"].items():
        std = stations["std"].get(name)
        out[name] = dict(pose_dict(T), std=None if std is None else [float(x) if np.isfinite(x) else None for x in std])
    return {"reference": stations["reference"], "frames": out}


def stations_of(data: dict) -> dict | None:
    """The stations' frames of a CAL.json dict: label -> ``T_M_station`` (None for a single station)."""
    block = data.get("stations")
    if not block:
        return None
    return {str(name): se3.pose_from_position_quat(np.asarray(f["xyz"], dtype=float), np.asarray(f["quat"], dtype=float))
            for name, f in block["frames"].items()}


def calibration_targets(cal) -> tuple:
    """The targets a loaded calibration knows (names, kinds, calibrated placements)."""
    from iwr_calib.measure.targets import Target

    g = cal.geometry
    return tuple(Target(name=n, index=int(n[len("target"):]), kind=k, placement=g.targets[j], known=True)
                 for j, (n, k) in enumerate(zip(g.target_names, g.target_kinds)))
