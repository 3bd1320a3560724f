"""Thesis Ch. 5.3 reproduced: identify on poses 1-25, verify on 26-45 (Solidworks CAD data)."""

import numpy as np

from iwr_calib.calibrate.errormodels import drop_preference
import pytest

from iwr_calib.thesis import solidworks as SW


@pytest.fixture(scope="module")
def result():
    return SW.reproduce(mc_samples=60)


def _independent_frame_offset():
    """T_M_S from the thesis' own printed tool positions (CSV columns thesis_x/y/z, Table 12's
    poses as the thesis computed them) against the nominal forward kinematics of the readings,
    by scipy's Kabsch (Rotation.align_vectors) on the identification poses 4-25 (1-3 are the
    q4 outliers): no code of the calibration involved."""
    import csv
    from pathlib import Path

    from scipy.spatial.transform import Rotation

    from iwr_calib.model import kinematics as K
    from iwr_calib.model.robot import load_robot

    rows = list(csv.DictReader((Path(__file__).resolve().parent.parent / "data" / "solidworks_ch5.csv").open()))
    col = lambda names: np.array([[float(r[c]) for c in names] for r in rows])  # noqa: E731
    sel = np.array([r["set"] == "identification" and int(r["pose"]) > 3 for r in rows])
    g = load_robot("iwr").geometry
    assert np.allclose(g.base, np.eye(4))
    src = K.tool_poses(g, col(["q1", "q2", "q3", "q4"]), col([f"l{i}" for i in range(1, 7)])).T_M_T[sel, :3, 3]
    dst = col(["thesis_x", "thesis_y", "thesis_z"])[sel]
    rot, _ = Rotation.align_vectors(dst - dst.mean(0), src - src.mean(0))
    return dst.mean(0) - rot.apply(src.mean(0)), rot.magnitude()


def test_measurement_frame_offset(result):
    # {w} -> S: hundreds of mm, with the 1 mm assembly error of q2 along x (thesis Ch. 5.3)
    off = np.array(result.base_xyz_m) * 1e3
    t, angle = _independent_frame_offset()
    assert np.all(np.abs(t) > [0.5e-3, 0.5, 0.4])          # the fit sees a real offset
    # the calibrated base is that fit up to the part of the offset the prior ("tolerances") hands to
    # the carriage placements, which move the tool like the base does (here < 0.1 mm)
    assert np.allclose(off, t * 1e3, atol=0.1), (off, t * 1e3)
    assert angle < np.radians(0.01)
    assert result.base_rotation_rad < np.radians(0.05)   # a pure translation, up to the data's noise


def test_outliers_are_found_and_explained(result):
    poses = {o["pose"]: o for o in result.outliers}
    assert {1, 2, 3} <= set(poses)
    for p in (1, 2, 3):
        ex = poses[p]["explanation"]
        assert ex["reading"] == "q4" and ex["explained"]
        assert np.degrees(ex["correction"]) == pytest.approx(0.119, abs=0.005)
        assert ex["rms_after_m"] < 3e-5   # ~2x the noise floor of the legs
    # no verification pose is touched by the identification's outlier test
    assert all(p <= 25 for p in poses)


def test_identifiability_reports_idle_joints(result):
    """q1 and q3 never move: the full model loses 6 of its 54 directions; the thesis' POE model
    (Table 13) cannot identify v1 and the twist of q3 -- reported, not 'identified'."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.identifiability import analyse
    from iwr_calib.calibrate.identify import idle_joint_notes
    from iwr_calib.calibrate.objectives import Objective
    from iwr_calib.model.robot import load_robot

    ident = result.identifiability
    assert ident["joints_never_moved"] == ["q1", "q3"]
    assert ident["rank"] == 48
    robot = load_robot("iwr")
    data = SW.load_solidworks(robot=robot)
    em = EM.make_error_model("poe60", robot.geometry)
    poe = analyse(Objective(data, "inverse").jacobian(em, em.zero()), em.parameters, order=drop_preference)
    poe.notes.update(idle_joint_notes(em, data))
    text = poe.descriptions()
    lost = {poe.parameters[i].name for i in poe.dropped}
    assert {"q1.twist.vx", "q1.twist.vy", "q1.twist.vz", "q3.twist.wx", "q3.twist.wy", "q3.twist.wz"} <= lost
    assert sum("joint q1 never moves" in s for s in text) == 3
    assert sum("joint q3 never moves" in s for s in text) >= 5


def test_verification_reaches_noise_floor_and_beats_thesis(result):
    floor = result.noise_floor
    after, thesis = result.after, result.thesis["after"]
    assert floor["legs_rms_m"] == pytest.approx(1.2e-5, rel=0.4)
    # a 48-parameter fit on 22 poses (132 residuals) can at best reach the floor times
    # sqrt(1 + 48/132) = 1.17 on held-out legs; forward kinematics amplifies it for positions
    assert after["legs_rms_m"] < 1.4 * floor["legs_rms_m"]
    assert after["pos_rms_m"] < 3.0 * floor["pos_rms_m"]
    # thesis after calibration: ~0.09 mm rms legs (0.16 mm max), ~0.23 mm rms position
    assert thesis["legs_rms_m"] == pytest.approx(0.088e-3, rel=0.05)
    assert after["legs_rms_m"] < thesis["legs_rms_m"] / 4
    assert after["pos_rms_m"] < thesis["pos_rms_m"] / 4
    table = SW.comparison_table(result)
    assert "thesis after" in table and "noise floor" in table


def test_command_writes_json_calibration_and_figures(tmp_path, capsys):
    import json

    assert SW.run_solidworks(out_dir=tmp_path) == 0
    out = capsys.readouterr().out
    assert "thesis after" in out
    d = json.loads((tmp_path / "solidworks.json").read_text())
    assert {o["pose"] for o in d["outliers"]} >= {1, 2, 3}
    for name in ("legs", "position", "orientation"):
        png = tmp_path / f"{name}_before_after.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
