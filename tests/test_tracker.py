"""The laser tracker's noise model (iwr_calib.measure.tracker) and ``--noise tracker:...``.

The covariance is checked against a Monte-Carlo of an instrument built independently here: a
distance meter (noise along the line of sight) and two angle encoders (azimuth about z,
elevation), the point rebuilt from its spherical coordinates.
"""

from __future__ import annotations

import numpy as np
import pytest

from iwr_calib.errors import UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise, parse_noise
from iwr_calib.measure.tracker import TrackerNoise, parse_tracker, position_covariance, position_whitening
from iwr_calib.model import se3

ALONG, ACROSS = 5e-6, 1e-5


def spherical(p):
    x, y, z = p
    return np.hypot(np.hypot(x, y), z), np.arctan2(y, x), np.arctan2(z, np.hypot(x, y))


def from_spherical(rho, az, el):
    return np.stack([rho * np.cos(el) * np.cos(az), rho * np.cos(el) * np.sin(az), rho * np.sin(el)], axis=-1)


def monte_carlo(p, sigma_rho, sigma_az, sigma_el, n=200_000, seed=0):
    """Sample covariance of a tracker's measurements of the point ``p`` (range + two encoders)."""
    rng = np.random.default_rng(seed)
    rho, az, el = spherical(np.asarray(p, float))
    y = from_spherical(rho + rng.normal(0, sigma_rho, n), az + rng.normal(0, sigma_az, n),
                       el + rng.normal(0, sigma_el, n))
    return np.cov(y.T)


@pytest.mark.parametrize("p", [(3.0, 0.0, 0.0), (1.2, -2.5, 0.0), (-4.0, 1.0, 0.0)])
def test_covariance_equals_a_tracker_with_two_encoders_on_horizontal_lines(p):
    """Elevation 0: both encoders move the point by r * sigma across the line of sight."""
    tn = TrackerNoise(ALONG, ACROSS)
    S_mc = monte_carlo(p, ALONG, ACROSS, ACROSS)
    S = tn.covariance(np.array([p]))[0]
    W = tn.whitening(np.array([p]))[0]
    # in whitened coordinates the MC covariance must be the identity (sampling error ~ sqrt(2/n) = 0.3 %)
    np.testing.assert_allclose(W @ S_mc @ W.T, np.eye(3), atol=0.015)
    r = np.linalg.norm(p)
    u = np.asarray(p) / r
    assert u @ S @ u == pytest.approx(ALONG ** 2, rel=1e-12)
    assert np.trace(S) == pytest.approx(ALONG ** 2 + 2 * (ACROSS * r) ** 2, rel=1e-12)


def test_covariance_at_elevation_matches_a_tracker_whose_horizontal_encoder_is_scaled():
    """At elevation e the horizontal encoder moves the point by r cos(e) sigma_az: the model is the tracker whose
    transverse deviation is ACROSS in every direction (sigma_az = ACROSS / cos e), and states an encoder of
    deviation ACROSS conservatively (horizontal lateral variance too large by 1 / cos^2 e)."""
    p = np.array([2.0, 1.0, 2.5])
    e = spherical(p)[2]
    tn = TrackerNoise(ALONG, ACROSS)
    W = tn.whitening(p[None])[0]
    S_mc = monte_carlo(p, ALONG, ACROSS / np.cos(e), ACROSS, seed=1)
    np.testing.assert_allclose(W @ S_mc @ W.T, np.eye(3), atol=0.015)
    S_enc = monte_carlo(p, ALONG, ACROSS, ACROSS, seed=2)        # equal encoders
    horiz = np.array([-np.sin(spherical(p)[1]), np.cos(spherical(p)[1]), 0.0])
    ratio = (horiz @ tn.covariance(p[None])[0] @ horiz) / (horiz @ S_enc @ horiz)
    assert ratio == pytest.approx(1 / np.cos(e) ** 2, rel=0.02)


def test_whitening_identity_batched_and_symmetric():
    rng = np.random.default_rng(3)
    p = rng.normal(0, 3.0, (500, 3))
    tn = TrackerNoise(4e-6, 7e-6)
    S, W = tn.covariance(p), tn.whitening(p)
    assert S.shape == W.shape == (500, 3, 3)
    np.testing.assert_allclose(np.swapaxes(W, 1, 2) @ W @ S, np.broadcast_to(np.eye(3), S.shape), atol=1e-10)
    np.testing.assert_allclose(W, np.swapaxes(W, 1, 2), atol=0)
    np.testing.assert_allclose(np.linalg.inv(S), np.swapaxes(W, 1, 2) @ W, rtol=1e-9)


def test_near_the_tracker_the_covariance_is_isotropic_and_finite():
    tn = TrackerNoise(ALONG, ACROSS)         # r0 = 0.5 m
    assert tn.floor_distance == pytest.approx(0.5)
    p = np.array([[0.0, 0.0, 0.0], [1e-300, 0, 0], [0.3, 0.2, -0.1], [0.5, 0, 0]])
    S, W = tn.covariance(p), tn.whitening(p)
    assert np.isfinite(S).all() and np.isfinite(W).all()
    np.testing.assert_allclose(S, np.broadcast_to(ALONG ** 2 * np.eye(3), S.shape), rtol=1e-12, atol=0)
    np.testing.assert_allclose(W, np.broadcast_to(np.eye(3) / ALONG, W.shape), rtol=1e-12, atol=0)
    # continuous through r0
    a, b = tn.covariance(np.array([[0.5 - 1e-9, 0, 0], [0.5 + 1e-9, 0, 0]]))
    np.testing.assert_allclose(a, b, rtol=1e-7)


def test_covariance_in_a_reference_frame():
    rng = np.random.default_rng(4)
    T = se3.exp6(np.r_[1.0, -2.0, 0.5, 0.3, -0.2, 1.1])               # pose of the station in M
    p_M = rng.normal(0, 2.0, (20, 3))
    tn = TrackerNoise(ALONG, ACROSS)
    p_st = se3.transform_points(se3.inv(T), p_M)
    R = T[:3, :3]
    np.testing.assert_allclose(tn.covariance_in(p_M, T), R @ tn.covariance(p_st) @ R.T, rtol=1e-12, atol=1e-25)
    Wm = tn.whitening_in(p_M, T)
    np.testing.assert_allclose(np.swapaxes(Wm, 1, 2) @ Wm @ tn.covariance_in(p_M, T),
                               np.broadcast_to(np.eye(3), (20, 3, 3)), atol=1e-10)
    # residual whitened in M = residual rotated into the station then whitened there
    e_M = rng.normal(0, 1e-5, (20, 3))
    e_st = e_M @ R
    np.testing.assert_allclose(np.einsum("nij,nj->ni", Wm, e_M),
                               np.einsum("nij,nj->ni", tn.whitening(p_st), e_st), rtol=1e-10)


def test_isotropic_equivalent_position():
    tn = TrackerNoise(ALONG, ACROSS)
    assert tn.position == pytest.approx(np.sqrt((ALONG ** 2 + 2 * (3.0 * ACROSS) ** 2) / 3), rel=1e-14)
    pts = np.array([[1.0, 0, 0], [0, 4.0, 0], [0.2, 0, 0]])          # the last is inside r0
    mean_trace = np.mean(np.trace(tn.covariance(pts), axis1=1, axis2=2))
    assert tn.at(pts).position == pytest.approx(np.sqrt(mean_trace / 3), rel=1e-12)
    assert tn.rotation == ACROSS and tn.leg == ALONG
    d = tn.to_dict()
    assert d["kind"] == "tracker" and d["along_m"] == ALONG and d["across_rad"] == ACROSS
    assert {"position_m", "rotation_rad", "leg_m"} <= set(d)


# ----------------------------------------------------------------------------- parsing
def test_parse_tracker_forms():
    tn = parse_noise("tracker:5e-6,1e-5", tracker=True)
    assert isinstance(tn, TrackerNoise)
    assert (tn.along, tn.across, tn.rotation, tn.leg) == (5e-6, 1e-5, 1e-5, 5e-6)
    tn = parse_noise("tracker:5e-6,1e-5,2e-5,1e-6", allow_none=False, tracker=True)
    assert (tn.rotation, tn.leg) == (2e-5, 1e-6)


def test_existing_forms_unchanged():
    assert parse_noise(None) is LASER_TRACKER and parse_noise("laser-tracker") is LASER_TRACKER
    assert parse_noise("none") is None
    assert parse_noise("2e-6") == Noise(leg=2e-6, position=2e-6, rotation=2e-6)
    assert parse_noise("2e-6,1e-5,3e-6", tracker=True) == Noise(leg=3e-6, position=2e-6, rotation=1e-5)
    with pytest.raises(UserError, match="SIGMA"):
        parse_noise("abc")


@pytest.mark.parametrize("text, match", [
    ("tracker:5e-6", "tracker:ALONG,ACROSS"),
    ("tracker:5e-6,1e-5,1,2,3", "tracker:ALONG,ACROSS"),
    ("tracker:5e-6,abc", "tracker:ALONG,ACROSS"),
    ("tracker:-5e-6,1e-5", "tracker:ALONG,ACROSS"),
    ("tracker:5e-6,nan", "tracker:ALONG,ACROSS"),
    ("tracker:0,1e-5", "must be positive"),
    ("tracker:5e-6,10", "10 um/m is 1e-5"),
    ("tracker:5,1e-5", "are in m"),
    ("tracker:", "tracker:ALONG,ACROSS"),
])
def test_parse_tracker_errors_are_one_line(text, match):
    with pytest.raises(UserError, match=match) as err:
        parse_noise(text, tracker=True)
    assert "\n" not in str(err.value) and repr(text) in str(err.value)


def test_tracker_zero_rotation_only_for_simulation():
    assert parse_tracker("tracker:5e-6,1e-5,0").rotation == 1e-12
    with pytest.raises(UserError, match="must be positive"):
        parse_tracker("tracker:5e-6,1e-5,0", allow_none=False)


def test_commands_without_tracker_weights_refuse_the_tracker_form():
    with pytest.raises(UserError, match="isotropic noise only") as err:
        parse_noise("tracker:5e-6,1e-5", allow_none=False)
    assert "\n" not in str(err.value)


def test_constructor_checks():
    with pytest.raises(ValueError):
        TrackerNoise(0.0, 1e-5)
    with pytest.raises(ValueError):
        TrackerNoise(1e-6, float("inf"))
    with pytest.raises(ValueError):
        TrackerNoise(1e-6, 1e-5).covariance(np.zeros(3))


def test_either_noise_model_gives_covariance_and_whitening():
    p = np.array([[3.0, 0.0, 0.0], [0.0, 1.0, 2.0]])
    iso = Noise(position=4e-6)
    np.testing.assert_array_equal(position_covariance(iso, p), np.broadcast_to(16e-12 * np.eye(3), (2, 3, 3)))
    np.testing.assert_allclose(position_whitening(iso, p), np.broadcast_to(np.eye(3) / 4e-6, (2, 3, 3)), rtol=1e-15)
    tn = TrackerNoise(ALONG, ACROSS)
    np.testing.assert_array_equal(position_covariance(tn, p), tn.covariance(p))
    np.testing.assert_array_equal(position_whitening(tn, p), tn.whitening(p))
