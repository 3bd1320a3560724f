"""Measurements: what an instrument saw, read from files or simulated, as a :class:`Dataset`.

``csvio`` (a CSV row -> :class:`~iwr_calib.measure.csvio.Measurements`) -> ``dataset`` (SI
arrays ready for the objectives), ``wires`` (3-2-1 wire lengths -> poses), ``simulate``
(synthetic robots and data).
"""
