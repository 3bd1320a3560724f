"""Metrology: ISO 9283 pose and distance characteristics, their test plan and their prediction.

``iso9283`` (the figures from attained and commanded positions: numpy only), ``iso_prediction`` (the
same figures predicted before any measurement from the calibration's uncertainty and a repeatability:
numpy only), ``iso_plan`` (the five test positions of a cube in the workspace, for any robot's
``reach``), ``iso_files`` (the measured, commanded and predicted files), ``iso_job`` (the analysis
job of ``iwr-calib iso9283``) and ``iso_plan_job`` (``iso9283 --plan`` for every robot family, through
``RobotFamily.iso_positions``).  The laser tracker's noise model is :mod:`iwr_calib.measure.tracker`;
the stations' closed-form frames are :mod:`iwr_calib.calibrate.stations`.  Definitions and
conventions: ``docs/metrology.md``.
"""
