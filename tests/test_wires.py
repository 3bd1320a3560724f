"""Tests of the 3-2-1 wire-based pose measurement system (iwr_calib.measure.wires, thesis Ch. 5)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from _ci import need

from iwr_calib.measure import wires as W
from iwr_calib.errors import ConfigError, DataError

ROOT = Path(__file__).resolve().parents[1]
YAML = ROOT / "robots" / "config" / "wires_thesis.yaml"
CSV = ROOT / "data" / "solidworks_ch5.csv"
SHARED = Path(os.environ.get("IWR_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")) / "thesis_solidworks_tables_11_12.csv"

WS = W.load_wire_system()


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def _random_poses(n: int, seed: int) -> np.ndarray:
    """Poses like the Solidworks ones: tool ~0.3-0.5 m below the wire base, tilted ~0.8 rad."""
    rng = np.random.default_rng(seed)
    ang = np.column_stack([rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.5, n), rng.uniform(0.6, 1.3, n)])
    t = np.column_stack([rng.uniform(-0.08, 0.03, n), rng.uniform(0.07, 0.27, n), rng.uniform(-0.53, -0.27, n)])
    return _pose(Rotation.from_euler("ZYX", ang).as_matrix(), t)


@pytest.fixture(scope="module")
def sw() -> dict[str, np.ndarray]:
    with CSV.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 45

    def g(*keys: str) -> np.ndarray:
        return np.array([[float(row[k]) for k in keys] for row in rows])

    return {
        "set": np.array([row["set"] for row in rows]),
        "r": g(*[f"r{i}" for i in range(1, 7)]),
        "ang": g("thesis_phi", "thesis_theta", "thesis_psi"),
        "pos": g("thesis_x", "thesis_y", "thesis_z"),
    }


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


def test_yaml_equals_builtin_default() -> None:
    ws = W.load_wire_system(YAML)
    for f in ("base_points", "effector_points"):
        np.testing.assert_allclose(getattr(ws, f), getattr(WS, f), rtol=0, atol=1e-15)
    for f in ("base_names", "effector_names", "wire_names", "wire_base", "wire_effector", "steps"):
        assert getattr(ws, f) == getattr(WS, f)
    assert ws.sigma_r == pytest.approx(1e-5 / np.sqrt(12), rel=1e-12)
    assert ws.intersection_tol == WS.intersection_tol
    # the errata: P_e2 = (-103.92, -60, 64.511) mm
    np.testing.assert_allclose(ws.effector_points[1], [-0.10392, -0.060, 0.064511], atol=1e-15)


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("version: 1", "version: 2", "version"),
        ("format: iwr-calib/wire-system", "format: something", "format"),
        ("  P_w1: [0.130, 0.0, 0.0]", "  P_w1: [130.0, 0.0, 0.0]", "metres"),
        ("  P_w1: [0.130, 0.0, 0.0]", "  P_w1: [0.130, 0.0]", "three finite"),
        ("  r6: [P_w6, P_e3]", "  r6: [P_w7, P_e3]", "wires.r6"),
        ("centres: [P_w4, P_w5, P_e1], side: -1", "centres: [P_w4, P_w5, P_e3], side: -1", "earlier step"),
        ("centres: [P_w4, P_w5, P_e1], side: -1", "centres: [P_w4, P_w1, P_e1], side: -1", "exactly one wire"),
        ("{solve: P_e3, centres: [P_w6, P_e1, P_e2], side: -1}",
         "{solve: P_e3, centres: [P_w6, P_e1, P_e2], side: 0}", "side"),
        ("intersection_tolerance: 1.0e-5", "intersection_tolerance: -1", "intersection_tolerance"),
        ("wires:", "wires: [", "YAML"),
    ],
)
def test_malformed_config(tmp_path: Path, old: str, new: str, match: str) -> None:
    text = YAML.read_text()
    assert old in text
    p = tmp_path / "w.yaml"
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=match) as ei:
        W.load_wire_system(p)
    assert "\n" not in str(ei.value)


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        W.load_wire_system(tmp_path / "nope.yaml")


# --------------------------------------------------------------------------------------------
# Forward model, Euler helpers
# --------------------------------------------------------------------------------------------


def test_wire_lengths_against_explicit_loop() -> None:
    T = _random_poses(5, 1)
    L = W.wire_lengths(WS, T)
    assert L.shape == (5, 6)
    ends = [(0, 0), (1, 0), (2, 0), (3, 1), (4, 1), (5, 2)]  # thesis: r1..r3 -> P_e1, r4,r5 -> P_e2, r6 -> P_e3
    for n in range(5):
        for k, (b, e) in enumerate(ends):
            pe = T[n, :3, :3] @ WS.effector_points[e] + T[n, :3, 3]
            assert L[n, k] == pytest.approx(np.linalg.norm(pe - WS.base_points[b]), abs=1e-15)
    assert W.wire_lengths(WS, T[0]).shape == (6,)


def test_euler_zyx_matches_scipy_intrinsic_zyx() -> None:
    rng = np.random.default_rng(2)
    ang = np.column_stack([rng.uniform(-3, 3, 50), rng.uniform(-1.5, 1.5, 50), rng.uniform(-3, 3, 50)])
    R = W.euler_zyx_to_matrix(ang)
    np.testing.assert_allclose(R, Rotation.from_euler("ZYX", ang).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(W.matrix_to_euler_zyx(R), ang, atol=1e-12)


# --------------------------------------------------------------------------------------------
# Trilateration
# --------------------------------------------------------------------------------------------


def _sphere_problem(n: int, seed: int, coplanar_z: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    C = rng.uniform(-0.2, 0.2, (n, 3, 3))
    if coplanar_z:
        C[:, :, 2] = rng.uniform(-0.1, 0.1, (n, 1))
    p = rng.uniform(-0.5, 0.5, (n, 3))
    r = np.linalg.norm(C - p[:, None, :], axis=-1)
    return C, r, p


def test_trilaterate_recovers_point_with_side_rule() -> None:
    C, r, p = _sphere_problem(200, 3, coplanar_z=False)
    side = np.sign(np.linalg.det(np.stack([C[:, 1] - C[:, 0], C[:, 2] - C[:, 0], p - C[:, 0]], axis=1)))
    np.testing.assert_allclose(W.trilaterate(C, r, side), p, atol=1e-12)
    # the other side is the mirror image in the centre plane
    q = W.trilaterate(C, r, -side)
    np.testing.assert_allclose(np.linalg.norm(C - q[:, None, :], axis=-1), r, atol=1e-12)
    # batch shapes (..., 3, 3)
    assert W.trilaterate(C.reshape(10, 20, 3, 3), r.reshape(10, 20, 3), side.reshape(10, 20)).shape == (10, 20, 3)


@pytest.mark.parametrize("method, coplanar", [("eq47", False), ("eq55", True)])
def test_trilaterate_agrees_with_thesis_formulas(method: str, coplanar: bool) -> None:
    C, r, p = _sphere_problem(300, 4, coplanar_z=coplanar)
    ours = np.stack([W.trilaterate(C, r, s) for s in (1, -1)], axis=1)
    theirs = np.stack([W.trilaterate_thesis(C, r, s, method) for s in (1, -1)], axis=1)
    # same pair of solutions (the two methods label the mirror solutions differently)
    d_same = np.abs(ours - theirs).max(axis=(1, 2))
    d_swap = np.abs(ours - theirs[:, ::-1]).max(axis=(1, 2))
    # the thesis' elimination loses digits when its pivots are small; 1e-9 m is still far below use
    assert np.max(np.minimum(d_same, d_swap)) < 1e-9


def test_thesis_formula_is_singular_where_ours_is_not() -> None:
    C, r, p = _sphere_problem(20, 5, coplanar_z=True)  # z1 = z2 = z3: eq. (47)-(54) divide by zero
    with pytest.raises(DataError, match="singular"):
        W.trilaterate_thesis(C, r, -1, "eq47")
    side = np.sign(np.linalg.det(np.stack([C[:, 1] - C[:, 0], C[:, 2] - C[:, 0], p - C[:, 0]], axis=1)))
    np.testing.assert_allclose(W.trilaterate(C, r, side), p, atol=1e-12)


def test_trilaterate_clamps_rounding_and_rejects_misses() -> None:
    C = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    # tangent case: p in the centre plane, sphere 1 shrunk by 1e-7 m -> clamped, p within ~1e-7 m
    p = np.array([0.3, 0.4, 0.0])
    r = np.linalg.norm(C - p, axis=1)
    q = W.trilaterate(C, r - [1e-7, 0, 0], -1)
    assert np.all(np.isfinite(q)) and np.linalg.norm(q - p) < 1e-6
    # a real miss names the row and the amount
    Cb = np.stack([C, C, C])
    rb = np.stack([r, r - [1e-3, 0, 0], r])
    with pytest.raises(DataError, match=r"row\(s\) 1 \(miss up to ") as ei:
        W.trilaterate(Cb, rb, -1)
    # r1 1 mm short of tangency: growing all three radii by the reported miss makes them meet
    miss = float(str(ei.value).split("miss up to ")[1].split(" m")[0])
    assert 1e-4 < miss <= 1e-3
    W.trilaterate(C, rb[1] + miss * 1.001, -1, tol=0.0)
    with pytest.raises(DataError, match="collinear"):
        W.trilaterate(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), np.ones(3), 1)


# --------------------------------------------------------------------------------------------
# Pose from wires
# --------------------------------------------------------------------------------------------


def test_round_trip_random_poses() -> None:
    T = _random_poses(2000, 6)
    r = W.wire_lengths(WS, T)
    for refine in (False, True):
        Tm = W.pose_from_wires(WS, r, refine=refine)
        assert np.max(np.abs(W.wire_lengths(WS, Tm) - r)) < 1e-9
        assert np.max(np.abs(Tm - T)) < 1e-9
        R = Tm[:, :3, :3]
        np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-13)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-13)
    assert W.pose_from_wires(WS, r[0]).shape == (4, 4)


def test_solidworks_poses_from_wires_match_printed(sw: dict[str, np.ndarray]) -> None:
    T = W.pose_from_wires(WS, sw["r"])
    ang = W.matrix_to_euler_zyx(T[:, :3, :3])
    pos = T[:, :3, 3]
    d_ang = np.abs(ang - sw["ang"])
    d_pos = np.abs(pos - sw["pos"])
    # measured: 0.00504 rad (printed to 0.01 rad) and 0.0075 mm (printed to 0.01 mm, plus the
    # 0.005 mm rounding of the wires themselves)
    print(f"\nSolidworks 45 poses: max |d angle| = {d_ang.max():.5f} rad, max |d pos| = {d_pos.max() * 1e3:.4f} mm")
    assert d_ang.max() < 0.0051
    assert d_pos.max() < 8e-6
    # every computed angle rounds to the printed one except one tie (pose 7 phi = 0.06496 -> 0.07)
    assert np.sum(np.any(np.abs(np.round(ang, 2) - sw["ang"]) > 1e-9, axis=1)) <= 1
    # the tool z axis points up towards the wire base (chirality of the mirror rule)
    assert np.min(T[:, 2, 2]) > 0.25

    # honest bound on the position deviations: printing (5 um) + wire rounding (5 um per wire)
    # propagated through the numerical derivative of pose_from_wires
    h = 1e-7
    dpdr = np.stack([(W.pose_from_wires(WS, sw["r"] + h * np.eye(6)[k])[:, :3, 3] - pos) / h for k in range(6)], -1)
    bound = 5e-6 + np.abs(dpdr).sum(axis=-1) * 5e-6
    assert np.all(d_pos <= bound)


def test_printed_poses_reproduce_wires_to_their_rounding(sw: dict[str, np.ndarray]) -> None:
    """Wires from the printed (rounded) poses vs the printed wires: up to 0.91 mm, all of it the
    effect of printing the angles to 0.01 rad (a 0.005 rad error on a 0.2-0.5 m lever)."""
    ang, pos, r = sw["ang"], sw["pos"], sw["r"]
    L = W.wire_lengths(WS, _pose(W.euler_zyx_to_matrix(ang), pos))
    dev = np.abs(L - r)
    print(f"\nwires from printed poses: max |d r| = {dev.max() * 1e3:.3f} mm")
    assert dev.max() < 1e-3
    h = 1e-7
    bound = np.full_like(r, 5e-6)  # the wires' own rounding
    for k in range(6):
        a2, p2 = ang.copy(), pos.copy()
        (a2[:, k] if k < 3 else p2[:, k - 3])[...] += h
        dr = np.abs(W.wire_lengths(WS, _pose(W.euler_zyx_to_matrix(a2), p2)) - L) / h
        bound += dr * (0.005 if k < 3 else 5e-6)
    ratio = dev / bound
    print(f"worst deviation / rounding bound = {ratio.max():.2f}")
    assert ratio.max() <= 1.0


def test_mirror_rule_is_the_only_one_that_fits(sw: dict[str, np.ndarray]) -> None:
    import dataclasses
    import itertools

    good = []
    for sides in itertools.product((-1, 1), repeat=3):
        ws = dataclasses.replace(WS, steps=tuple(dataclasses.replace(s, side=v) for s, v in zip(WS.steps, sides)))
        try:
            T = W.pose_from_wires(ws, sw["r"])
        except DataError:
            continue
        if np.abs(T[:, :3, 3] - sw["pos"]).max() < 1e-5:
            good.append(sides)
    assert good == [(-1, -1, -1)]


def test_thesis_negative_signs_give_the_same_points(sw: dict[str, np.ndarray]) -> None:
    """The thesis' rule (negative sign in eq. 60 for P_e1, in eq. 52 for P_e2 and P_e3)."""
    T = W.pose_from_wires(WS, sw["r"])
    n = len(T)
    E = WS.effector_points
    P = np.einsum("nij,kj->nki", T[:, :3, :3], E) + T[:, None, :3, 3]
    B = WS.base_points
    e1 = W.trilaterate_thesis(np.broadcast_to(B[:3], (n, 3, 3)), sw["r"][:, :3], -1, "eq55")
    C2 = np.stack([np.broadcast_to(B[3], (n, 3)), np.broadcast_to(B[4], (n, 3)), e1], axis=1)
    e2 = W.trilaterate_thesis(C2, np.column_stack([sw["r"][:, 3:5], np.full(n, np.linalg.norm(E[1] - E[0]))]), -1, "eq47")
    C3 = np.stack([np.broadcast_to(B[5], (n, 3)), e1, e2], axis=1)
    rad3 = np.column_stack([sw["r"][:, 5], np.full(n, np.linalg.norm(E[2] - E[0])), np.full(n, np.linalg.norm(E[2] - E[1]))])
    e3 = W.trilaterate_thesis(C3, rad3, -1, "eq47")
    np.testing.assert_allclose(np.stack([e1, e2, e3], axis=1), P, atol=1e-12)


@pytest.mark.parametrize("row, wire, value", [(0, 0, 0.010), (3, 5, 0.9), (7, 3, 0.05)])
def test_inconsistent_wires_raise(sw: dict[str, np.ndarray], row: int, wire: int, value: float) -> None:
    r = sw["r"].copy()
    r[row, wire] = value
    with pytest.raises(DataError, match=rf"row\(s\) {row}\b") as ei:
        W.pose_from_wires(WS, r)
    assert "\n" not in str(ei.value)


def test_non_finite_or_negative_wires_raise() -> None:
    r = W.wire_lengths(WS, _random_poses(3, 7))
    for bad in (np.nan, np.inf, -0.3, 0.0):
        rb = r.copy()
        rb[2, 1] = bad
        with pytest.raises(DataError, match=r"row\(s\) 2"):
            W.pose_from_wires(WS, rb)


# --------------------------------------------------------------------------------------------
# Uncertainty
# --------------------------------------------------------------------------------------------


def test_covariance_matches_monte_carlo(sw: dict[str, np.ndarray]) -> None:
    T0 = W.pose_from_wires(WS, sw["r"][:1])[0]
    r0 = W.wire_lengths(WS, T0)
    sigma = 2e-5
    cov = W.pose_covariance(WS, T0, sigma)
    assert cov.shape == (6, 6)
    rng = np.random.default_rng(8)
    n = 6000
    T = W.pose_from_wires(WS, r0 + rng.normal(0.0, sigma, (n, 6)))
    # independent small-error coordinates: tool-frame position offset and rotation vector
    dR = np.einsum("ji,njk->nik", T0[:3, :3], T[:, :3, :3])
    v = (T[:, :3, 3] - T0[:3, 3]) @ T0[:3, :3]
    w = Rotation.from_matrix(dR).as_rotvec()
    mc = np.cov(np.column_stack([v, w]).T)
    sd_lin = np.sqrt(np.diag(cov))
    sd_mc = np.sqrt(np.diag(mc))
    print(f"\nlinear sd (um, urad): {np.round(sd_lin * 1e6, 2)}\nMonte Carlo sd     : {np.round(sd_mc * 1e6, 2)}")
    np.testing.assert_allclose(sd_mc, sd_lin, rtol=0.10)
    corr_lin = cov / np.outer(sd_lin, sd_lin)
    corr_mc = mc / np.outer(sd_mc, sd_mc)
    assert np.max(np.abs(corr_lin - corr_mc)) < 0.1
    pos_sd, rot_sd = W.pose_std(cov)
    np.testing.assert_allclose(np.concatenate([pos_sd, rot_sd]), sd_lin)


def test_covariance_default_sigma_and_batches(sw: dict[str, np.ndarray]) -> None:
    T = W.pose_from_wires(WS, sw["r"])
    cov = W.pose_covariance(WS, T)
    assert cov.shape == (45, 6, 6)
    np.testing.assert_allclose(cov, np.swapaxes(cov, 1, 2), atol=1e-24)
    pos_sd, rot_sd = W.pose_std(cov)
    assert pos_sd.shape == rot_sd.shape == (45, 3)
    # Solidworks rounding (sigma 2.9 um per wire) gives pose sd of a few um and tens of urad
    assert 1e-7 < pos_sd.max() < 1e-4 and 1e-6 < rot_sd.max() < 1e-3
    np.testing.assert_allclose(W.pose_covariance(WS, T, WS.sigma_r * np.ones(6)), cov)


def test_covariance_singular_pose_raises() -> None:
    # all effector points in the wire base plane: r1..r3 horizontal, the height of P_e1 is lost
    T = np.eye(4)
    T[2, 3] = -WS.effector_points[0, 2]
    with pytest.raises(DataError, match="singular"):
        W.pose_covariance(WS, T)


# --------------------------------------------------------------------------------------------
# Property: any wire vector gives a valid pose or a DataError
# --------------------------------------------------------------------------------------------

_R_NOMINAL = W.wire_lengths(WS, _random_poses(1, 9))[0]

_any_length = st.one_of(
    st.floats(min_value=-0.1, max_value=1.5, allow_nan=False),
    st.sampled_from([0.0, np.nan, np.inf, -np.inf, 1e-300, 1e300]),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.one_of(
        st.lists(_any_length, min_size=6, max_size=6),
        st.lists(st.floats(min_value=-0.02, max_value=0.02), min_size=6, max_size=6).map(
            lambda d: list(_R_NOMINAL + np.asarray(d))
        ),
    )
)
def test_random_wire_vectors_give_pose_or_data_error(r: list[float]) -> None:
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            T = W.pose_from_wires(WS, np.asarray(r))
    except DataError as err:
        assert "\n" not in str(err) and "nan" not in str(err).lower()
        return
    assert T.shape == (4, 4) and np.all(np.isfinite(T))
    R = T[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


# --------------------------------------------------------------------------------------------
# The data file
# --------------------------------------------------------------------------------------------


def test_csv_header_and_units(sw: dict[str, np.ndarray]) -> None:
    header = CSV.read_text().splitlines()[0].split(",")
    assert header == (["pose", "set", "q1", "q2", "q3", "q4"] + [f"l{i}" for i in range(1, 7)]
                      + [f"r{i}" for i in range(1, 7)]
                      + ["thesis_phi", "thesis_theta", "thesis_psi", "thesis_x", "thesis_y", "thesis_z"])
    assert list(sw["set"]) == ["identification"] * 25 + ["verification"] * 20
    assert 0.15 < sw["r"].min() and sw["r"].max() < 0.7  # metres
    assert np.all(sw["pos"][:, 2] < -0.25)


def test_csv_regenerates_from_source(tmp_path: Path) -> None:
    need(SHARED.exists(), f"thesis transcription {SHARED} (../shared beside the repository) not available")
    out = tmp_path / "sw.csv"
    subprocess.run([sys.executable, str(ROOT / "data" / "make_solidworks_csv.py"), str(SHARED), "-o", str(out)],
                   check=True, capture_output=True)
    assert out.read_text() == CSV.read_text()
