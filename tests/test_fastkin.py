"""The compiled population kinematics equal the numpy kinematics (the reference)."""

import numpy as np
import pytest

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.model import fastkin
from iwr_calib.model import kinematics as K
from iwr_calib.iwr import simulation as S
from iwr_calib.model.robot import load_robot


@pytest.mark.parametrize("config,model", [("thesis_dh", "dh54"), ("iwr", "full"), ("iwr", "poe60")])
def test_population_legs_match_numpy(config, model):
    robot = load_robot(config)
    ex = S.simulate(robot, model=model, errors="random", n_identification=30, n_validation=1, noise=None, seed=4)
    em = EM.make_error_model(model, robot.geometry, robot.config)
    pop = np.random.default_rng(1).normal(0, 2e-3, (5, em.n))
    g = em.geometry(pop)
    d = ex.identification
    ref = K.leg_lengths(g, d.q, d.T_M_T)
    got = fastkin.leg_lengths_population(g, d.q, d.T_M_T)
    assert got.shape == (5, d.n, 6)
    assert np.max(np.abs(got - ref)) < 1e-14
    single = fastkin.leg_lengths_population(em.geometry(pop[2]), d.q, d.T_M_T)
    assert np.max(np.abs(single - ref[2])) < 1e-14
