"""The records a robot family hands to the one calibration report (:mod:`iwr_calib.present.report`).

Part of the family interface (:mod:`iwr_calib.family.protocol`), so they live beside it.

The report is written once for every family; what differs between families is asked from the
family object (:class:`~iwr_calib.family.protocol.RobotFamily`'s report block):

* ``report_sections``: the ids of the page's sections, in order;
* ``report_data(rob, cal, path, units)``: the data file read for the report of ``cal``;
* ``report_errors(rob, cal, data)``: a :class:`ReportErrors` (the before/after statistics of
  ``validate``, the per-pose errors of the drawn tool, the measured targets, the view's state);
* ``report_section(sid, page)``: the ``(title, HTML)`` of a section the family writes itself
  (a :class:`ReportPage` tells it everything known), or None for the shared one;
* ``draw_report_robots(scene, rob, cal, view, idx, numbers)``: draw the nominal and calibrated
  robots at the rows ``idx`` (numbered ``numbers`` in the data file) into the pose-by-pose view
  (a :class:`DrawnRobots`; ``view`` None: at rest, no data).

SI inside (m, rad; positions in M); mm and degrees only on the page.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Target:
    """One measured target over the poses (m, in M).

    ``measured`` (N,3) holds NaN rows where the target was not seen.  ``before`` / ``after``
    (N,3): the positions the nominal / calibrated robot predicts for it; for the target named
    ``tool`` they may be None (then the tool positions of the drawn robots are used).
    """

    name: str
    measured: np.ndarray
    before: np.ndarray | None = None
    after: np.ndarray | None = None


__all__ = ["ReportErrors", "ReportPage", "DrawnRobots"]


@dataclass
class ReportErrors:
    """What the report shows of a calibration on one data file (every array over its ``n`` rows).

    ``ba``: ``{"before", "after", ...}`` statistics of ``validate`` (SI); ``before``/``after``:
    per-pose errors of the drawn tool (or first target) in the layout of
    :func:`iwr_calib.calibrate.validate.pose_errors` (``position`` (N,) m, ``rotation`` (N,) rad,
    ``position_vectors``, ``rotation_vectors`` when oriented, ``predicted`` (N,4,4), ``legs`` when
    the family has them); ``numbers``: each row's number in the data file; ``oriented``: the
    orientation charts and columns apply; ``legs``: the leg chart applies; ``targets``: the
    per-target table's rows (the tool first, as measured, before and after); ``explanation``: the
    validation paragraph after its first sentence; ``subject``: whose per-pose errors are charted
    when not plainly the tool (a target's name).  The view: ``measured`` (the tool's (N,3) or
    (N,4,4) for its triad, or None), ``view_targets`` (the targets drawn with their error vectors),
    ``rot_before``/``rot_after`` (N,) rad for the labels, ``measured_words`` (how the legend names
    the measured points) and ``view`` (the family's own drawing state, handed back to
    ``draw_report_robots``).
    """

    ba: dict
    before: dict
    after: dict
    numbers: list[int]
    oriented: bool
    legs: bool
    targets: list[Target]
    explanation: str
    subject: str | None = None
    measured: np.ndarray | None = None
    view_targets: list[Target] = field(default_factory=list)
    rot_before: np.ndarray | None = None
    rot_after: np.ndarray | None = None
    measured_words: str = "the measured tool position"
    view: Any = None

    @property
    def n(self) -> int:
        """Rows of the data file."""
        return len(self.numbers)


@dataclass
class ReportPage:
    """What the report knows when a family writes a section of its own (``report_section``).

    ``family``, its robot ``rob`` and calibration ``cal`` (the family's own objects), the file
    ``cal_path`` and its JSON ``d``, the simulation ``truth`` (dict or None), the data read
    (``data``, the family's, or None) and their :class:`ReportErrors` (``errors``, or None).
    """

    family: Any
    rob: Any
    cal: Any
    cal_path: Path
    d: dict
    truth: dict | None = None
    data: Any = None
    errors: ReportErrors | None = None


@dataclass
class DrawnRobots:
    """What a family drew into a pose-by-pose view (``draw_report_robots``).

    ``drawn``: indices (into the poses asked for) whose robots were drawn; ``groups[k]``: the scene
    paths of pose ``drawn[k]`` (shown together); ``words``: how the view's text names the robots
    (e.g. "the calibrated robot (solid orange), the nominal one (grey ghost)"); ``label``: the
    on-screen label when no data are shown.
    """

    drawn: list[int]
    groups: list[list[str]]
    words: str
    label: str = ""
