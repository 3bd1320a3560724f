"""The robot in other tools (issue 14): exported URDF / loops / MJCF, ``predict --joints``, the bare xacro.

Every check feeds the joint values that ``predict --joints`` writes into a model read by another
library (MuJoCo, yourdfpy, Pinocchio's URDF and MJCF readers) and compares the tool with the
pose ``predict`` computed by iwr-calib's own closed-loop kinematics (Newton on the six leg
equations, :mod:`iwr_calib.model.kinematics`), and the loop closures with MuJoCo's own positions.
"""

from __future__ import annotations

import contextlib
import csv
import io
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import iwr_calib.cli as cli
from iwr_calib.deploy.export import export_geometry, exported_robot
from iwr_calib.iwr.simulation import simulate, write_dataset
from iwr_calib.model.config import ROBOTS_DIR, XACRO_PATH
from iwr_calib.model.jointstate import joint_states
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations

mujoco = pytest.importorskip("mujoco")
yourdfpy = pytest.importorskip("yourdfpy")

N = 12
TOL = 1e-9


def call(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
    assert rc == 0, err.getvalue()
    return out.getvalue()


def read_rows(path: Path) -> list[dict[str, float]]:
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def pose_of(row: dict) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(row["qw"], row["qx"], row["qy"], row["qz"]).matrix()
    T[:3, 3] = [row["x"], row["y"], row["z"]]
    return T


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def chain(robot, tmp_path_factory):
    """A calibration of a small simulated experiment; nominal and calibrated exports and
    ``predict --joints`` of random readings with both."""
    d = tmp_path_factory.mktemp("models")
    ex = simulate(robot, n_identification=14, n_validation=4, seed=11)
    ident = write_dataset(d / "ident.csv", ex.identification)
    call("calibrate", ident, "--out", d / "cal.json", "--quiet")
    conf = sample_configurations(robot.geometry, robot.ranges, N, seed=5)
    readings = d / "readings.csv"
    with open(readings, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"])
        w.writerows([[repr(float(x)) for x in r] for r in conf.readings()])
    out = {}
    call("export", "--nominal", "--out", d / "nominal")
    call("export", d / "cal.json", "--out", d / "calibrated")
    call("predict", readings, "--out", d / "nominal.csv", "--joints")
    call("predict", readings, "--calibration", d / "cal.json", "--out", d / "calibrated.csv", "--joints")
    out["nominal"] = (d / "nominal" / "iwr", read_rows(d / "nominal.csv"))
    out["calibrated"] = (d / "calibrated" / "iwr_calibrated", read_rows(d / "calibrated.csv"))
    out["dir"] = d
    return out


KINDS = ["nominal", "calibrated"]


def test_exported_files_and_joint_columns(chain, robot):
    for kind in KINDS:
        stem, rows = chain[kind]
        for suffix in (".yaml", ".urdf", "_loops.yaml", ".xml"):
            text = Path(f"{stem}{suffix}").read_text()
            assert str(ROBOTS_DIR) not in text and str(chain["dir"]) not in text  # no machine paths
        names = [robot.model.names[j] for j in range(1, robot.model.njoints)]
        assert set(names) <= set(rows[0])  # one column per joint of the 25-DOF tree, named as the joints
        assert len(names) == 25
    # the calibrated robot really differs from the nominal one
    nominal, calibrated = chain["nominal"][1], chain["calibrated"][1]
    assert max(abs(a["x"] - b["x"]) for a, b in zip(nominal, calibrated)) > 1e-4


@pytest.mark.parametrize("kind", KINDS)
def test_mujoco_round_trip(chain, kind):
    stem, rows = chain[kind]
    m = mujoco.MjModel.from_xml_path(f"{stem}.xml")
    d = mujoco.MjData(m)
    names = [m.joint(i).name for i in range(m.njnt)]
    assert m.neq == 5 and all(m.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT for e in range(m.neq))
    urdf_joints = [j.name for j in yourdfpy.URDF.load(f"{stem}.urdf", load_meshes=False).robot.joints
                   if j.type != "fixed"]
    assert sorted(names) == sorted(urdf_joints)
    tool = m.body("tool").id
    worst_loop = worst_tool = 0.0
    for row in rows:
        d.qpos[:] = [row[n] for n in names]
        mujoco.mj_kinematics(m, d)
        for e in range(m.neq):
            worst_loop = max(worst_loop, np.linalg.norm(d.site_xpos[m.eq_obj1id[e]] - d.site_xpos[m.eq_obj2id[e]]))
        T = pose_of(row)
        worst_tool = max(worst_tool, np.linalg.norm(d.xpos[tool] - T[:3, 3]),
                         np.linalg.norm(d.xmat[tool].reshape(3, 3) - T[:3, :3]))
    assert worst_loop < TOL
    assert worst_tool < TOL
    # the configuration MuJoCo starts from (qpos0 = 0) leaves the loops open by centimetres: the
    # check above is not trivially satisfied
    mujoco.mj_resetData(m, d)
    mujoco.mj_kinematics(m, d)
    assert max(np.linalg.norm(d.site_xpos[m.eq_obj1id[e]] - d.site_xpos[m.eq_obj2id[e]]) for e in range(m.neq)) > 1e-2


def test_mujoco_passive_simulation_keeps_loops_closed(chain):
    stem, _ = chain["nominal"]
    m = mujoco.MjModel.from_xml_path(f"{stem}.xml")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    q0 = d.qpos.copy()
    worst = 0.0
    for _ in range(300):  # 0.3 s under gravity, no actuation
        mujoco.mj_step(m, d)
        worst = max(worst, max(np.linalg.norm(d.site_xpos[m.eq_obj1id[e]] - d.site_xpos[m.eq_obj2id[e]])
                               for e in range(m.neq)))
    assert np.max(np.abs(d.qpos - q0)) > 0.1  # the robot did move (it falls)
    assert worst < 1e-4


@pytest.mark.parametrize("kind", KINDS)
def test_urdf_readers_put_the_tool_where_predict_says(chain, kind):
    stem, rows = chain[kind]
    ur = yourdfpy.URDF.load(f"{stem}.urdf", load_meshes=False)
    model = pin.buildModelFromUrdf(f"{stem}.urdf")
    data = model.createData()
    tool = model.getFrameId("tool")
    worst = 0.0
    for row in rows:
        T = pose_of(row)
        ur.update_cfg({n: row[n] for n in ur.actuated_joint_names})
        worst = max(worst, np.max(np.abs(ur.get_transform("tool", "world") - T)))
        q = np.array([row[model.names[j]] for j in range(1, model.njoints)])
        pin.framesForwardKinematics(model, data, q)
        worst = max(worst, np.max(np.abs(data.oMf[tool].homogeneous - T)))
    assert worst < TOL


@pytest.mark.parametrize("kind", KINDS)
def test_pinocchio_mjcf_reader_with_constraints(chain, kind):
    """What Pinocchio's own MJCF reader makes of the file (docs/export.md states it)."""
    stem, rows = chain[kind]
    model, points, frames = pin.buildModelAndConstraintsFromMJCF(f"{stem}.xml")
    assert model.nq == 25 and len(points) == 5 and len(frames) == 0
    data = model.createData()
    worst_loop = worst_tool = 0.0
    for row in rows[:4]:
        q = np.array([row[model.names[j]] for j in range(1, model.njoints)])
        pin.framesForwardKinematics(model, data, q)
        worst_tool = max(worst_tool, np.max(np.abs(data.oMf[model.getFrameId("tool", pin.BODY)].homogeneous
                                                   - pose_of(row))))
        for c in points:
            cd = c.createData()
            c.calc(model, data, cd)
            worst_loop = max(worst_loop, np.linalg.norm(cd.constraint_position_error))
    assert worst_tool < TOL
    assert worst_loop < TOL


def test_predict_joints_is_the_python_api(chain, robot, tmp_path):
    from iwr_calib.jobs.predict import predict_file

    pred = predict_file(str(chain["dir"] / "readings.csv"), str(tmp_path / "p.csv"), joints=True)
    rows = chain["nominal"][1]
    readings = np.array([[r[n] for n in ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")] for r in rows])
    states = joint_states(robot, readings)
    assert pred.joint_names == states.names
    np.testing.assert_array_equal(pred.q, states.q)
    np.testing.assert_allclose(states.q[:, robot.actuated_idx_q], readings, rtol=0, atol=0)
    assert np.all(states.converged) and np.max(states.residual) < 1e-12


def test_target_frames_in_urdf_and_mjcf(robot, tmp_path):
    rng = np.random.default_rng(3)
    geom = robot.geometry.copy(A=robot.geometry.A + rng.normal(0, 1e-3, (6, 3)))
    targets = []
    for k in range(2):
        T = np.eye(4)
        T[:3, :3] = pin.exp3(rng.normal(0, 0.5, 3))
        T[:3, 3] = rng.normal(0, 0.1, 3)
        targets.append((f"target{k + 1}", T))
    paths = export_geometry(geom, robot.config, tmp_path, "cell", targets=targets)
    assert [p.name for p in paths] == ["cell.yaml", "cell.urdf", "cell_loops.yaml", "cell.xml"]
    rob = exported_robot(geom, robot.config, "cell")
    conf = sample_configurations(geom, robot.ranges, 3, seed=1)
    states = joint_states(rob, conf.readings())
    ur = yourdfpy.URDF.load(str(tmp_path / "cell.urdf"), load_meshes=False)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "cell.xml"))
    d = mujoco.MjData(m)
    names = [m.joint(i).name for i in range(m.njnt)]
    for j in range(3):
        values = states.as_dict(j)
        ur.update_cfg({n: values[n] for n in ur.actuated_joint_names})
        d.qpos[:] = [values[n] for n in names]
        mujoco.mj_kinematics(m, d)
        for name, T in targets:
            expected = conf.T_M_T[j] @ T
            np.testing.assert_allclose(ur.get_transform(name, "world"), expected, atol=TOL)
            b = m.body(name).id
            np.testing.assert_allclose(d.xpos[b], expected[:3, 3], atol=TOL)
            np.testing.assert_allclose(d.xmat[b].reshape(3, 3), expected[:3, :3], atol=TOL)


# ----------------------------------------------------------------------------- the bare xacro
def _same_model(a: pin.Model, b: pin.Model, prefix: str = "") -> None:
    assert [prefix + n for n in a.names[1:]] == list(b.names[1:])
    for j in range(1, a.njoints):
        assert a.joints[j].shortname() == b.joints[j].shortname()
        np.testing.assert_allclose(a.jointPlacements[j].homogeneous, b.jointPlacements[j].homogeneous, atol=1e-12)
    fa = {f.name: f for f in a.frames}
    fb = {f.name: f for f in b.frames}
    assert {prefix + n for n in fa if n != "universe"} == {n for n in fb if n != "universe"}
    for name, f in fa.items():
        if name == "universe":
            continue
        g = fb[prefix + name]
        assert a.names[f.parentJoint] == "universe" or prefix + a.names[f.parentJoint] == b.names[g.parentJoint]
        np.testing.assert_allclose(f.placement.homogeneous, g.placement.homogeneous, atol=1e-12)


def test_bare_xacro_gives_the_loaders_model(robot, tmp_path):
    exe = shutil.which("xacro") or str(Path(sys.executable).with_name("xacro"))
    text = subprocess.run([exe, str(XACRO_PATH)], cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    _same_model(robot.model, pin.buildModelFromXML(text))
    import xacro

    doc = xacro.process_file(str(XACRO_PATH))
    _same_model(robot.model, pin.buildModelFromXML(doc.toprettyxml(indent="  ")))
    # relative path from another directory
    rel = subprocess.run([exe, "iwr.urdf.xacro"], cwd=ROBOTS_DIR, capture_output=True, text=True, check=True).stdout
    _same_model(robot.model, pin.buildModelFromXML(rel))


def test_xacro_prefix_inertias_collisions(robot):
    import xml.etree.ElementTree as ET

    import xacro

    text = xacro.process_file(str(XACRO_PATH), mappings={"prefix": "cell_"}).toprettyxml(indent="  ")
    root = ET.fromstring(text)
    links = root.findall("link")
    joints = root.findall("joint")
    assert all(e.get("name").startswith("cell_") for e in links + joints + root.findall("material"))
    assert all(j.find("parent").get("link").startswith("cell_") for j in joints)
    _same_model(robot.model, pin.buildModelFromXML(text), prefix="cell_")
    # every link but the root has an inertia; every link with a visual has a collision shape
    assert [lk.get("name") for lk in links if lk.find("inertial") is None] == ["cell_world"]
    for lk in links:
        assert len(lk.findall("collision")) == len(lk.findall("visual"))
    assert len(root.findall("link/collision")) >= 20
    # the loader's URDF names no machine path
    assert str(ROBOTS_DIR) not in robot.urdf and "autogenerated by xacro from /" not in robot.urdf


def test_calibration_with_targets_exports_target_frames(chain, tmp_path):
    """A CAL.json that carries measured targets (issue 11) exports each as a fixed frame on the tool."""
    import json

    data = json.loads((chain["dir"] / "cal.json").read_text())
    data["targets"] = [
        {"name": "target1", "kind": "point", "placement": {"xyz": [0.01, -0.02, 0.15], "quat": [0, 0, 0, 1]},
         "std": None},
        {"name": "target2", "kind": "frame", "placement": {"xyz": [-0.05, 0.03, 0.1],
                                                          "quat": [0.0, 0.0, np.sin(0.3), np.cos(0.3)]},
         "std": None}]
    cal = tmp_path / "cal_targets.json"
    cal.write_text(json.dumps(data))
    call("export", cal, "--out", tmp_path / "out", "--name", "t")
    ur = yourdfpy.URDF.load(str(tmp_path / "out" / "t.urdf"), load_meshes=False)
    np.testing.assert_allclose(ur.get_transform("target1", "tool")[:3, 3], [0.01, -0.02, 0.15], atol=1e-15)
    T2 = ur.get_transform("target2", "tool")
    np.testing.assert_allclose(T2[:3, 3], [-0.05, 0.03, 0.1], atol=1e-15)
    np.testing.assert_allclose(T2[:3, :3], pin.rpy.rpyToMatrix(0, 0, 0.6), atol=1e-12)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "t.xml"))
    assert m.body("target2").parentid == m.body("tool").id
    np.testing.assert_allclose(m.body("target2").pos, [-0.05, 0.03, 0.1], atol=1e-15)
