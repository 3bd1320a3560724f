"""The ``iwr-calib export`` job, for every robot family: a calibrated (or the nominal) robot as files.

What each family writes: the IWR its config YAML, URDF (legs cut open), loops file and MJCF
(MuJoCo, loops closed by equality constraints); a serial robot its calibrated URDF (world = M,
the target frames added).  Every output is checked before any is written.  The job is the public
function :func:`iwr_calib.deploy.export.export_calibration` (its name since release 0.1).
"""

from __future__ import annotations

from iwr_calib.deploy.export import export_calibration

__all__ = ["export_calibration"]
