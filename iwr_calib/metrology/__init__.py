"""Metrology: ISO 9283 pose and distance characteristics, their test plan and their prediction.

``iso9283`` (the figures from attained and commanded positions: numpy only), ``iso_prediction`` (the
same figures predicted before any measurement from the calibration's uncertainty and a repeatability:
numpy only), ``iso_plan`` (the five test positions of a cube in the workspace, for any robot's
``reach``) and ``iso_files`` (the measured, commanded and predicted files).  The jobs of
``iwr-calib iso9283`` are :mod:`iwr_calib.jobs.iso9283` (the analysis) and :mod:`iwr_calib.jobs.iso_plan`
(``--plan`` for every robot family, through ``RobotFamily.iso_positions``).  The laser tracker's noise model is :mod:`iwr_calib.measure.tracker`;
the stations' closed-form frames are :mod:`iwr_calib.calibrate.stations`.  Definitions and
conventions: ``docs/metrology.md``.
"""
