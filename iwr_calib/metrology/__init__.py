"""Metrology: ISO 9283 pose and distance characteristics, their test plan and their prediction.

``iso9283`` (the figures from attained and commanded positions: numpy only), ``iso_plan`` (the five
test positions of a cube in the workspace and the readings that reach them), ``iso_files`` (the
measured and commanded CSV files), ``iso_job`` (the ``iwr-calib iso9283`` jobs).  The laser
tracker's noise model is :mod:`iwr_calib.measure.tracker`; the stations' closed-form frames are
:mod:`iwr_calib.calibrate.stations`.  Definitions and conventions: ``docs/metrology.md``.
"""
