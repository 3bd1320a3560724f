"""What compensation buys on the validation poses (the report's "compensation" page).

For each validation pose (carriage readings as measured, desired pose = the measured pose):

* the calibrated commands: legs by inverse kinematics of the calibrated geometry;
* the nominal commands: legs by inverse kinematics of the nominal geometry, its base registered
  to the data in closed form (as the "before" of :func:`iwr_calib.calibrate.validate.before_after`);
* the predicted pose error of sending the nominal commands: forward kinematics of the
  calibrated geometry (the best model of the robot) at the nominal commands, against the
  desired pose.

:func:`compensation_summary` returns a small table (a JSON-ready dict, SI units) and a
matplotlib figure (millimetres): per pose, the position error of nominal commands and the six
leg corrections (calibrated minus nominal command).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry

MM = 1e3
LEG_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


def rms_max(x: np.ndarray) -> tuple[float | None, float | None]:
    """RMS and max |x| of the finite entries (None, None when there is none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return None, None
    return float(np.sqrt(np.mean(x ** 2))), float(np.max(np.abs(x)))


def compensation_summary(nominal: Geometry, calibrated: Geometry, q: np.ndarray, T_desired: np.ndarray, *,
                         legs: np.ndarray | None = None, register: bool = True, figure: bool = True):
    """``(table, figure)`` for validation poses: carriage ``q (N, 4)``, desired ``T_desired (N, 4, 4)`` in M.

    ``legs (N, 6)``: the measured leg readings, used (with the desired positions) to register
    the nominal base when ``register``.  ``table`` keys (SI): ``n_poses``, ``n_closed``,
    ``leg_correction_rms_m``/``_max_m`` (calibrated minus nominal leg commands),
    ``nominal_commands_pos_rms_m``/``_max_m``, ``nominal_commands_rot_rms_rad``/``_max_rad``
    (predicted error of sending nominal commands), and ``per_pose``: a list of
    ``{pose, leg_correction_m (6), position_error_m, rotation_error_rad}`` (1-based poses).
    ``figure``: a :class:`matplotlib.figure.Figure` (None with ``figure=False``).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    T = np.asarray(T_desired, dtype=float).reshape(-1, 4, 4)
    g0 = nominal
    if register and legs is not None:
        from iwr_calib.calibrate.registration import register_base

        g0 = nominal.copy(base=register_base(nominal, q, np.asarray(legs, dtype=float), T[:, :3, 3]))
    legs_cal = K.leg_lengths(calibrated, q, T)
    legs_nom = K.leg_lengths(g0, q, T)
    fk = K.tool_poses(calibrated, q, legs_nom, raise_on_failure=False)
    dp = np.linalg.norm(fk.T_M_T[:, :3, 3] - T[:, :3, 3], axis=1)
    dr = se3.rotation_error(fk.T_M_T[:, :3, :3], T[:, :3, :3])
    dp[~fk.converged] = np.nan
    dr[~fk.converged] = np.nan
    corr = legs_cal - legs_nom
    table: dict = {"n_poses": int(len(q)), "n_closed": int(np.count_nonzero(fk.converged)),
             "nominal_registered": bool(register and legs is not None)}
    for key, x in (("leg_correction", corr), ("nominal_commands_pos", dp)):
        table[f"{key}_rms_m"], table[f"{key}_max_m"] = rms_max(x)
    table["nominal_commands_rot_rms_rad"], table["nominal_commands_rot_max_rad"] = rms_max(dr)
    table["per_pose"] = [{"pose": i + 1, "leg_correction_m": [float(v) for v in corr[i]],
                          "position_error_m": None if not np.isfinite(dp[i]) else float(dp[i]),
                          "rotation_error_rad": None if not np.isfinite(dr[i]) else float(dr[i])}
                         for i in range(len(q))]
    return table, (_figure(corr, dp) if figure else None)


def _figure(corr: np.ndarray, dp: np.ndarray):
    return correction_figure(dp, corr * MM, [f"l{i + 1}" for i in range(6)], list(LEG_COLORS[:6]),
                             "leg correction (mm)", "Calibrated minus nominal leg commands")


def correction_figure(dp: np.ndarray, corr_display: np.ndarray, labels: list[str], colors: list[str],
                      ylabel: str, title: str):
    """The compensation page's figure (both families): the predicted position error of sending the
    nominal commands (``dp`` in m, shown in mm) above the per-joint corrections, already in display
    units (``corr_display`` ``(n, k)``), one bar group per validation pose."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n, k = corr_display.shape
    fig = Figure(figsize=(max(6.0, 0.35 * n + 2), 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    x = np.arange(1, n + 1)
    ax1.bar(x, np.nan_to_num(dp) * MM, color="#c44e52")
    ax1.set_ylabel("position error (mm)")
    ax1.set_title("Predicted error of sending nominal commands")
    w = 0.8 / k
    for i in range(k):
        ax2.bar(x - 0.4 + w * (i + 0.5), np.nan_to_num(corr_display[:, i]), width=w, color=colors[i], label=labels[i])
    ax2.axhline(0.0, color="#444444", lw=0.6)
    ax2.set_ylabel(ylabel)
    ax2.set_xlabel("validation pose")
    ax2.set_title(title)
    ax2.legend(ncol=min(k, 7), fontsize="small", loc="upper right")
    ax2.set_xticks(x if n <= 40 else x[:: max(1, n // 20)])
    return fig
