"""The IWR family (the hybrid robot: carriage q1..q4 + hexapod l1..l6): its strategy object
(:mod:`iwr_calib.iwr.family`) and the IWR-specific steps it delegates to (calibration, validation,
prediction, simulation, compensation, planning).

Light on purpose: importing it loads nothing; the registry imports :mod:`iwr_calib.iwr.family` by name.
"""
