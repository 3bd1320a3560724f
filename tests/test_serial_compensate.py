"""``iwr-calib compensate`` for serial robots (issue 20, item 4), on the UR5 of example-robot-data.

What is checked, and against what:

* a simulated UR5 with random errors (0.5 mm / 1 mrad per parameter, 20 um tracker noise) is
  calibrated with the command line; joint commands written by ``compensate`` from the calibrated
  model, set on the TRUE model with plain Pinocchio forward kinematics, reach the desired poses to
  the held-out accuracy that ``validate`` reports, and nominal commands miss by about its
  "before" error; every command is within the URDF's limits (read from the URDF here);
* round trip: ``predict`` of the written commands gives the desired poses back to 1e-9 m / rad,
  for tip poses and for target positions (target 1 at the tip; target 2 of a two-target calibration);
* the optional joint columns are starting readings (readings of a nominal pose come back);
* an unreachable row (outside the workspace, or beyond a joint limit) is reported with exit 3,
  the other rows are written, nothing is clipped; bad input is exit 2 with one line.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest

from iwr_calib.calibrate.objectives import Noise
from iwr_calib.cli.app import main
from iwr_calib.model import se3
from iwr_calib.serial.csvdata import write_serial_csv
from iwr_calib.serial.load import example_robot_urdf, load_serial
from iwr_calib.serial.simulate import simulate_serial

pytest.importorskip("example_robot_data")

from test_serial_cli import read_csv, run  # noqa: E402  (the CLI helpers of the serial tests)


def write_poses(path, T=None, p=None, joints=None, q0=None, columns=None, ids=True):
    """POSES.csv: tip poses ``T`` (x..qw) or positions ``p`` (``columns``), optional start readings."""
    if T is not None:
        vals = np.concatenate([T[:, :3, 3], se3.matrix_to_quat(T[:, :3, :3])], axis=1)
        columns = columns or ["x", "y", "z", "qx", "qy", "qz", "qw"]
    else:
        vals, columns = np.asarray(p), columns or ["x", "y", "z"]
    head = list(columns) + (list(joints) if q0 is not None else []) + (["id"] if ids else [])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for i in range(len(vals)):
            w.writerow([repr(float(v)) for v in vals[i]] + ([repr(float(v)) for v in q0[i]] if q0 is not None else [])
                       + ([f"p{i + 1}"] if ids else []))
    return path


def plain_fk(model: pin.Model, q: np.ndarray, frame: str) -> np.ndarray:
    """Poses (N, 4, 4) of ``frame`` by plain Pinocchio forward kinematics (revolute joints: q is the configuration)."""
    data = model.createData()
    fid = model.getFrameId(frame)
    out = np.empty((len(q), 4, 4))
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        out[i] = data.oMf[fid].homogeneous
    return out


def commands(path, names) -> np.ndarray:
    return np.array([[float(r[j]) for j in names] for r in read_csv(path)])


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial_comp")
    urdf = str(example_robot_urdf("ur5"))      # the URDF path: loads faster than the example-robot-data name
    robot = load_serial(urdf, "tool0")
    noise = Noise(position=20e-6, rotation=40e-6)
    ex = simulate_serial(robot, n_identification=60, n_validation=30, noise=noise, translation_error=0.5e-3,
                         rotation_error=1e-3, seed=21)
    write_serial_csv(d / "id.csv", robot, ex.q_id, ex.T_id[:, None, :3, 3], ex.T_id[:, None, :3, :3])
    write_serial_csv(d / "va.csv", robot, ex.q_va, ex.truth_va[:, None, :3, 3], ex.truth_va[:, None, :3, :3])
    return {"dir": d, "robot": robot, "ex": ex, "urdf": urdf}


@pytest.fixture(scope="module")
def cal(ur5):
    import contextlib
    import io

    d = ur5["dir"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["calibrate", str(d / "id.csv"), "--robot", ur5["urdf"], "--tip", "tool0", "--out", str(d / "cal.json"),
                     "--noise", "20e-6,40e-6"]) == 0
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert main(["validate", str(d / "va.csv"), "--calibration", str(d / "cal.json"), "--json"]) == 0
    return d / "cal.json", json.loads(buf.getvalue())


@pytest.fixture(scope="module")
def desired(ur5):
    """Desired tip poses inside the workspace: poses the true robot takes at random readings."""
    rng = np.random.default_rng(8)
    q = ur5["robot"].random_configurations(12, rng, margin=0.2)
    return plain_fk(ur5["ex"].model_true, q, "tool0")


def urdf_limits():
    m = pin.buildModelFromUrdf(str(example_robot_urdf("ur5")))
    return np.array(m.lowerPositionLimit), np.array(m.upperPositionLimit)


def test_calibrated_commands_reach_the_true_robots_poses_nominal_ones_miss(ur5, cal, desired, tmp_path, capsys):
    robot, ex = ur5["robot"], ur5["ex"]
    cal_path, val = cal
    after, before = val["after"], val["before"]
    assert after["pos_rms_m"] < 60e-6 < 3e-4 < before["pos_rms_m"]         # the calibration worked
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "poses.csv", desired), "--calibration",
                       cal_path, "--out", tmp_path / "cmd.csv")
    assert rc == 0, err
    assert "compensated 12 of 12 tip poses" in out
    q = commands(tmp_path / "cmd.csv", robot.joint_names)
    lo, hi = urdf_limits()
    assert np.all((q >= lo) & (q <= hi))
    reached = plain_fk(ex.model_true, q, "tool0")                          # the TRUE robot
    e = np.linalg.norm(reached[:, :3, 3] - desired[:, :3, 3], axis=1)
    e_rot = se3.rotation_error(reached[:, :3, :3], desired[:, :3, :3])
    assert np.sqrt(np.mean(e ** 2)) < 2 * after["pos_rms_m"] and e.max() < 2 * after["pos_max_m"]
    assert np.sqrt(np.mean(e_rot ** 2)) < 2 * after["rot_rms_rad"]

    # nominal commands: the desired poses in the robot's base frame (the base registered as for "before")
    c = json.loads(cal_path.read_text())["base_registered"]
    B = se3.pose_from_position_quat(np.array(c["xyz"]), np.array(c["quat"]))
    rc, _, err = run(capsys, "compensate", write_poses(tmp_path / "nominal.csv", se3.inv(B) @ desired),
                     "--robot", ur5["urdf"], "--tip", "tool0", "--out", tmp_path / "nom.csv")
    assert rc == 0, err
    q_nom = commands(tmp_path / "nom.csv", robot.joint_names)
    assert np.all((q_nom >= lo) & (q_nom <= hi))
    reached = plain_fk(ex.model_true, q_nom, "tool0")
    e_nom = np.sqrt(np.mean(np.sum((reached[:, :3, 3] - desired[:, :3, 3]) ** 2, axis=1)))
    assert 0.5 * before["pos_rms_m"] < e_nom < 2 * before["pos_rms_m"]      # about the "before" error


def test_round_trip_through_predict(ur5, cal, desired, tmp_path, capsys):
    cal_path, _ = cal
    rc, _, err = run(capsys, "compensate", write_poses(tmp_path / "poses.csv", desired[:6]), "--calibration",
                     cal_path, "--out", tmp_path / "cmd.csv")
    assert rc == 0, err
    rc, _, err = run(capsys, "predict", tmp_path / "cmd.csv", "--calibration", cal_path, "--out", tmp_path / "p.csv")
    assert rc == 0, err
    rows = read_csv(tmp_path / "p.csv")
    p = np.array([[float(r[c]) for c in ("tip_x", "tip_y", "tip_z")] for r in rows])
    quat = np.array([[float(r[c]) for c in ("tip_qx", "tip_qy", "tip_qz", "tip_qw")] for r in rows])
    assert np.abs(p - desired[:6, :3, 3]).max() < 1e-9
    assert se3.rotation_error(se3.quat_to_matrix(quat), desired[:6, :3, :3]).max() < 1e-9
    assert [r["id"] for r in rows] == [f"p{i}" for i in range(1, 7)]
    assert [r["poses_row"] for r in rows] == [str(i) for i in range(1, 7)]
    # positions of target 1 only (3 equations, 6 joints: any solution within the limits)
    pos = desired[6:, :3, 3]
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "pos.csv", p=pos, columns=["x1", "y1", "z1"]),
                       "--calibration", cal_path, "--out", tmp_path / "cmd_p.csv")
    assert rc == 0, err and "target 1 positions" in out
    rc, _, err = run(capsys, "predict", tmp_path / "cmd_p.csv", "--calibration", cal_path, "--out",
                     tmp_path / "pp.csv")
    back = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in read_csv(tmp_path / "pp.csv")])
    assert rc == 0 and np.abs(back - pos).max() < 1e-9


def test_joint_columns_are_starting_readings(ur5, tmp_path, capsys):
    robot = ur5["robot"]
    rng = np.random.default_rng(4)
    q = robot.random_configurations(5, rng, margin=0.3)
    q[:, 2] = np.where(np.abs(q[:, 2]) < 0.5, 1.0, q[:, 2])              # away from the stretched-arm singularity
    T = plain_fk(robot.perturbed_model(robot.zero()), q, "tool0")        # nominal robot, world frame = M
    poses = write_poses(tmp_path / "poses.csv", T, joints=robot.joint_names, q0=q + rng.normal(0, 0.02, q.shape))
    rc, _, err = run(capsys, "compensate", poses, "--robot", "ur5", "--tip", "tool0", "--out", tmp_path / "c.csv")
    assert rc == 0, err
    np.testing.assert_allclose(commands(tmp_path / "c.csv", robot.joint_names), q, atol=1e-6, rtol=0)


def test_unreachable_rows_exit_3_others_written(ur5, cal, desired, tmp_path, capsys):
    cal_path, _ = cal
    T = desired[:4].copy()
    T[2, :3, 3] += [5.0, 0.0, 0.0]                                          # 5 m away: beyond the arm's reach
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "poses.csv", T), "--calibration", cal_path,
                       "--out", tmp_path / "cmd.csv")
    assert rc == 3
    assert "row 3: cannot be reached: the pose is outside the workspace" in err and "row 1" not in err
    assert "compensated 3 of 4" in out
    assert [r["poses_row"] for r in read_csv(tmp_path / "cmd.csv")] == ["1", "2", "4"]


def test_a_pose_beyond_a_joint_limit_is_reported_not_clipped(ur5, tmp_path, capsys):
    """A UR5 whose elbow may only move within +-0.5 rad: a pose with the elbow at 2 rad (every IK branch
    of a UR has the elbow at +-2 rad) is refused with the joint named."""
    robot = ur5["robot"]
    text = example_robot_urdf("ur5").read_text()
    i = text.index('<joint name="elbow_joint"')
    j = text.index("<limit", i)
    k = text.index("/>", j)
    (tmp_path / "ur5_stiff.urdf").write_text(text[:j] + '<limit effort="150.0" lower="-0.5" upper="0.5" '
                                              'velocity="3.15"' + text[k:])
    stiff = load_serial(str(tmp_path / "ur5_stiff.urdf"), "tool0")
    q = np.array([[0.3, -1.0, 0.2, -1.0, 1.2, 0.4], [0.3, -1.0, 2.0, -1.0, 1.2, 0.4], [0.2, -1.1, -0.3, -1.2, 1.0, 0.5]])
    T = plain_fk(robot.perturbed_model(robot.zero()), q, "tool0")
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "poses.csv", T), "--robot",
                       tmp_path / "ur5_stiff.urdf", "--tip", "tool0", "--out", tmp_path / "cmd.csv")
    assert rc == 3, err
    assert "row 2: cannot be reached: needs elbow_joint = " in err and "outside its limits [-0.5, 0.5]" in err
    rows = read_csv(tmp_path / "cmd.csv")
    assert [r["poses_row"] for r in rows] == ["1", "3"]
    got = commands(tmp_path / "cmd.csv", stiff.joint_names)
    assert np.all(np.abs(got[:, 2]) <= 0.5)
    back = plain_fk(stiff.perturbed_model(stiff.zero()), got, "tool0")
    assert np.abs(back[:, :3, 3] - T[[0, 2], :3, 3]).max() < 1e-9


def test_bad_input_is_one_line_exit_2(ur5, cal, tmp_path, capsys):
    cal_path, _ = cal
    joints = ",".join(ur5["robot"].joint_names)
    files = {
        "no_pose": "a,b\n1,2\n",
        "some_joints": "x,y,z,shoulder_pan_joint\n0.3,0.1,0.4,0\n",
        "nan": "x,y,z,qx,qy,qz,qw\n0.3,0.1,0.4,0,0,0,1\n0.3,nan,0.4,0,0,0,1\n",
        "zero_quat": "x,y,z,qx,qy,qz,qw\n0.3,0.1,0.4,0,0,0,0\n",
        "half_quat": "x,y,z,qx,qy,qz\n0.3,0.1,0.4,0,0,0\n",
        "target2": "x2,y2,z2\n0.3,0.1,0.4\n",
        "two_frames": "x,y,z,x1,y1,z1\n0.3,0.1,0.4,0.3,0.1,0.4\n",
        "short_row": f"x,y,z,{joints}\n0.3,0.1,0.4,0,0,0,0,0\n",
    }
    paths = {}
    for name, text in files.items():
        paths[name] = tmp_path / f"{name}.csv"
        paths[name].write_text(text)
    out = tmp_path / "c.csv"
    ur5_ = ["--robot", ur5["urdf"], "--tip", "tool0"]
    cases = [
        (["compensate", paths["no_pose"], *ur5_], "desired pose columns x,y,z[,qx,qy,qz,qw]"),
        (["compensate", paths["some_joints"], *ur5_], "joint columns shoulder_lift_joint"),
        (["compensate", paths["nan"], *ur5_], "row 2, column y: 'nan' is not a finite number"),
        (["compensate", paths["zero_quat"], *ur5_], "row 1, columns qx,qy,qz,qw: the quaternion is zero"),
        (["compensate", paths["half_quat"], *ur5_], "give all of qx,qy,qz,qw or none"),
        (["compensate", paths["target2"], "--calibration", cal_path], "columns of target 2"),
        (["compensate", paths["two_frames"], *ur5_], "one frame per file"),
        (["compensate", paths["short_row"], *ur5_], "row 1: 8 cells, but the header has 9 columns"),
        (["compensate", paths["nan"], "--calibration", cal_path, "--robot", "ur10"], "not 'ur10'"),       # a name
        (["compensate", paths["nan"], *ur5_, "--keep", "q1"], "--keep: only for the IWR"),
        (["compensate", paths["nan"], "--tip", "tool0"], "--tip: only for serial robots"),
    ]
    for argv, needle in cases:
        rc, _, err = run(capsys, *argv, "--out", out)
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("iwr-calib: error: "), (argv, err)
        assert needle in lines[0], (argv, lines[0])
        assert not out.exists()


def test_position_of_a_second_target_round_trip(tmp_path, capsys):
    """A calibration with two point targets (3 cm and 5 cm off the flange): commands for target 2's
    desired positions, ``predict`` gives them back in its x2,y2,z2 columns."""
    urdf = str(example_robot_urdf("ur5"))
    P = np.repeat(np.eye(4)[None], 2, axis=0)
    P[0, :3, 3], P[1, :3, 3] = [0.03, 0.0, 0.01], [0.0, -0.05, 0.02]
    truth = load_serial(urdf, "tool0", target_placements=P)
    ex = simulate_serial(truth, n_identification=30, n_validation=4, noise=None, seed=3)
    T = truth.target_poses(np.concatenate([ex.q_id, ex.q_va]), model=ex.model_true)
    write_serial_csv(tmp_path / "id.csv", truth, ex.q_id, T[:30, :, :3, 3])
    rc, _, err = run(capsys, "calibrate", tmp_path / "id.csv", "--robot", urdf, "--tip", "tool0", "--out",
                     tmp_path / "cal.json")
    assert rc == 0, err
    p = T[30:, 1, :3, 3]
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "pos.csv", p=p, columns=["x2", "y2", "z2"]),
                       "--calibration", tmp_path / "cal.json", "--out", tmp_path / "cmd.csv")
    assert rc == 0 and "compensated 4 of 4 target 2 positions" in out, err
    rc, _, err = run(capsys, "predict", tmp_path / "cmd.csv", "--calibration", tmp_path / "cal.json", "--out",
                     tmp_path / "p.csv")
    rows = read_csv(tmp_path / "p.csv")
    back = np.array([[float(r[c]) for c in ("x2", "y2", "z2")] for r in rows])
    other = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows])
    assert rc == 0 and np.abs(back - p).max() < 1e-9
    assert np.linalg.norm(other - p, axis=1).min() > 0.01          # target 1 is elsewhere: the right frame moved


def test_nominal_robot_takes_target_1_columns_as_the_tip(ur5, tmp_path, capsys):
    """Without a calibration the nominal robot has one frame target, 1 = the tip: x1..qw1 columns
    give back the readings that made the poses by plain Pinocchio forward kinematics."""
    robot = ur5["robot"]
    rng = np.random.default_rng(5)
    q = robot.random_configurations(3, rng, margin=0.3)
    q[:, 2] = np.where(np.abs(q[:, 2]) < 0.5, 1.0, q[:, 2])              # away from the stretched-arm singularity
    T = plain_fk(robot.perturbed_model(robot.zero()), q, "tool0")
    poses = write_poses(tmp_path / "poses.csv", T, joints=robot.joint_names, q0=q + rng.normal(0, 0.02, q.shape),
                        columns=["x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"])
    rc, out, err = run(capsys, "compensate", poses, "--robot", "ur5", "--tip", "tool0", "--out", tmp_path / "c.csv")
    assert rc == 0, err
    assert "compensated 3 of 3 target 1 poses" in out
    np.testing.assert_allclose(commands(tmp_path / "c.csv", robot.joint_names), q, atol=1e-6, rtol=0)
