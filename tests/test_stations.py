"""Closed-form registration of several tracker stations (iwr_calib.calibrate.stations), with known frames."""

from __future__ import annotations

import numpy as np
import pytest

import iwr_calib
from iwr_calib.calibrate.stations import register_station, register_stations
from iwr_calib.errors import DataError
from iwr_calib.model import se3
from iwr_calib.model.workspace import sample_configurations


def random_pose(rng, spread=3.0):
    return se3.exp6(np.r_[rng.normal(0, spread, 3), rng.normal(0, 1.5, 3)])


def test_register_station_recovers_a_known_frame():
    rng = np.random.default_rng(0)
    pred = rng.uniform(-1, 1, (12, 3))
    T = random_pose(rng)                                      # T_P_station
    measured = se3.transform_points(se3.inv(T), pred)         # the station sees the points in its frame
    np.testing.assert_allclose(register_station(pred, measured, "B"), T, atol=1e-12)


def test_register_station_with_noise_is_the_least_squares_frame():
    rng = np.random.default_rng(1)
    pred = rng.uniform(-1, 1, (40, 3))
    T = random_pose(rng)
    measured = se3.transform_points(se3.inv(T), pred) + rng.normal(0, 1e-5, (40, 3))
    T_hat = register_station(pred, measured)
    # perturbing the estimate in any direction raises the sum of squares (a minimum)
    cost = lambda X: np.sum((se3.transform_points(X, measured) - pred) ** 2)  # noqa: E731
    c0 = cost(T_hat)
    for k in range(6):
        for s in (-1e-6, 1e-6):
            xi = np.zeros(6)
            xi[k] = s
            assert cost(T_hat @ se3.exp6(xi)) > c0
    assert np.linalg.norm(T_hat[:3, 3] - T[:3, 3]) < 1e-4


def test_stations_on_the_iwr_in_the_reference_frame():
    """Three stations around the nominal IWR, the base 1 m off: every frame in M (the first station's) exact."""
    rob = iwr_calib.load_robot("iwr")
    c = sample_configurations(rob.geometry, rob.ranges, 30, seed=2)
    pred_S = c.T_M_T[:, :3, 3]                                 # nominal robot, base = identity: frame S
    rng = np.random.default_rng(3)
    T_S_st = {"A": random_pose(rng), "B": random_pose(rng), "7": random_pose(rng)}
    stations = np.array(["A"] * 10 + ["7"] * 8 + ["B"] * 12, dtype=object)
    stations = stations[rng.permutation(30)]
    stations[0] = "B"                                          # the first row's station is the reference
    meas = np.array([se3.transform_points(se3.inv(T_S_st[s]), p) for s, p in zip(stations, pred_S)])
    out = register_stations(pred_S, meas, stations)
    assert out.reference == "B"
    T_M_S = se3.inv(T_S_st["B"])
    np.testing.assert_allclose(out.T_M_P, T_M_S, atol=1e-12)
    for s, T in T_S_st.items():
        np.testing.assert_allclose(out.frames[s], T_M_S @ T, atol=1e-12)
    np.testing.assert_array_equal(out.frames["B"], np.eye(4))
    assert out.rows == {"B": 12, "A": 10, "7": 8}
    # an integer station column, another reference
    ints = np.array([{"A": 1, "B": 2, "7": 7}[s] for s in stations])
    out7 = register_stations(pred_S, meas, ints, reference=7)
    np.testing.assert_allclose(out7.frames["2"], se3.inv(T_S_st["7"]) @ T_S_st["B"], atol=1e-12)
    d = out7.to_dict()
    assert d["reference"] == "7" and d["stations"]["1"]["rows"] == 10


def test_too_few_rows_name_the_station():
    rng = np.random.default_rng(4)
    pred = rng.uniform(-1, 1, (7, 3))
    st = ["A"] * 5 + ["B"] * 2
    with pytest.raises(DataError) as err:
        register_stations(pred, pred, st)
    assert str(err.value) == "station 'B': 2 rows, at least 3 non-collinear points are needed to fix its frame"


def test_collinear_rows_name_the_station():
    rng = np.random.default_rng(5)
    pred = rng.uniform(-1, 1, (9, 3))
    line = np.outer(np.linspace(0, 1, 4), [1.0, 2.0, -0.5]) + 0.3
    pred[5:] = line
    st = ["north"] * 5 + ["south"] * 4
    with pytest.raises(DataError, match=r"station 'south': its 4 rows' measured points are \(nearly\) collinear") as e:
        register_stations(pred, pred, st)
    assert "\n" not in str(e.value)
    line[1] += [0, 0, 1e-3]                                    # 1 mm off the line: fixed
    pred[5:] = line
    assert set(register_stations(pred, pred, st).frames) == {"north", "south"}


def test_unknown_reference_and_nan_rows():
    rng = np.random.default_rng(6)
    pred = rng.uniform(-1, 1, (5, 3))
    with pytest.raises(DataError, match="--reference-station 'C': no row is measured from it"):
        register_stations(pred, pred, ["A"] * 5, reference="C")
    meas = pred.copy()
    meas[1] = np.nan                                           # an unseen target: that row is left out
    assert register_stations(pred, meas, ["A"] * 5).rows == {"A": 4}
    meas[2:4] = np.nan
    with pytest.raises(DataError, match="station 'A': 2 rows"):
        register_stations(pred, meas, ["A"] * 5)
