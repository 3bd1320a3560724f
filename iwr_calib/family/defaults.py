"""Methods of the family interface that are the same for every family whose loaded calibration keeps its
CAL.json as ``cal.data`` and its identifiability as ``cal.identifiability`` (the IWR's and serial
robots'); a family whose objects differ writes its own (the planar test family does)."""

from __future__ import annotations

from typing import Any

__all__ = ["CalibrationRecord"]


class CalibrationRecord:
    """:meth:`~iwr_calib.family.protocol.RobotFamily.calibration_record` and ``held_at_nominal`` from a
    calibration's ``data`` (CAL.json) and ``identifiability`` (its dropped parameters)."""

    def calibration_record(self, cal: Any) -> dict:
        return cal.data

    def held_at_nominal(self, cal: Any) -> list[str]:
        ident = cal.identifiability
        return [ident.parameters[i].name for i in ident.dropped]
