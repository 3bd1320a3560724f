"""A planar two-link arm as a third robot family, for the tests only (issue 24).

It proves that a new family is one folder and one registry line: ``kinematics`` (the robot, its
parameters, closed-form forward and inverse kinematics), ``calibration`` (its pose model for the
shared engine, CAL.json and its schema), ``planning`` (its plan model) and ``family`` (the
:class:`~iwr_calib.family.protocol.RobotFamily` object ``FAMILY``), registered by the tests with
``iwr_calib.family.registry.register("planar", "planar_family.family:FAMILY")``.
"""
