"""What compensation buys on the validation poses (the report's "compensation" page), for every family.

For each validation pose (desired pose = the measured pose of the tool / a target, in M; start
readings as measured: the IWR holds its carriage there, a serial robot's inverse kinematics
starts there, so the same solution branch):

* the calibrated commands: the family's inverse kinematics (``solve_commands``) of the
  calibrated robot;
* the nominal commands: the same for the nominal robot, its measurement frame registered to the
  data in closed form (``registered_nominal``: the "before" of ``iwr-calib validate``);
* the predicted pose error of sending the nominal commands: the family's forward kinematics
  (``predict``) of the calibrated robot (the best model of the robot) at the nominal commands,
  against the desired pose.

Rows where either inverse kinematics finds no commands within the ranges, or the forward
kinematics is not evaluated, are left out of the statistics (``n_solved``).
:func:`compensation_summary` returns a JSON-ready table (SI: m, rad) and a matplotlib figure
(mm for lengths, mdeg for angles).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.model import se3

MM = 1e3
MDEG = np.rad2deg(1.0) * 1e3


def rms_max(x: np.ndarray) -> tuple[float | None, float | None]:
    """RMS and max |x| of the finite entries (None, None when there is none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return None, None
    return float(np.sqrt(np.mean(x ** 2))), float(np.max(np.abs(x)))


def _value(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def compensation_summary(fam, rob, cal, nominal, desired, *, figure: bool = True):
    """``(table, figure)``: calibrated vs nominal commands for the desired poses ``desired``
    (:class:`~iwr_calib.family.protocol.DesiredPoses`, in M) of the family ``fam``'s robot ``rob``.

    ``cal``: the family's calibration; ``nominal``: its nominal robot in the shape of a calibration
    (``fam.registered_nominal``).  The corrections are those of the readings not held
    (``desired.kept``: the IWR's carriage as measured, so its legs).  ``table`` keys (SI):
    ``n_poses``, ``n_solved``, ``frame``, ``readings`` and ``units`` (the corrected readings, "m"
    or "rad"), ``correction_rms``/``correction_max`` (per reading, calibrated minus nominal
    command), ``correction_rms_m``/``_max_m`` and ``correction_rms_rad``/``_max_rad`` (over the
    readings of that unit; None without any), ``nominal_commands_pos_rms_m``/``_max_m``,
    ``nominal_commands_rot_rms_rad``/``_max_rad`` (None for positions), and ``per_pose``:
    ``{pose, solved, correction, position_error_m, rotation_error_rad}`` (1-based poses).
    ``figure``: a :class:`matplotlib.figure.Figure` (None with ``figure=False``).
    """
    n = desired.n
    calibrated = fam.solve_commands(rob, cal, desired, max_reasons=0)
    commanded = fam.solve_commands(rob, nominal, desired, max_reasons=0)
    ok = np.asarray(calibrated.reachable, dtype=bool) & np.asarray(commanded.reachable, dtype=bool)
    names, units = list(fam.reading_names(rob)), list(fam.reading_units(rob))
    moved = [j for j, name in enumerate(names) if name not in desired.kept]
    angular = np.array([units[j] == "rad" for j in moved], dtype=bool)
    dp, dr = np.full(n, np.nan), np.full(n, np.nan)
    if ok.any():
        pred = fam.predict(rob, cal, np.asarray(commanded.readings, dtype=float)[ok])
        X = pred.tool if desired.slot is None else pred.targets[:, desired.slot]
        conv = np.asarray(pred.converged, dtype=bool)
        dp[ok] = np.where(conv, np.linalg.norm(X[:, :3, 3] - desired.p[ok], axis=1), np.nan)
        if desired.T is not None:
            dr[ok] = np.where(conv, se3.rotation_error(X[:, :3, :3], desired.T[ok, :3, :3]), np.nan)
        ok &= np.isfinite(dp)
    corr = np.full((n, len(moved)), np.nan)
    corr[ok] = (np.asarray(calibrated.readings, dtype=float)[ok][:, moved]
                - np.asarray(commanded.readings, dtype=float)[ok][:, moved])
    corr[:, angular] = (corr[:, angular] + np.pi) % (2 * np.pi) - np.pi      # continuous joints: the short way
    stats = [rms_max(corr[:, k]) for k in range(len(moved))]
    table: dict = {"n_poses": int(n), "n_solved": int(np.count_nonzero(ok)), "frame": desired.label,
                   "readings": [names[j] for j in moved], "units": [units[j] for j in moved],
                   "correction_rms": [s[0] for s in stats], "correction_max": [s[1] for s in stats]}
    table["correction_rms_m"], table["correction_max_m"] = rms_max(corr[:, ~angular])
    table["correction_rms_rad"], table["correction_max_rad"] = rms_max(corr[:, angular])
    table["nominal_commands_pos_rms_m"], table["nominal_commands_pos_max_m"] = rms_max(dp)
    table["nominal_commands_rot_rms_rad"], table["nominal_commands_rot_max_rad"] = \
        (None, None) if desired.T is None else rms_max(dr)
    table["per_pose"] = [{"pose": i + 1, "solved": bool(ok[i]), "correction": [_value(v) for v in corr[i]],
                          "position_error_m": _value(dp[i]), "rotation_error_rad": _value(dr[i])}
                         for i in range(n)]
    fig = None
    if figure:
        unit = "mdeg" if angular.all() else "mm" if not angular.any() else "mdeg, mm for lengths"
        fig = correction_figure(dp, np.where(angular, MDEG, MM) * corr, table["readings"],
                                [f"C{k % 10}" for k in range(len(moved))], f"correction ({unit})",
                                "Calibrated minus nominal commands")
    return table, fig


def correction_figure(dp: np.ndarray, corr_display: np.ndarray, labels: list[str], colors: list[str],
                      ylabel: str, title: str):
    """The compensation page's figure (every family): the predicted position error of sending the
    nominal commands (``dp`` in m, shown in mm) above the per-reading corrections, already in display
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
    w = 0.8 / max(k, 1)
    for i in range(k):
        ax2.bar(x - 0.4 + w * (i + 0.5), np.nan_to_num(corr_display[:, i]), width=w, color=colors[i], label=labels[i])
    ax2.axhline(0.0, color="#444444", lw=0.6)
    ax2.set_ylabel(ylabel)
    ax2.set_xlabel("validation pose")
    ax2.set_title(title)
    if k:
        ax2.legend(ncol=min(k, 7), fontsize="small", loc="upper right")
    ax2.set_xticks(x if n <= 40 else x[:: max(1, n // 20)])
    return fig
