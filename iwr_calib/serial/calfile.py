"""CAL.json of a serial robot (a contract: keys are kept and extended, never renamed).

Top-level keys: ``format`` ("iwr-calib/calibration"), ``version`` (1), ``robot`` ("serial"),
``robot_name``, ``urdf`` ({``source``: "example-robot-data:<name>" or the URDF path, ``sha256``}),
``tip`` (the tip frame), ``joints`` (moving joints, reading order), ``joint_kinds``, ``q_locked``
(source-model configuration of the other joints), ``model`` (full | offsets), ``method`` (lm |
map), ``noise``, ``targets`` (list of {``name``, ``kind`` point|frame, ``column`` k of xk..,
``placement`` {xyz, quat} nominal in the tip frame, ``std``}), ``base_registered`` (closed-form
``T_M_W``, {xyz, quat}), ``base`` (calibrated ``T_M_W``), ``parameters`` (list of {element,
kind, axis, name, unit, value, std, identifiable}; SI), ``identifiable``, ``unidentifiable``,
``identifiability``, ``prior`` (null for ``--prior none``, else {scale, scales per group,
selected_by, cv_rms_m, std per parameter name, cross_validation}: :func:`~iwr_calib.serial.priors.choose_prior`),
``fit``, ``outliers`` (1-based data rows), ``provenance``.

The calibrated model is ``SerialRobot.perturbed_model(theta, base_registered)`` of the robot
rebuilt from ``urdf``/``tip``/``joints``/``q_locked`` (:func:`load_serial_calibration`).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.calibrate.calfile import FORMAT, VERSION, parameters_json, pose_dict, read_json, versions
from iwr_calib.calibrate.calfile import stations_block, stations_of
from iwr_calib.errors import ConfigError, UserError
from iwr_calib.files import atomic_write_text, file_sha256, json_ready
from iwr_calib.model import se3
from iwr_calib.serial.calibration import SerialCalibration
from iwr_calib.serial.robot import SerialRobot

FAMILY = "serial"


def _pose(d: dict, where: str) -> np.ndarray:
    try:
        return se3.pose_from_position_quat(np.array(d["xyz"], dtype=float), np.array(d["quat"], dtype=float))
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"{where}: not a pose {{xyz, quat}} ({err})") from None


def serial_calibration_dict(cal: SerialCalibration, *, kinds: list[str], numbers: list[int],
                            data_rows: np.ndarray | None = None, prior: dict | None = None,
                            known: dict | None = None,
                            extra_provenance: dict | None = None) -> dict:
    """The CAL.json object of a :class:`SerialCalibration` (``kinds``/``numbers``: the targets' CSV)."""
    from iwr_calib.serial.load import source_urdf

    rob, ident = cal.robot, cal.identifiability
    params = parameters_json(cal.parameters, cal.theta, cal.std, cal.identified)
    try:
        urdf = source_urdf(rob)
        sha = file_sha256(urdf) if urdf.is_file() else None
    except ConfigError:
        sha = None
    rows = np.arange(1, cal.fit["n_poses"] + 1) if data_rows is None else np.asarray(data_rows)
    outliers = [dict(o, row=int(rows[o["index"]])) for o in cal.outliers]
    known = known or {}
    targets = [{"name": f"target{k}", "kind": kind, "column": int(k), "placement": pose_dict(P),
                "known": bool(known.get(k, (False, None))[0]), "std": known.get(k, (False, None))[1]}
               for k, kind, P in zip(numbers, kinds, rob.target_placements)]
    prov = dict(versions(), created=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    prov.update(extra_provenance or {})
    return json_ready({
        "format": FORMAT, "version": VERSION, "robot": FAMILY, "robot_name": rob.name,
        "urdf": {"source": rob.source, "sha256": sha}, "tip": rob.tool_frame, "joints": rob.joint_names,
        "joint_kinds": rob.kinds, "q_locked": rob.q_locked, "model": cal.model_name,
        "method": "map" if cal.prior_std is not None else "lm", "noise": cal.noise.to_dict(), "targets": targets,
        "base_registered": pose_dict(cal.base_registered), "base": pose_dict(cal.base), "parameters": params,
        "identifiable": [cal.parameters[i].name for i in cal.identified],
        "unidentifiable": ident.descriptions(),
        "identifiability": {k: v for k, v in ident.to_dict().items() if k not in ("identifiable", "unidentifiable")},
        "prior": prior, "fit": cal.fit, "outliers": outliers, "provenance": prov,
        "stiffness": serial_stiffness_block(cal), "stations": stations_block(cal.stations),
        "covariance": cal.covariance})


def serial_stiffness_block(cal) -> dict | None:
    """CAL.json's ``stiffness`` of a serial calibration under load: ``s`` (1/k = (1 + s) / k_nominal) with its
    std and per joint the stiffness (N m/rad or N/m) next to the nominal; None without loads."""
    s = cal.stiffness
    if s is None:
        return None
    from iwr_calib.serial.loads import nominal_stiffness

    rob = cal.robot
    cols = [i for i, p in enumerate(cal.parameters) if p.kind == "compliance"]
    std = cal.std[cols]
    k0 = nominal_stiffness(rob)
    ident = {int(i) for i in cal.identified}
    joints = []
    for j, (nm, kind) in enumerate(zip(rob.joint_names, rob.kinds)):
        k = k0[j] / (1.0 + s[j]) if 1.0 + s[j] > 0 else float("nan")
        joints.append({"joint": nm, "quantity": "stiffness", "value": float(k) if np.isfinite(k) else None,
                       "std": float(k0[j] / (1.0 + s[j]) ** 2 * std[j]) if np.isfinite(std[j]) and np.isfinite(k) else None,
                       "nominal": float(k0[j]), "unit": "N/m" if kind == "prismatic" else "N m/rad",
                       "identified": cols[j] in ident})
    return {"parametrization": "s: 1/k = (1 + s) / k_nominal per moving joint", "s": [float(x) for x in s],
            "s_std": [float(x) if np.isfinite(x) else None for x in std], "joints": joints}


def save_serial_calibration(d: dict, path, *, force: bool = False, inputs=()) -> Path:
    """Write a serial CAL.json dict atomically."""
    return atomic_write_text(path, json.dumps(d, indent=1) + "\n", force=force, inputs=inputs)


@dataclass
class LoadedSerialCalibration:
    """A serial calibration read back: the raw dict, the robot, ``theta`` and the registered base."""

    data: dict
    robot: SerialRobot
    theta: np.ndarray
    base_registered: np.ndarray
    path: Path

    @property
    def model(self):
        """The calibrated ``pin.Model`` (world frame = M, with the target frames)."""
        return self.robot.perturbed_model(self.theta, self.base_registered)

    @property
    def target_kinds(self) -> list[str]:
        return [t["kind"] for t in self.data["targets"]]

    @property
    def target_numbers(self) -> list[int]:
        return [int(t["column"]) for t in self.data["targets"]]

    @property
    def position_only(self) -> bool:
        return "frame" not in self.target_kinds

    @property
    def station_frames(self) -> dict | None:
        """The tracker stations' frames in M of a multi-station calibration (label -> 4x4), else None."""
        return stations_of(self.data)

    @property
    def stiffness(self) -> np.ndarray | None:
        """The identified relative compliances ``s`` of the joints (None: calibrated without loads)."""
        block = self.data.get("stiffness")
        return None if not block else np.asarray(block["s"], dtype=float)


def load_serial_calibration(path) -> LoadedSerialCalibration:
    """Read a serial CAL.json and rebuild its robot; :class:`ConfigError` if malformed.

    Checked: every field (:data:`~iwr_calib.serial.calschema.SERIAL_CALIBRATION_SCHEMA`), and that
    the URDF still has the SHA-256 recorded at calibration (``urdf.sha256``, when recorded).
    """
    from iwr_calib.schema import check
    from iwr_calib.serial.calschema import SERIAL_CALIBRATION_SCHEMA
    from iwr_calib.serial.load import load_serial, source_urdf

    path = Path(path)
    d = read_json(path)
    if isinstance(d.get("version"), bool) or d.get("version") != VERSION:
        raise ConfigError(f"{path}: calibration file version {d.get('version')!r} is not supported")
    if d.get("robot") != FAMILY:
        raise ConfigError(f"{path}: calibration is for robot family {d.get('robot')!r}, not {FAMILY!r}")
    check(SERIAL_CALIBRATION_SCHEMA, d, str(path))
    if len(set(d["joints"])) != len(d["joints"]):
        raise ConfigError(f"{path}: joints: a joint is named twice ({', '.join(d['joints'])})")
    src = d["urdf"]["source"]
    P = np.stack([_pose(t["placement"], f"{path}: targets") for t in d["targets"]])
    try:
        robot = load_serial(src, d["tip"], joints=d["joints"], q_locked=d.get("q_locked"), target_placements=P)
        sha = d["urdf"].get("sha256")
        urdf = source_urdf(robot)
        if sha is not None and urdf.is_file() and file_sha256(urdf) != sha:
            raise ConfigError(f"the URDF {urdf} has changed since the calibration (sha256 {file_sha256(urdf)[:12]}..., "
                              f"the calibration's urdf.sha256 {sha[:12]}...): its numbers belong to the old robot; "
                              "calibrate again (or restore the URDF)")
    except UserError as err:
        msg = str(err)
        raise type(err)(msg if msg.startswith(f"{path}:") else f"{path}: {msg}") from None
    if robot.joint_names != list(d["joints"]):
        raise ConfigError(f"{path}: the URDF {src} no longer has the joints {d['joints']}")
    by_name = {p["name"]: p["value"] for p in d["parameters"]}
    theta = np.zeros(robot.n_parameters)
    for i, p in enumerate(robot.parameters):
        v = by_name.get(p.name)
        if v is None:
            raise ConfigError(f"{path}: parameters: parameter {p.name!r} is missing")
        theta[i] = float(v)
    return LoadedSerialCalibration(data=d, robot=robot, theta=theta,
                                   base_registered=_pose(d["base_registered"], f"{path}: base_registered"), path=path)
