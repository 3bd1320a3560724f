"""Round trips with NONZERO joint offsets: geometry -> robot config -> YAML/URDF -> geometry,
and CAL.json save -> load (deploy/export.py, calibrate/calfile.py).

Zero offsets hide an offset that is dropped, doubled or given the wrong sign; here every
carriage joint and leg has its own offset, the base is rotated, and the check is independent
of the writer: the kinematics of the read-back robot (our batched kinematics AND Pinocchio's
forward kinematics of the exported URDF) at given readings.
"""

from __future__ import annotations

import json

import numpy as np

from iwr_calib.calibrate.errormodels import drop_preference
import pinocchio as pin
import pytest
import yaml

from iwr_calib.calibrate import calfile
from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.identify import Calibration
from iwr_calib.calibrate.objectives import LASER_TRACKER
from iwr_calib.deploy import export
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.config import validate_config
from iwr_calib.model.robot import load_robot

OFFSETS = np.array([1.5e-3, -2.5e-3, 0.03, -0.05])        # m, m, rad, rad
LEG_OFFSETS = np.array([1e-3, -2e-3, 3e-4, -4e-4, 5e-4, 6e-3])
READINGS_Q = np.array([[0.0, 0.0, 0.0, 0.0], [0.3, -0.2, 0.5, -0.4], [0.05, 0.4, -1.0, 0.7]])


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def geom(robot):
    g = robot.geometry.copy(joint_offsets=OFFSETS, leg_offsets=robot.geometry.leg_offsets + LEG_OFFSETS,
                            base=se3.exp6(np.array([0.2, -0.1, 0.05, 0.01, -0.02, 0.3])))
    return EM.apply_tangent(g, np.random.default_rng(4).uniform(-1, 1, EM.N_TANGENT) * 2e-4)


def _assert_same_geometry(a, b, atol=1e-12):
    for f in ("base", "placements", "joint_offsets", "tip", "A", "B", "leg_offsets", "home"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=atol, err_msg=f)
    assert tuple(a.kinds) == tuple(b.kinds) and tuple(a.axis_names) == tuple(b.axis_names)


def _poses(g, robot):
    """Carriage poses and tool poses of fixed readings (the legs of a platform pose near home)."""
    H = K.carriage_poses(g, READINGS_Q)
    T = H @ robot.geometry.home @ se3.exp6(np.array([0.01, 0.0, 0.05, 0.02, 0.0, -0.03]))
    return H, T


def test_offsets_act_on_the_kinematics(robot, geom):
    """The offsets are not inert (else a round trip that drops them would pass)."""
    g0 = geom.copy(joint_offsets=np.zeros(4))
    assert np.max(np.abs(K.carriage_poses(geom, READINGS_Q) - K.carriage_poses(g0, READINGS_Q))) > 1e-3
    # model joint value = reading + offset: a reading shifted by -offset gives the zero-offset pose
    np.testing.assert_allclose(K.carriage_poses(geom, READINGS_Q - geom.joint_offsets), K.carriage_poses(g0, READINGS_Q),
                               atol=1e-14)


def test_config_round_trip_keeps_offsets(robot, geom):
    cfg = export.geometry_to_config(geom, robot.config, "rt")
    assert [j["offset"] for j in cfg["carriage"]["joints"]] == pytest.approx(list(geom.joint_offsets), abs=1e-15)
    assert np.all(np.abs(geom.joint_offsets - OFFSETS) < 1e-3) and np.all(np.abs(geom.joint_offsets) > 1e-3)
    _assert_same_geometry(export.geometry_from_config(cfg), geom)
    text = export.config_yaml(cfg, header="round trip\nsecond line")
    assert text.startswith("# round trip\n# second line\n")
    back = export.geometry_from_config(validate_config(yaml.safe_load(text), "rt"))
    _assert_same_geometry(back, geom)


def test_export_and_reload_with_offsets(robot, geom, tmp_path):
    yaml_path, urdf_path = export.export_robot(geom, robot.config, tmp_path, "rt")
    r2 = load_robot(yaml_path)
    _assert_same_geometry(r2.geometry, geom, atol=1e-11)
    H, T = _poses(geom, robot)
    np.testing.assert_allclose(K.carriage_poses(r2.geometry, READINGS_Q), H, atol=1e-11)
    legs = K.leg_lengths(geom, READINGS_Q, T)
    np.testing.assert_allclose(K.leg_lengths(r2.geometry, READINGS_Q, T), legs, atol=1e-11)
    # Pinocchio's forward kinematics of the exported URDF, joint values = readings
    model = r2.model
    data = model.createData()
    fid = r2.hexapod_base_frame
    for k, qk in enumerate(READINGS_Q):
        pin.framesForwardKinematics(model, data, r2.configuration(np.concatenate([qk, legs[k]])))
        np.testing.assert_allclose(data.oMf[fid].homogeneous, H[k], atol=1e-10, err_msg=str(k))
    assert "<robot" in urdf_path.read_text()


def _calibration(robot, geom):
    em = EM.make_error_model("full", robot.geometry, robot.config)
    J = np.random.default_rng(0).normal(size=(100, em.n))
    J[:, 0] = J[:, 1]   # one unidentifiable direction
    ident = analyse(J, em.parameters, order=drop_preference)
    theta = EM.tangent_between(robot.geometry, geom)
    std = np.full(em.n, 1e-5)
    std[ident.dropped] = np.nan
    return Calibration(robot_name="iwr", robot_config=robot.config, model="full", objective="inverse", method="lm",
                       noise=LASER_TRACKER, parameters=em.parameters, theta=theta, std=std, identifiability=ident,
                       nominal=robot.geometry, geometry=geom, fit={"n_poses": 3, "chi2": 1.5},
                       outliers=[{"row": 2, "score": 9.5}], provenance={"source": "x.csv", "sha256": "0" * 64})


def test_calibration_file_round_trip_with_offsets(robot, geom, tmp_path):
    cal = _calibration(robot, geom)
    path = calfile.save_calibration(cal, tmp_path / "CAL.json")
    loaded = calfile.load_calibration(path, expect_robot="iwr")
    _assert_same_geometry(loaded.geometry, geom, atol=1e-12)
    np.testing.assert_allclose(loaded.base, geom.base, atol=1e-12)
    d = json.loads(path.read_text())
    assert d["format"] == "iwr-calib/calibration" and d["version"] == 1 and d["robot"] == "iwr"
    vals = {p["name"]: p for p in d["parameters"]}
    for j, p in enumerate(cal.parameters):
        assert vals[p.name]["value"] == pytest.approx(cal.theta[j], abs=1e-15)
    for k in range(4):
        assert vals[f"q{k + 1}.offset"]["value"] == pytest.approx(
            geom.joint_offsets[k] - robot.geometry.joint_offsets[k], abs=1e-12)
    dropped = cal.parameters[cal.identifiability.dropped[0]].name
    assert vals[dropped]["std"] is None and vals[dropped]["identifiable"] is False
    assert sum(p["identifiable"] for p in d["parameters"]) == cal.identifiability.rank
    # base as xyz + quaternion (xyzw), nominal base separately
    q = np.array(d["base"]["quat"])
    np.testing.assert_allclose(se3.quat_to_matrix(q), geom.base[:3, :3], atol=1e-12)
    np.testing.assert_allclose(d["base"]["xyz"], geom.base[:3, 3], atol=1e-15)
    np.testing.assert_allclose(d["nominal_base"]["xyz"], robot.geometry.base[:3, 3], atol=1e-15)
    assert d["outliers"] == [{"row": 2, "score": 9.5}]
    H, _ = _poses(geom, robot)
    np.testing.assert_allclose(K.carriage_poses(loaded.geometry, READINGS_Q), H, atol=1e-11)
    with pytest.raises(Exception, match="another|not"):
        calfile.load_calibration(path, expect_robot="thesis_dh")


def test_export_calibration_with_offsets_and_default_name(robot, geom, tmp_path):
    cal = _calibration(robot, geom)
    cal.robot_name = "my iwr"          # the geometry is named "<robot_name>_calibrated"
    path = calfile.save_calibration(cal, tmp_path / "CAL.json")
    out = export.export_calibration(path, tmp_path / "out")
    stems = ("{}.yaml", "{}.urdf", "{}_loops.yaml", "{}.xml")  # config, URDF, loops, MJCF (issue 14)
    assert [p.name for p in out] == [s.format("my_iwr_calibrated") for s in stems]
    _assert_same_geometry(load_robot(out[0]).geometry, geom, atol=1e-11)
    named = export.export_calibration(path, tmp_path / "out", name="cell-7")
    assert [p.name for p in named] == [s.format("cell-7") for s in stems]
    with pytest.raises(Exception, match="plain file name"):
        export.export_calibration(path, tmp_path / "out", name="../x")
