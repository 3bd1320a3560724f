"""Robot families: the interface every kind of robot implements (:mod:`iwr_calib.family.protocol`) and
the registry that resolves ``--robot`` or a calibration file to one (:mod:`iwr_calib.family.registry`).

Light on purpose: importing it loads neither Pinocchio nor any family's code.
"""
