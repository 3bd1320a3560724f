"""The compensation tests' robots: a calibrated IWR and a calibrated UR5 (example-robot-data), both
simulated with a known truth, and the helpers that write POSES.csv and call the command line.

Each case is a :class:`types.SimpleNamespace` with what the shared tests need, built from the
family's public objects and from computations independent of ``compensate`` (the true robots'
forward kinematics, the solvers called directly).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import types

import numpy as np

from iwr_calib.cli.app import main
from iwr_calib.model import se3
from cli_run import run  # noqa: F401  (re-exported for the tests that import it from here)

POSE = ["x", "y", "z", "qx", "qy", "qz", "qw"]


def quiet(*argv) -> str:
    """Run a command that must succeed; its standard output."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        assert main([str(a) for a in argv]) == 0, argv
    return buf.getvalue()


def read_csv(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def write_poses(path, T=None, p=None, *, start=None, start_names=(), columns=None, ids=True):
    """POSES.csv: poses ``T`` (x..qw, or ``columns``) or positions ``p``, optional start readings, an id column."""
    if T is not None:
        vals = np.concatenate([T[:, :3, 3], se3.matrix_to_quat(T[:, :3, :3])], axis=1)
        columns = list(columns or POSE)
    else:
        vals, columns = np.asarray(p), list(columns or POSE[:3])
    head = columns + (list(start_names) if start is not None else []) + (["id"] if ids else [])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for i in range(len(vals)):
            w.writerow([repr(float(v)) for v in vals[i]] + ([repr(float(v)) for v in start[i]] if start is not None
                                                             else []) + ([f"p{i + 1}"] if ids else []))
    return path


def commands(path, names) -> np.ndarray:
    return np.array([[float(r[j]) for j in names] for r in read_csv(path)])


def pose_columns(path, columns) -> np.ndarray:
    """Poses (N, 4, 4) from the position and quaternion columns of a CSV (x..qw order)."""
    rows = read_csv(path)
    v = np.array([[float(r[c]) for c in columns] for r in rows])
    return se3.pose_from_position_quat(v[:, :3], v[:, 3:] / np.linalg.norm(v[:, 3:], axis=1, keepdims=True))


# ----------------------------------------------------------------------------- the IWR
def iwr_sim():
    """A simulated IWR (random full-model errors, laser tracker noise) calibrated on 50 poses whose legs
    cover the strokes; its held-out accuracy on 300 more configurations of the true robot."""
    from iwr_calib.calibrate import identify as I
    from iwr_calib.calibrate.validate import pose_errors
    from iwr_calib.measure import simulate as S
    from iwr_calib.measure.dataset import LASER_TRACKER
    from iwr_calib.model import kinematics as K
    from iwr_calib.model.robot import load_robot
    from iwr_calib.model.workspace import WorkspaceLimits, sample_configurations

    limits = WorkspaceLimits(xy=0.04, z=(0.01, 0.30), rotation=0.15)
    robot = load_robot("iwr")
    ex = S.simulate(robot, model="full", errors="random", n_identification=50, n_validation=12,
                    noise=LASER_TRACKER, seed=3, limits=limits)
    cal = I.calibrate(robot, ex.identification, model="full")
    cfg = sample_configurations(ex.true_geometry, robot.ranges, 300, 99, limits=limits)
    fk = K.tool_poses(cal.geometry, cfg.q, cfg.legs, cfg.T_M_T)
    e_pos = np.linalg.norm(fk.T_M_T[:, :3, 3] - cfg.T_M_T[:, :3, 3], axis=1)
    e_rot = se3.rotation_error(fk.T_M_T[:, :3, :3], cfg.T_M_T[:, :3, :3])
    before = pose_errors(robot.geometry, ex.validation, ex.validation_truth)
    return types.SimpleNamespace(robot=robot, ex=ex, cal=cal, T=ex.validation_truth, limits=limits,
                                 held_out_pos=float(e_pos.max()), held_out_rot=float(e_rot.max()),
                                 held_out_pos_rms=float(np.sqrt(np.mean(e_pos ** 2))),
                                 held_out_rot_rms=float(np.sqrt(np.mean(e_rot ** 2))),
                                 before_pos=float(np.sqrt(np.mean(before["position"] ** 2))))


def iwr_case(tmp_path, sim=None):
    from iwr_calib.calibrate.calfile import save_calibration
    from iwr_calib.calibrate.registration import register_base
    from iwr_calib.iwr.family import FAMILY
    from iwr_calib.model import kinematics as K

    sim = sim or iwr_sim()
    cal_path = save_calibration(sim.cal, tmp_path / "cal.json")
    data = sim.ex.validation

    def far(T):
        T = T.copy()
        T[:, 2, 3] += 1.0                                # 1 m above: legs far beyond the stroke
        return T

    def nominal_commands(readings, T):                   # the nominal base registered as for "before"
        g0 = sim.robot.geometry.copy(base=register_base(sim.robot.geometry, readings[:, :4], readings[:, 4:],
                                                        T[:, :3, 3]))
        return np.concatenate([readings[:, :4], K.leg_lengths(g0, readings[:, :4], T)], axis=1)

    def calibrated_commands(readings, T):
        return np.concatenate([readings[:, :4], K.leg_lengths(sim.cal.geometry, readings[:, :4], T)], axis=1)

    def true_tool(readings):
        return K.tool_poses(sim.ex.true_geometry, readings[:, :4], readings[:, 4:], raise_on_failure=False).T_M_T

    return types.SimpleNamespace(
        name="iwr", fam=FAMILY, robot_args=[], cal_path=cal_path, cal=FAMILY.load_calibration(cal_path),
        rob=sim.robot, names=FAMILY.reading_names(sim.robot), label="tool", T=sim.T, far=far,
        far_reason=r"needs l\d = [0-9.]+ m, outside the stroke \[0\.35, 0\.6\]", predict_tool=POSE, start_names=("q1", "q2", "q3", "q4"),
        kept=("q1", "q2", "q3", "q4"), angular=np.array([False, False, True, True]),
        reading_angular=np.array([False, False, True, True] + [False] * 6),
        val_readings=np.concatenate([data.q, data.legs], axis=1), val_T=data.T_M_T, val_frame=0, val_slot=None,
        val_start=data.q, val_data=data, true_tool=true_tool, nominal_commands=nominal_commands,
        calibrated_commands=calibrated_commands, held_out=sim.held_out_pos, summary_tol=3e-5, sim=sim,
        bad_options=[(["--calibration", cal_path, "--keep", "q5"], "--keep: 'q5' is not a list of carriage joints"),
                     (["--tip", "tool0"], "--tip: only for serial robots"),
                     (["--calibration", cal_path, "--robot", "thesis_dh"], "not 'thesis_dh'")])


# ----------------------------------------------------------------------------- the UR5
def plain_fk(model, q: np.ndarray, frame: str) -> np.ndarray:
    """Poses (N, 4, 4) of ``frame`` by plain Pinocchio forward kinematics (revolute joints: q is the configuration)."""
    import pinocchio as pin

    data = model.createData()
    fid = model.getFrameId(frame)
    out = np.empty((len(q), 4, 4))
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        out[i] = data.oMf[fid].homogeneous
    return out


def ur5_sim(tmp_path):
    """A simulated UR5 (0.5 mm / 1 mrad errors per parameter, 20 um / 40 urad tracker noise), calibrated
    with the command line on 60 poses; ``validate --json`` of 30 held-out true poses."""
    from iwr_calib.calibrate.objectives import Noise
    from iwr_calib.serial.csvdata import write_serial_csv
    from iwr_calib.serial.load import example_robot_urdf, load_serial
    from iwr_calib.serial.simulate import simulate_serial

    urdf = str(example_robot_urdf("ur5"))      # the URDF path: loads faster than the example-robot-data name
    robot = load_serial(urdf, "tool0")
    ex = simulate_serial(robot, n_identification=60, n_validation=30, noise=Noise(position=20e-6, rotation=40e-6),
                         translation_error=0.5e-3, rotation_error=1e-3, seed=21)
    write_serial_csv(tmp_path / "id.csv", robot, ex.q_id, ex.T_id[:, None, :3, 3], ex.T_id[:, None, :3, :3])
    write_serial_csv(tmp_path / "va.csv", robot, ex.q_va, ex.truth_va[:, None, :3, 3], ex.truth_va[:, None, :3, :3])
    quiet("calibrate", tmp_path / "id.csv", "--robot", urdf, "--tip", "tool0", "--out", tmp_path / "cal.json",
          "--noise", "20e-6,40e-6")
    val = json.loads(quiet("validate", tmp_path / "va.csv", "--calibration", tmp_path / "cal.json", "--json"))
    rng = np.random.default_rng(8)
    desired = plain_fk(ex.model_true, robot.random_configurations(12, rng, margin=0.2), "tool0")
    return types.SimpleNamespace(robot=robot, ex=ex, urdf=urdf, cal_path=tmp_path / "cal.json", validation=val,
                                 desired=desired)


def ur5_case(tmp_path, sim=None):
    from iwr_calib.serial.calibration import register_serial_base
    from iwr_calib.serial.family import FAMILY
    from iwr_calib.serial.ik import serial_ik

    sim = sim or ur5_sim(tmp_path)
    cal = FAMILY.load_calibration(sim.cal_path)
    rob = cal.robot

    def far(T):
        T = T.copy()
        T[:, :3, 3] += [5.0, 0.0, 0.0]                   # 5 m away: beyond the arm's reach
        return T

    def nominal_commands(readings, T):
        nominal = rob.perturbed_model(rob.zero(), register_serial_base(rob, readings, T[:, :3, 3]))
        return serial_ik(rob, nominal, T, frame=rob.target_frame_names()[0], q0=readings).q

    def calibrated_commands(readings, T):
        return serial_ik(rob, cal.model, T, frame=rob.target_frame_names()[0], q0=readings).q

    def true_tool(readings):
        return plain_fk(sim.ex.model_true, readings, "tool0")

    return types.SimpleNamespace(
        name="ur5", fam=FAMILY, robot_args=["--robot", sim.urdf, "--tip", "tool0"], cal_path=sim.cal_path, cal=cal,
        rob=rob, names=FAMILY.reading_names(rob), label="tip", T=sim.desired, far=far,
        far_reason=r"the pose is outside the workspace \(the inverse kinematics stops [0-9.]+ away", predict_tool=[f"tip_{c}" for c in POSE],
        start_names=tuple(rob.joint_names), kept=(), angular=np.ones(6, dtype=bool),
        reading_angular=np.ones(6, dtype=bool),
        val_readings=sim.ex.q_va, val_T=sim.ex.truth_va, val_frame=1, val_slot=0, val_start=sim.ex.q_va,
        val_data=FAMILY.read_data(rob, str(tmp_path / "va.csv")), true_tool=true_tool,
        nominal_commands=nominal_commands, calibrated_commands=calibrated_commands,
        held_out=sim.validation["after"]["pos_max_m"], summary_tol=4e-5, sim=sim,
        bad_options=[(["--calibration", sim.cal_path, "--keep", "q1"], "--keep: only for the IWR"),
                     (["--calibration", sim.cal_path, "--robot", "ur10"], "not 'ur10'"),
                     (["--calibration", sim.cal_path, "--tip", "wrist_1_link"], "tip frame"),
                     (["--robot", sim.urdf, "--tip", "nope"], "'nope'")])
