"""Defects of the second hostile campaign (issue 27) fixed once in the shared jobs, for both families.

G: degenerate serial data refused (too few poses for what they determine); I: identical poses
never end in an internal error; H: the noise warning for serial robots; L: serial robots export
their nominal URDF, and ``show`` says plainly that its view is the IWR's; M: a serial calibration
contradicted by ``--robot iwr`` is refused; P: ``--robot ''`` is named; the targets contract:
plain ``x,y,z`` predictions are also target 1 (``x1,y1,z1``).
"""

from __future__ import annotations

import numpy as np
import pytest

from iwr_calib.cli.app import main
from iwr_calib.errors import InputError
from iwr_calib.measure.csvio import Measurements, read_measurements, write_measurements
from iwr_calib.model import kinematics as K
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations


def _serial_csv(path, n, seed=0, noise=1e-5, same=False):
    from iwr_calib.serial.csvdata import write_serial_csv
    from iwr_calib.serial.load import load_serial

    rob = load_serial("ur5")
    rng = np.random.default_rng(seed)
    q = rob.random_configurations(n, rng)
    if same:
        q[:] = q[0]
    p = rob.tool_poses(q)[:, :3, 3] + rng.normal(0, noise, (n, 3))
    write_serial_csv(path, rob, q, p[:, None])
    return rob


def test_g_three_position_poses_of_a_serial_robot_are_too_few(tmp_path, capsys):
    _serial_csv(tmp_path / "d.csv", 3)
    assert main(["calibrate", str(tmp_path / "d.csv"), "--robot", "ur5", "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "3 poses give 9 residuals" in err and "need at least" in err and err.count("\n") == 1
    assert not (tmp_path / "c.json").exists()


def test_g_a_joint_that_never_moves_is_named_for_serial_robots(tmp_path, capsys):
    from iwr_calib.serial.csvdata import write_serial_csv
    from iwr_calib.serial.load import load_serial

    rob = load_serial("ur5")
    rng = np.random.default_rng(1)
    q = rob.random_configurations(40, rng)
    q[:, 5] = 0.3                                        # wrist 3 never moves
    write_serial_csv(tmp_path / "d.csv", rob, q, rob.tool_poses(q)[:, None, :3, 3])
    assert main(["calibrate", str(tmp_path / "d.csv"), "--robot", "ur5", "--out", str(tmp_path / "c.json"),
                 "--prior", "none"]) == 0
    assert f"joints never moved in these data: {rob.joint_names[5]}" in capsys.readouterr().out


@pytest.mark.parametrize("family", ["iwr", "serial"])
def test_i_identical_poses_are_a_one_line_error_not_a_crash(tmp_path, capsys, family):
    if family == "serial":
        _serial_csv(tmp_path / "d.csv", 30, same=True)
        args = ["--robot", "ur5"]
    else:
        rob = load_robot("iwr")
        cfg = sample_configurations(rob.geometry, rob.ranges, 1, 3)
        q, legs = np.repeat(cfg.q, 30, 0), np.repeat(cfg.legs, 30, 0)
        T = np.repeat(cfg.T_M_T, 30, 0)
        write_measurements(tmp_path / "d.csv", Measurements(q=q, legs=legs, position=T[:, :3, 3]))
        args = []
    code = main(["calibrate", str(tmp_path / "d.csv"), "--out", str(tmp_path / "c.json"), *args])
    err = capsys.readouterr().err
    assert code == 2 and "internal error" not in err and err.count("\n") == 1, err


def test_h_serial_noise_warning(tmp_path, capsys):
    _serial_csv(tmp_path / "d.csv", 40, noise=2e-3)       # residuals ~600x the stated 3 um
    assert main(["calibrate", str(tmp_path / "d.csv"), "--robot", "ur5", "--out", str(tmp_path / "c.json"),
                 "--prior", "none"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "the residuals are" in err and "x the stated noise" in err
    assert "legs" not in err                              # a serial robot has no leg sigma


def test_l_serial_nominal_export_and_show(tmp_path, capsys):
    import xml.etree.ElementTree as ET

    assert main(["export", "--nominal", "--robot", "ur5", "--out", str(tmp_path / "x")]) == 0
    urdf = tmp_path / "x" / "ur5_nominal.urdf"
    root = ET.parse(urdf).getroot()
    assert root.find("link[@name='measurement_frame']") is not None or len(root.findall("joint")) > 6
    import pinocchio as pin

    m = pin.buildModelFromUrdf(str(urdf))
    from iwr_calib.serial.load import load_serial

    rob = load_serial("ur5")
    q = rob.random_configurations(5, np.random.default_rng(2))
    exported = load_serial(str(urdf), rob.tool_frame)
    np.testing.assert_allclose(exported.tool_poses(q), rob.tool_poses(q), atol=1e-9)
    assert m.nq >= 6
    # show draws a serial robot too (it refused one): the tip pose printed is plain Pinocchio's
    capsys.readouterr()
    qs = [0.3, -1.2, 1.0, -0.4, 0.7, 0.2]
    assert main(["show", "--robot", "ur5", "--readings", ",".join(map(str, qs)), "--out", str(tmp_path / "v.html")]) == 0
    text = capsys.readouterr().out
    data = m.createData()
    qn = pin.neutral(m)
    for name, v in zip(rob.joint_names, qs):
        qn[m.joints[m.getJointId(name)].idx_q] = v
    pin.framesForwardKinematics(m, data, qn)
    xyz = data.oMf[m.getFrameId(rob.tool_frame)].translation
    assert f"tip tool0 in the URDF world frame: xyz [{xyz[0]:.6f}, {xyz[1]:.6f}, {xyz[2]:.6f}] m" in text, text
    assert "<title>iwr-calib: ur5 (tip tool0)</title>" in (tmp_path / "v.html").read_text()
    assert main(["show", "--robot", "ur5", "--readings", "1,2", "--out", str(tmp_path / "w.html")]) == 2
    assert "--readings takes 6 numbers for 'ur5'" in capsys.readouterr().err
    assert main(["show", "--robot", "ur5", "--readings", "0,0,9,0,0,0", "--out", str(tmp_path / "w.html")]) == 2
    assert "elbow_joint = 9 rad is outside its range" in capsys.readouterr().err
    assert not (tmp_path / "w.html").exists()


def test_m_a_serial_calibration_is_not_an_iwr(tmp_path, capsys):
    _serial_csv(tmp_path / "d.csv", 40)
    assert main(["calibrate", str(tmp_path / "d.csv"), "--robot", "ur5", "--out", str(tmp_path / "c.json"),
                 "--prior", "none"]) == 0
    assert main(["export", str(tmp_path / "c.json"), "--robot", "iwr", "--out", str(tmp_path / "x")]) == 2
    assert "the calibration is of a serial robot, --robot iwr names a iwr robot" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["calibrate", "predict", "validate", "identifiability"])
def test_p_empty_robot_is_named(tmp_path, capsys, command):
    _serial_csv(tmp_path / "d.csv", 10)
    extra = ["--out", str(tmp_path / "o")] if command in ("calibrate", "predict") else []
    assert main([command, str(tmp_path / "d.csv"), "--robot", "", *extra]) == 2
    assert "--robot: empty name" in capsys.readouterr().err


def test_plain_xyz_predictions_are_also_target_1(tmp_path):
    rob = load_robot("iwr")
    cfg = sample_configurations(rob.geometry, rob.ranges, 40, 4)
    rng = np.random.default_rng(5)
    write_measurements(tmp_path / "d.csv", Measurements(q=cfg.q, legs=cfg.legs,
                                                        position=cfg.T_M_T[:, :3, 3] + rng.normal(0, 3e-6, (40, 3))))
    assert main(["calibrate", str(tmp_path / "d.csv"), "--out", str(tmp_path / "c.json")]) == 0
    assert main(["predict", str(tmp_path / "d.csv"), "--calibration", str(tmp_path / "c.json"), "--out",
                 str(tmp_path / "p.csv")]) == 0
    rows = np.genfromtxt(tmp_path / "p.csv", delimiter=",", names=True)
    assert "qx1" not in rows.dtype.names                     # positions only: target 1 is a point
    for a in "xyz":
        np.testing.assert_array_equal(rows[f"{a}1"], rows[a])
    assert main(["predict", str(tmp_path / "d.csv"), "--out", str(tmp_path / "n.csv")]) == 0   # nominal: a frame
    nom = np.genfromtxt(tmp_path / "n.csv", delimiter=",", names=True)
    T = K.tool_poses(rob.geometry, cfg.q, cfg.legs).T_M_T
    np.testing.assert_allclose(np.column_stack([nom["x1"], nom["y1"], nom["z1"]]), T[:, :3, 3], atol=1e-12)
    np.testing.assert_array_equal(nom["qw1"], nom["qw"])


def test_predictions_read_back_target_1_once(tmp_path):
    """A prediction file (x,y,z and its copy x1,y1,z1) reads back as measurements: the copy is
    checked against the plain columns and read once; a copy that differs is refused with its row."""
    rob = load_robot("iwr")
    cfg = sample_configurations(rob.geometry, rob.ranges, 12, 4)
    write_measurements(tmp_path / "d.csv", Measurements(q=cfg.q, legs=cfg.legs, position=cfg.T_M_T[:, :3, 3]))
    assert main(["predict", str(tmp_path / "d.csv"), "--out", str(tmp_path / "p.csv")]) == 0
    back = read_measurements(tmp_path / "p.csv")
    np.testing.assert_allclose(back.position, K.tool_poses(rob.geometry, cfg.q, cfg.legs).T_M_T[:, :3, 3], atol=1e-9)
    assert not any(name.endswith("1") for name in back.extra)        # target 1 is the tool, not a second target
    lines = (tmp_path / "p.csv").read_text().splitlines()
    head = lines[0].split(",")
    cells = lines[3].split(",")
    cells[head.index("y1")] = str(float(cells[head.index("y1")]) + 1e-4)
    lines[3] = ",".join(cells)
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"row 3: columns y and y1 are both target 1 but differ"):
        read_measurements(tmp_path / "bad.csv")


def test_n_report_errors_name_the_data_file(tmp_path, capsys):
    """Defect N: what the --data file cannot support is said with its name (as validate does)."""
    import csv

    assert main(["simulate", "--poses", "30", "--validation-poses", "4", "--seed", "3", "--out",
                 str(tmp_path / "sim")]) == 0
    assert main(["calibrate", str(tmp_path / "sim" / "identification.csv"), "--out", str(tmp_path / "c.json"),
                 "--quiet"]) == 0
    rows = list(csv.reader(open(tmp_path / "sim" / "validation.csv", newline="")))
    head = rows[0]
    for r in rows[1:]:              # inside the stroke, but no platform pose has these legs
        for k, v in zip(("l1", "l2", "l3", "l4", "l5", "l6"), (0.36, 0.59, 0.36, 0.59, 0.36, 0.59)):
            r[head.index(k)] = repr(v)
    bad = tmp_path / "unclosable.csv"
    with open(bad, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    capsys.readouterr()
    assert main(["report", str(tmp_path / "c.json"), "--data", str(bad), "--out", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"iwr-calib: error: {bad}: "), err


def test_stiffness_choice_on_unloaded_data_is_said(tmp_path, capsys):
    """--stiffness other than the default on a file without loads would do nothing silently."""
    _serial_csv(tmp_path / "d.csv", 30)
    assert main(["calibrate", str(tmp_path / "d.csv"), "--robot", "ur5", "--out", str(tmp_path / "c.json"),
                 "--prior", "none", "--stiffness", "none"]) == 0
    err = capsys.readouterr().err
    assert "--stiffness none has no effect: the file carries no loads" in err
    assert main(["calibrate", str(tmp_path / "d.csv"), "--robot", "ur5", "--out", str(tmp_path / "c2.json"),
                 "--prior", "none"]) == 0
    assert "has no effect" not in capsys.readouterr().err
