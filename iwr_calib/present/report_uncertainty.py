"""The report's uncertainty map: the 95 % radius of the predicted tool position over the workspace.

For ``n`` workspace configurations of the calibrated robot (the family's ``report_workspace``,
seeded: the IWR's workspace sampling, a serial robot's joint ranges), the covariance ``S`` of the
predicted tool (tip) position in M comes from the calibration's parameter covariance (the family's
``prediction_covariances``, unloaded); the same section for every family.  The *95 % radius* is the largest semi-axis of the 95 % ellipsoid,
``r95 = sqrt(chi2_3(0.95) * lambda_max(S))`` with ``chi2_3(0.95) = 7.8147``: the predicted position
error stays inside a sphere of that radius with at least 95 % probability.  The calibration's own
fit error only (the measurement noise of a new measurement is not added).  SI inside; um shown.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.present import report_html as H

__all__ = ["CHI2_3_95", "radius95", "uncertainty_section"]

#: The 95 % quantile of the chi-square distribution with 3 degrees of freedom.
CHI2_3_95 = 7.814727903251178


def radius95(S: np.ndarray) -> np.ndarray:
    """``(N,)`` largest semi-axes (m) of the 95 % ellipsoids of position covariances ``S (N, 3, 3)`` (m^2)."""
    lam = np.linalg.eigvalsh(0.5 * (S + np.swapaxes(S, -1, -2)))[..., -1]
    return np.sqrt(CHI2_3_95 * np.clip(lam, 0.0, None))


def uncertainty_section(fam, rob, cal, *, n: int = 200, seed: int = 0) -> str:
    """HTML of the section for calibration ``cal`` of family ``fam`` (its robot ``rob``): ``n`` workspace
    readings of the family (``report_workspace``, seeded), the tool (tip) positions its ``predict``
    gives and their covariances (``prediction_covariances``, unloaded)."""
    record = fam.calibration_record(cal)
    if not record.get("covariance"):
        return H.p("The calibration file holds no parameter covariance (an older release, or the fit's covariance "
                   "was singular): no predicted uncertainty.")
    from iwr_calib.present.plots import _figure

    readings = np.asarray(fam.report_workspace(rob, cal, n, seed), dtype=float)
    pred = fam.predict(rob, cal, readings)
    ok = np.asarray(pred.converged, dtype=bool)
    readings, p = readings[ok], pred.tool[ok, :3, 3]
    S = fam.prediction_covariances(rob, cal, readings)["tool_position"]
    r = radius95(S) * 1e6
    fig = _figure(10, 4)
    axes = fig.subplots(1, 2)
    for ax, (i, j, label) in zip(axes, ((0, 1, "x-y"), (0, 2, "x-z"))):
        sc = ax.scatter(p[:, i], p[:, j], c=r, cmap="viridis", s=14)
        ax.set_xlabel(f"{'xyz'[i]} in M (m)")
        ax.set_ylabel(f"{'xyz'[j]} in M (m)")
        ax.set_title(f"95 % radius of the tool position, {label}")
        ax.set_aspect("equal", adjustable="datalim")
    fig.colorbar(sc, ax=list(axes), label="95 % radius (um)")
    rec = record["covariance"]
    s2 = rec.get("scaled_by_reduced_chi2")
    note = (f"times the fit's reduced chi-square {float(s2):.3g}, which keeps it true to the residuals' scatter"
            if s2 else "from the stated noise, not scaled")
    rows = [("median", f"{np.median(r):.2f}"), ("95th percentile", f"{np.percentile(r, 95):.2f}"),
            ("max", f"{np.max(r):.2f}")]
    return "\n".join([
        H.p(f"The tool position's predicted uncertainty over {len(r)} workspace configurations of the calibrated "
            "robot: the largest semi-axis of the 95 % ellipsoid, sqrt(7.815 lambda_max) of the position covariance "
            f"from the calibration's parameter covariance ({note}); the error of a new measurement is not included."),
        H.table(("95 % radius over the workspace", "um"), rows),
        H.img(fig, "95 % radius map")])
