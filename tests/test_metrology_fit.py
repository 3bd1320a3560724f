"""Several tracker stations, the tracker's own noise and the uncertainty of predictions (issue 26).

Independent checks: station frames recovered within a few of their standard deviations; held-out
true errors of a three-station, position-only, tracker-weighted campaign within 1.5x of the noise
limit the fit's own covariance predicts; over repeated campaigns the squared Mahalanobis distance
of the true prediction errors averages about 3 and 85-99 % fall inside the 95 % ellipsoid (IWR
full poses with the inverse objective, IWR positions, a UR5); the predicted covariance equals
central differences of the predicted positions carried through the parameter covariance.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.calfile import LoadedCalibration, calibration_to_dict
from iwr_calib.calibrate.identify import calibrate
from iwr_calib.calibrate.uncertainty import coverage, mahalanobis2
from iwr_calib.errors import DataError
from iwr_calib.iwr.prediction import prediction_covariances
from iwr_calib.measure.dataset import Dataset, Noise
from iwr_calib.measure.tracker import TrackerNoise
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations

ROBOT = load_robot("iwr")
STATIONS = [np.eye(4), se3.exp6(np.array([3.0, 1.0, 0.5, 0.1, 0.2, 1.5])),
            se3.exp6(np.array([-2.0, 3.0, 0.2, -0.1, 0.05, -2.0]))]


def _truth(seed=0):
    rng = np.random.default_rng(seed)
    em = EM.make_error_model("full", ROBOT.geometry, ROBOT.config)
    theta = rng.normal(0, 1, em.n) * np.where([p.unit == "rad" for p in em.parameters], 1e-3, 0.5e-3)
    return em.geometry(theta)


def _loaded(cal) -> LoadedCalibration:
    return LoadedCalibration(data=calibration_to_dict(cal), geometry=cal.geometry, robot_config=ROBOT.config, path=None)


def _station_data(truth, cfg, noise, rng, labels="ABC"):
    T = K.tool_poses(truth, cfg.q, cfg.legs).T_M_T
    st = np.arange(len(T)) % len(labels)
    p = np.empty((len(T), 3))
    for i in range(len(T)):
        pm = (se3.inv(STATIONS[st[i]]) @ T[i])[:3, 3]
        p[i] = pm + np.linalg.cholesky(noise.covariance(pm[None])[0]) @ rng.standard_normal(3)
    return Dataset(q=cfg.q, legs=cfg.legs, position=p, station=np.array(list(labels))[st])


@pytest.fixture(scope="module")
def three_stations():
    truth = _truth()
    rng = np.random.default_rng(1)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 130, 2)
    noise = TrackerNoise(5e-6, 1e-5)
    first = type(cfg)(q=cfg.q[:90], legs=cfg.legs[:90], T_M_T=cfg.T_M_T[:90])
    data = _station_data(truth, first, noise, rng)
    cal = calibrate(ROBOT, data, noise=noise)
    return dict(truth=truth, cfg=cfg, noise=noise, data=data, cal=cal)


def test_station_frames_recovered_within_their_uncertainty(three_stations):
    cal = three_stations["cal"]
    st = cal.stations
    assert st["reference"] == "A" and np.array_equal(st["frames"]["A"], np.eye(4))
    for k, name in enumerate("BC"):
        err = se3.log6(se3.inv(STATIONS[k + 1]) @ st["frames"][name])
        z = err / st["std"][name]
        assert np.max(np.abs(z)) < 4.5, (name, z)
    assert 0.7 < cal.fit["reduced_chi2"] < 1.4          # the tracker weights make residuals unit-variance


def test_three_stations_tracker_weighted_reach_the_noise_limit(three_stations):
    c = three_stations
    cal, cfg = c["cal"], c["cfg"]
    q, legs = cfg.q[90:], cfg.legs[90:]
    T_true = K.tool_poses(c["truth"], q, legs).T_M_T
    T_pred = K.tool_poses(cal.geometry, q, legs).T_M_T
    rms = float(np.sqrt(np.mean(np.sum((T_pred[:, :3, 3] - T_true[:, :3, 3]) ** 2, axis=1))))
    cov = prediction_covariances(ROBOT, _loaded(cal), np.hstack([q, legs]))
    limit = float(np.sqrt(np.mean(np.trace(cov["tool_position"], axis1=1, axis2=2))))
    assert rms < 1.5 * limit, (rms, limit)


def test_a_station_with_too_few_rows_is_named():
    truth = _truth()
    rng = np.random.default_rng(4)
    cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 40, 5)
    data = _station_data(truth, cfg, TrackerNoise(5e-6, 1e-5), rng, labels="A")
    data.station[-2:] = "B"                         # two rows from station B: its frame is not fixed
    with pytest.raises(DataError, match="station 'B': 2 rows, at least 3 non-collinear points"):
        calibrate(ROBOT, data, noise=TrackerNoise(5e-6, 1e-5))


def _campaigns(position_only: bool, n_campaigns: int):
    truth = _truth(7)
    cfg_v = sample_configurations(ROBOT.geometry, ROBOT.ranges, 40, 99)
    T_v = K.tool_poses(truth, cfg_v.q, cfg_v.legs).T_M_T
    noise = Noise(position=1e-5, rotation=1e-5, leg=1e-5)
    d2 = []
    for c in range(n_campaigns):
        rng = np.random.default_rng(100 + c)
        cfg = sample_configurations(ROBOT.geometry, ROBOT.ranges, 40, 1000 + c)
        T = K.tool_poses(truth, cfg.q, cfg.legs).T_M_T
        if position_only:
            data = Dataset(q=cfg.q, legs=cfg.legs, position=T[:, :3, 3] + rng.normal(0, 1e-5, (40, 3)))
        else:
            Tm = T @ se3.exp6(np.column_stack([np.zeros((40, 3)), rng.normal(0, 1e-5, (40, 3))]))
            Tm[:, :3, 3] += rng.normal(0, 1e-5, (40, 3))
            data = Dataset(q=cfg.q, legs=cfg.legs, T_M_T=Tm)
        cal = calibrate(ROBOT, data, noise=noise, reject_outliers=False)
        cov = prediction_covariances(ROBOT, _loaded(cal), np.hstack([cfg_v.q, cfg_v.legs]))
        e = K.tool_poses(cal.geometry, cfg_v.q, cfg_v.legs).T_M_T[:, :3, 3] - T_v[:, :3, 3]
        d2.append(mahalanobis2(e, cov["tool_position"]))
    return coverage(np.concatenate(d2))


@pytest.mark.parametrize("position_only", [False, True])
def test_predicted_uncertainty_is_calibrated_over_repeated_campaigns(position_only):
    cov = _campaigns(position_only, 6)
    assert 2.2 < cov["mean_mahalanobis2"] < 4.2, cov
    assert 0.85 <= cov["inside_95"] <= 0.99, cov


def test_serial_covariance_equals_central_differences_and_covers_true_errors():
    from iwr_calib.serial.calfile import serial_calibration_dict
    from iwr_calib.serial.calibration import calibrate_serial
    from iwr_calib.serial.load import load_serial
    from iwr_calib.serial.prediction import prediction_covariances as serial_covs
    from iwr_calib.serial.simulate import random_errors

    rob = load_serial("ur5")
    rng = np.random.default_rng(3)
    theta = random_errors(rob, rng)
    model = rob.perturbed_model(theta)
    qv = rob.random_configurations(30, rng)
    Tv = rob.tool_poses(qv, model=model)
    d2 = []
    for c in range(5):
        r = np.random.default_rng(50 + c)
        q = rob.random_configurations(40, r)
        T = rob.tool_poses(q, model=model)
        Tm = T.copy()
        Tm[:, :3, 3] += r.normal(0, 1e-5, (40, 3))
        cal = calibrate_serial(rob, q, p_meas=Tm[:, :3, 3], noise=Noise(position=1e-5, rotation=1e-5, leg=1e-5),
                               reject_outliers=False)
        d = serial_calibration_dict(cal, kinds=["point"], numbers=[1])

        class Loaded:                                    # what a loaded CAL.json offers the prediction
            data, path, robot = d, None, rob
            theta = cal.theta
            base_registered = cal.base_registered
            stiffness = None
            position_only = True

        cov = serial_covs(rob, Loaded(), qv)
        e = rob.tool_poses(qv, cal.theta, cal.base_registered)[:, :3, 3] - Tv[:, :3, 3]
        d2.append(mahalanobis2(e, cov["target_position"][:, 0]))
        if c == 0:     # independent: central differences of the predicted points, carried through C
            idx = [i for i, p in enumerate(rob.parameters) if p.name in d["covariance"]["parameters"]]
            C = np.asarray(d["covariance"]["matrix"])
            names = [rob.parameters[i].name for i in idx]
            C = C[np.ix_([d["covariance"]["parameters"].index(n) for n in names],
                         [d["covariance"]["parameters"].index(n) for n in names])]
            h = 1e-7
            J = []
            for i in idx:
                tp, tm = cal.theta.copy(), cal.theta.copy()
                tp[i] += h
                tm[i] -= h
                J.append((rob.tool_poses(qv[:5], tp, cal.base_registered)[:, :3, 3] -
                          rob.tool_poses(qv[:5], tm, cal.base_registered)[:, :3, 3]) / (2 * h))
            J = np.stack(J, axis=-1)
            S_fd = J @ C @ np.swapaxes(J, 1, 2)
            np.testing.assert_allclose(cov["target_position"][:5, 0], S_fd, rtol=1e-5, atol=1e-18)
    cv = coverage(np.concatenate(d2))
    assert 2.0 < cv["mean_mahalanobis2"] < 4.5 and 0.85 <= cv["inside_95"] <= 0.995, cv


def test_cli_stations_uncertainty_round_trip(three_stations, tmp_path):
    """A station column in, CAL.json's stations and covariance out; predict --station and --uncertainty."""
    from iwr_calib.cli.app import main
    from iwr_calib.measure.csvio import Measurements, write_measurements

    c = three_stations
    d = c["data"]
    write_measurements(tmp_path / "id.csv", Measurements(q=d.q, legs=d.legs, position=d.position, station=d.station))
    assert main(["calibrate", str(tmp_path / "id.csv"), "--out", str(tmp_path / "cal.json"), "--noise",
                 "tracker:5e-6,1e-5"]) == 0
    cal = json.loads((tmp_path / "cal.json").read_text())
    assert cal["stations"]["reference"] == "A" and set(cal["stations"]["frames"]) == {"A", "B", "C"}
    assert cal["noise"]["kind"] == "tracker" and cal["covariance"]["parameters"]
    q, legs = c["cfg"].q[90:], c["cfg"].legs[90:]
    write_measurements(tmp_path / "r.csv", Measurements(q=q, legs=legs))
    assert main(["predict", str(tmp_path / "r.csv"), "--calibration", str(tmp_path / "cal.json"), "--out",
                 str(tmp_path / "pm.csv"), "--uncertainty"]) == 0
    assert main(["predict", str(tmp_path / "r.csv"), "--calibration", str(tmp_path / "cal.json"), "--out",
                 str(tmp_path / "pb.csv"), "--station", "B", "--uncertainty"]) == 0
    pm = np.genfromtxt(tmp_path / "pm.csv", delimiter=",", names=True)
    pb = np.genfromtxt(tmp_path / "pb.csv", delimiter=",", names=True)
    F = se3.pose_from_position_quat(np.array(cal["stations"]["frames"]["B"]["xyz"]),
                                    np.array(cal["stations"]["frames"]["B"]["quat"]))
    xyz_m = np.column_stack([pm["x"], pm["y"], pm["z"]])
    np.testing.assert_allclose(np.column_stack([pb["x"], pb["y"], pb["z"]]), xyz_m @ F[:3, :3] - F[:3, 3] @ F[:3, :3],
                               atol=1e-12)
    tr_m = pm["cov_xx"] + pm["cov_yy"] + pm["cov_zz"]
    tr_b = pb["cov_xx"] + pb["cov_yy"] + pb["cov_zz"]
    np.testing.assert_allclose(tr_b, tr_m, rtol=1e-9)                 # a rotation keeps the trace
    assert np.all(tr_m > 0) and np.sqrt(np.mean(tr_m)) < 1e-4
    assert main(["predict", str(tmp_path / "r.csv"), "--calibration", str(tmp_path / "cal.json"), "--out",
                 str(tmp_path / "px.csv"), "--station", "Z"]) == 2


def test_identifiability_of_station_data_is_the_calibrations(three_stations):
    """``identifiability`` on data of several stations (and the tracker noise model) analyses the
    problem ``calibrate`` solves: the stations' twists among the parameters and the same identifiable
    set (it used to analyse the one-frame problem, which has fewer unknowns than the fit)."""
    from iwr_calib.calibrate.identify import analyse_data

    cal = three_stations["cal"]
    ident, kind, unclosed = analyse_data(ROBOT, three_stations["data"], model="full", noise=three_stations["noise"])
    assert kind == "forward" and unclosed == []
    assert [p.name for p in ident.parameters] == [p.name for p in cal.parameters]
    assert ident.identifiable == cal.identifiability.identifiable
    assert sum(p.element.startswith("station") for p in ident.parameters) == 12     # B and C: 6 each
    from dataclasses import replace

    one_frame = replace(three_stations["data"], station=None)       # what was analysed before
    plain, _, _ = analyse_data(ROBOT, one_frame, model="full", noise=three_stations["noise"])
    assert len(plain.parameters) == len(ident.parameters) - 12 and plain.rank == ident.rank - 12


def test_serial_identifiability_of_station_data_is_the_calibrations(tmp_path, capsys):
    """The same for a serial robot: a UR5 file whose rows 2, 4, ... are seen from a second station
    (their points expressed in its frame): ``identifiability`` lists that station's six twist parameters
    and the identifiable set ``calibrate`` then reports."""
    import csv

    from cli_run import ok

    ok(capsys, "simulate", "--robot", "ur5", "--out", tmp_path / "s", "--poses", "40", "--seed", "6")
    rows = list(csv.DictReader(open(tmp_path / "s" / "identification.csv", newline="")))
    joints = [c for c in rows[0] if c.rstrip("0123456789") not in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    T_B = STATIONS[1]
    with open(tmp_path / "st.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(joints + ["x1", "y1", "z1", "station"])
        for i, r in enumerate(rows):
            p = np.array([float(r[c]) for c in ("x1", "y1", "z1")])
            if i % 2:
                p = se3.transform_points(se3.inv(T_B), p[None])[0]
            w.writerow([r[c] for c in joints] + [repr(float(v)) for v in p] + ["A" if i % 2 == 0 else "B"])
    d = json.loads(ok(capsys, "identifiability", tmp_path / "st.csv", "--robot", "ur5", "--json"))
    twists = [n for n in d["identifiable"] if n.startswith("station")]
    assert twists == [f"station:B.placement.{a}" for a in ("tx", "ty", "tz", "rx", "ry", "rz")], twists
    ok(capsys, "calibrate", tmp_path / "st.csv", "--robot", "ur5", "--out", tmp_path / "c.json")
    cal = json.loads((tmp_path / "c.json").read_text())
    assert set(d["identifiable"]) == set(cal["identifiable"])
