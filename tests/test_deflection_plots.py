"""Publication 4's deflection map (iwr_calib.present.deflection_plots): it runs, and the carriage's
and the hexapod's shares add up to the whole robot's deflection to first order."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from iwr_calib.model import elastostatics as E
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.present.deflection_plots import MACHINING_WRENCH, deflection_map, plot_deflection_map


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def dmap(robot):
    return deflection_map(robot, n=60, seed=2)


def test_shares_add_up_to_first_order(dmap):
    """The deflection is linear in the compliances to first order: total = carriage + hexapod as
    twists, up to the second-order term |d|^2 / lever (~1e-3 of |d| at these 0.6 mm; seen 5e-5)."""
    total, car, hexa = (dmap.twists[k] for k in ("total", "carriage", "hexapod"))
    scale = np.abs(total).max(axis=1)
    assert np.all(np.abs(total - car - hexa).max(axis=1) <= 1e-3 * scale)
    np.testing.assert_allclose(dmap.position["total"], dmap.position["carriage"] + dmap.position["hexapod"],
                               rtol=0, atol=1e-3 * np.abs(dmap.position["total"]).max())
    # both subsystems matter: neither share is negligible under the machining wrench
    for share in ("carriage", "hexapod"):
        assert np.median(dmap.position_um(share)) > 20.0
        assert np.median(dmap.rotation_mrad(share)) > 0.05
    # the norms do not add, they satisfy the triangle inequality
    assert np.all(dmap.position_um("total") <= dmap.position_um("carriage") + dmap.position_um("hexapod") + 1e-6)


def test_shares_are_the_subsystems_alone(robot, dmap):
    """The carriage share is the loaded pose with the legs rigid (their readings held), whatever the
    legs' stiffness (here three times as compliant hoses)."""
    g = robot.geometry
    W = np.broadcast_to(MACHINING_WRENCH, (len(dmap.q), 6))
    soft_legs = E.loaded_readings(g, dmap.q, dmap.legs, W, np.r_[np.zeros(4), np.full(6, 2.0)], robot.stiffness)
    c = soft_legs.compliance.copy()
    c[:, 4:] = 0.0
    state = E.loaded_readings(g, dmap.q, dmap.legs, W, spec=robot.stiffness, compliance=c)
    assert np.array_equal(state.legs, dmap.legs)
    T = K.tool_poses(g, state.q, state.legs).T_M_T
    np.testing.assert_allclose(se3.log6(se3.inv(dmap.T_M_T) @ T), dmap.twists["carriage"], rtol=0, atol=1e-12)


def test_the_figure_and_the_summary(robot, dmap, tmp_path):
    fig = plot_deflection_map(dmap, path=tmp_path / "deflection.png")
    assert isinstance(fig, Figure) and len(fig.axes) == 6            # four panels and two colour bars
    assert (tmp_path / "deflection.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = dmap.summary()
    assert summary["total_position_um"]["median"] == pytest.approx(np.median(dmap.position_um()))
    assert 50 < summary["total_position_um"]["median"] < 500
    with pytest.raises(ValueError, match="wrench"):
        deflection_map(robot, np.zeros(3), n=2)
