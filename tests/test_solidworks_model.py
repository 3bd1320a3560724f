"""The ``iwr`` config reproduces the thesis' Solidworks data (Ch. 5, Tables 11 and 12).

Table 12's wire lengths give the tool pose in the wire frame {w} (= the measurement frame M) by
the 3-2-1 trilateration of :mod:`iwr_calib.measure.wires` (Table 10 geometry with the errata of
``shared/data/README.md``).  With M offset from S by a translation t fitted by least squares,
the ``iwr`` inverse kinematics must then reproduce Table 11's leg lengths from those poses and
Table 11's carriage readings.  Poses that do not fit (per-pose rms leg error > 5x the median)
are excluded robustly and reported; the rest must fit to rms < 0.03 mm.

Finding (see test_unfit_poses_are_a_q4_error): poses 1-3 do not fit (~0.67 mm rms, legs 1-2
off by ~1.1 mm); each fits to < 0.015 mm if q4 is 0.119 deg larger than printed (47.119 deg for
the printed 47 deg), i.e. the Solidworks model of those three poses had a different q4.

Run with ``pytest -s`` to see the per-pose table.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares
from _ci import need

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.measure import wires
from iwr_calib.model.robot import load_robot

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data" / "solidworks_ch5.csv"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "thesis_solidworks_tables_11_12.csv"  # ../shared beside the repo
RMS_LIMIT = 0.03e-3      # m, the requirement
OUTLIER_FACTOR = 5.0     # a pose is excluded when its rms leg error exceeds 5x the median


def _read_repo_csv(path: Path) -> dict:
    rows = list(csv.DictReader(path.open()))
    col = lambda names: np.array([[float(r[c]) for c in names] for r in rows])  # noqa: E731
    return {"pose": np.array([int(r["pose"]) for r in rows]), "q": col(["q1", "q2", "q3", "q4"]),
            "legs": col([f"l{i}" for i in range(1, 7)]), "r": col([f"r{i}" for i in range(1, 7)])}


def _read_shared_csv(path: Path) -> dict:
    """The thesis transcription (mm, deg) converted to SI."""
    rows = list(csv.DictReader(path.open()))
    col = lambda names: np.array([[float(r[c]) for c in names] for r in rows])  # noqa: E731
    q = col(["q1_mm", "q2_mm", "q3_deg", "q4_deg"])
    q = np.column_stack([q[:, :2] * 1e-3, np.radians(q[:, 2:])])
    return {"pose": np.array([int(r["pose"]) for r in rows]), "q": q,
            "legs": col([f"d{i}_mm" for i in range(1, 7)]) * 1e-3, "r": col([f"r{i}_mm" for i in range(1, 7)]) * 1e-3}


def _load_data() -> dict:
    if DATA.is_file():
        return _read_repo_csv(DATA)
    if SHARED.is_file():
        return _read_shared_csv(SHARED)
    need(False, "no Solidworks data (data/solidworks_ch5.csv or the shared transcription)")


def _translation(t):
    T = np.eye(4)
    T[:3, 3] = t
    return T


class Fit:
    """The translation fit of T_M_S with robust exclusion of the poses that do not fit."""

    def __init__(self, robot, data):
        self.robot, self.data = robot, data
        self.pose = data["pose"]
        self.q, self.legs = data["q"], data["legs"]
        self.T_w_T = wires.pose_from_wires(wires.load_wire_system(), data["r"])
        g = robot.geometry
        # start: tool positions from the forward kinematics at M = S, against the measured ones
        fk0 = K.tool_poses(g, self.q, self.legs)
        t0 = np.median(self.T_w_T[:, :3, 3] - fk0.T_M_T[:, :3, 3], axis=0)
        fit = np.ones(len(self.pose), dtype=bool)
        history = []
        for _ in range(10):
            t = least_squares(lambda x: self.residuals(x)[fit].ravel(), t0, x_scale=0.1, xtol=1e-15,
                              ftol=1e-15, gtol=1e-15).x
            rms = np.sqrt(np.mean(self.residuals(t) ** 2, axis=1))
            new = rms <= OUTLIER_FACTOR * np.median(rms[fit])
            history.append((t, fit.copy()))
            if np.array_equal(new, fit):
                break
            fit, t0 = new, t
        self.t, self.fit, self.history = t, fit, history
        self.err = self.residuals(t)  # (N, 6) m
        self.pose_rms = np.sqrt(np.mean(self.err ** 2, axis=1))
        self.pose_max = np.max(np.abs(self.err), axis=1)
        self.rms = float(np.sqrt(np.mean(self.err[fit] ** 2)))
        self.max = float(np.max(np.abs(self.err[fit])))

    def geometry(self, t):
        return self.robot.geometry.copy(base=_translation(t))

    def residuals(self, t, legs=None, q=None):
        """Model leg readings minus Table 11's, (N, 6) m."""
        q = self.q if q is None else q
        return K.leg_lengths(self.geometry(t), q, self.T_w_T) - (self.legs if legs is None else legs)

    def report(self) -> str:
        lines = [f"fitted T_M_S translation: ({', '.join(f'{x * 1e3:.4f}' for x in self.t)}) mm",
                 f"rms {self.rms * 1e3:.4f} mm, max {self.max * 1e3:.4f} mm over {self.fit.sum()} poses; "
                 f"not fitting: {self.pose[~self.fit].tolist()}",
                 " pose   rms[mm]   max[mm]  fit"]
        lines += [f" {p:4d}  {r * 1e3:8.4f}  {m * 1e3:8.4f}  {'yes' if f else 'NO'}"
                  for p, r, m, f in zip(self.pose, self.pose_rms, self.pose_max, self.fit)]
        return "\n".join(lines)


@pytest.fixture(scope="module")
def fit():
    f = Fit(load_robot("iwr"), _load_data())
    print("\n" + f.report())
    return f


def test_iwr_reproduces_table11_leg_lengths(fit):
    assert len(fit.pose) == 45
    n_out = int((~fit.fit).sum())
    assert n_out <= 3, f"{n_out} poses do not fit:\n{fit.report()}"
    assert fit.rms < RMS_LIMIT, fit.report()
    assert fit.max < 0.1e-3, fit.report()
    # the excluded poses really are outliers, not borderline: > 10x the fitted rms
    assert np.all(fit.pose_rms[~fit.fit] > 10 * fit.rms)
    # the translation is determined by the data (not a flat direction of the fit)
    J = np.column_stack([(fit.residuals(fit.t + h)[fit.fit] - fit.residuals(fit.t - h)[fit.fit]).ravel() / 2e-6
                         for h in np.eye(3) * 1e-6])
    assert np.linalg.svd(J, compute_uv=False).min() > 1.0


def test_translation_is_the_whole_frame_offset(fit):
    """A full 6-DOF T_M_S fits no better: M and S are parallel (rotation < 0.1 mrad)."""
    sel = fit.fit

    def res6(x):
        g = fit.robot.geometry.copy(base=se3.exp6(x))
        return (K.leg_lengths(g, fit.q[sel], fit.T_w_T[sel]) - fit.legs[sel]).ravel()

    x = least_squares(res6, np.concatenate([fit.t, np.zeros(3)]), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    assert np.linalg.norm(x[3:]) < 1e-4
    assert np.sqrt(np.mean(res6(x) ** 2)) > 0.95 * fit.rms


def test_forward_kinematics_reproduces_wire_poses(fit):
    """Not what was fitted: tool poses from the ten readings vs the poses measured by the wires."""
    fk = K.tool_poses(fit.geometry(fit.t), fit.q, fit.legs, fit.T_w_T)
    dp = np.linalg.norm(fk.T_M_T[:, :3, 3] - fit.T_w_T[:, :3, 3], axis=1)
    da = se3.rotation_error(fk.T_M_T[:, :3, :3], fit.T_w_T[:, :3, :3])
    assert dp[fit.fit].max() < 0.1e-3, dp[fit.fit].max()
    assert da[fit.fit].max() < 1e-3, da[fit.fit].max()


def test_unfit_poses_are_a_q4_error(fit):
    """Each pose that does not fit is fitted (< 0.03 mm) by a q4 correction alone, < 0.5 deg."""
    for k in np.flatnonzero(~fit.fit):
        def res(dq4):
            q = fit.q[k:k + 1].copy()
            q[0, 3] += dq4[0]
            return (K.leg_lengths(fit.geometry(fit.t), q, fit.T_w_T[k:k + 1]) - fit.legs[k:k + 1]).ravel()

        sol = least_squares(res, [0.0])
        rms = float(np.sqrt(np.mean(sol.fun ** 2)))
        print(f"pose {fit.pose[k]}: q4 {math.degrees(fit.q[k, 3]):.3f} deg -> "
              f"{math.degrees(fit.q[k, 3] + sol.x[0]):.4f} deg fits to {rms * 1e3:.4f} mm rms")
        assert rms < RMS_LIMIT and abs(sol.x[0]) < math.radians(0.5)


def test_leg_numbering_matches_table11(fit):
    """The config's legs 1..6 are Table 11's d1..d6: any cyclic relabelling fits by > 1 mm rms."""
    for shift in range(1, 6):
        legs = np.roll(fit.legs, shift, axis=1)
        sol = least_squares(lambda x: fit.residuals(x, legs=legs).ravel(), fit.t)
        assert np.sqrt(np.mean(sol.fun ** 2)) > 1e-3, shift


def test_repo_csv_is_the_shared_transcription_in_si():
    need(DATA.is_file() and SHARED.is_file(), f"needs both {DATA} and {SHARED} (../shared beside the repository)")
    a, b = _read_repo_csv(DATA), _read_shared_csv(SHARED)
    for key in ("pose", "q", "legs", "r"):
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-12, err_msg=key)
