"""The report's stiffness section: the identified joint stiffnesses next to nominal, and the deflection map.

Input: CAL.json's ``stiffness`` block (``joints``: per actuated joint its ``quantity``, ``value``,
``std``, ``nominal``, ``unit`` and whether the loads ``identified`` it; ``s``: the relative
compliances, ``1/k = (1 + s) / k_nominal``), written by a calibration of data under load
(docs/stiffness.md); the same table for every family.  The IWR's page adds Publication 4's
deflection map (:func:`deflection_section`, :func:`iwr_calib.present.deflection_plots.deflection_map`)
under the default machining wrench with the calibrated geometry and stiffness.  SI in the file; the table shows the file's units.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.present import report_html as H

__all__ = ["stiffness_section", "stiffness_rows", "deflection_section"]


def stiffness_rows(block: dict) -> list[tuple[str, str, str, str, str, str]]:
    """``(joint, quantity, nominal, identified +/- std, identified / nominal, unit)`` per joint of a
    CAL.json ``stiffness`` block; a joint the loads did not identify shows "held at nominal"."""
    rows = []
    for j in block.get("joints", []):
        nominal, value, std = float(j["nominal"]), float(j["value"]), j.get("std")
        if j.get("identified", True):
            est = f"{value:.4g} +/- {float(std):.2g}" if std is not None else f"{value:.4g}"
            ratio = f"{value / nominal:.3f}"
        else:
            est, ratio = "held at nominal", "1"
        rows.append((str(j["joint"]), str(j["quantity"]).replace("_", " "), f"{nominal:.4g}", est, ratio,
                     str(j.get("unit", ""))))
    return rows


def stiffness_section(d: dict) -> str:
    """HTML of the section (every family): the table of :func:`stiffness_rows` of CAL.json ``d``'s block."""
    block = d.get("stiffness")
    if not block:
        return H.p("The identification data carry no loads (no fx..mz columns, or all zero): no stiffness was "
                   "identified, and predictions use the robot's nominal stiffness under a given load "
                   "(docs/stiffness.md).")
    return "\n".join([
        H.p("Identified with the geometry from the loads of the identification data "
            f"({block.get('parametrization', 'relative compliances s')}). The standard deviations are "
            "the fit's, as for the geometric parameters."),
        H.table(("joint", "quantity", "nominal", "identified", "identified / nominal", "unit"),
                stiffness_rows(block), left=(0, 1, 5))])


def deflection_section(d: dict, robot, *, deflection_poses: int = 150) -> str:
    """HTML of the IWR's deflection map (Publication 4) under the machining wrench, the calibrated
    ``robot``'s geometry with CAL.json ``d``'s identified ``s``; empty without a stiffness block."""
    block = d.get("stiffness")
    if not block or getattr(robot, "stiffness", None) is None:
        return ""
    from iwr_calib.present.deflection_plots import MACHINING_WRENCH, deflection_map, plot_deflection_map

    dmap = deflection_map(robot, MACHINING_WRENCH, n=deflection_poses, s=np.asarray(block["s"], dtype=float))
    summary = dmap.summary()
    html = [H.p(f"Deflection of the calibrated robot under the machining wrench (fx, fy, fz, mx, my, mz) = "
                f"{tuple(float(x) for x in MACHINING_WRENCH)} N, N m on the tool frame, over "
                f"{deflection_poses} workspace configurations (Publication 4's map; the carriage alone: "
                "the legs rigid, the hexapod alone: the carriage rigid).")]
    rows = []
    for share, label in (("total", "whole robot"), ("carriage", "carriage alone"), ("hexapod", "hexapod alone")):
        pos, rot = summary[f"{share}_position_um"], summary[f"{share}_rotation_mrad"]
        rows.append((label, f"{pos['median']:.1f}", f"{pos['max']:.1f}", f"{rot['median']:.3f}",
                     f"{rot['max']:.3f}"))
    html.append(H.table(("deflection", "position median (um)", "position max (um)", "rotation median (mrad)",
                         "rotation max (mrad)"), rows))
    html.append(H.img(plot_deflection_map(dmap, title="calibrated stiffness"), "deflection map"))
    return "\n".join(html)
