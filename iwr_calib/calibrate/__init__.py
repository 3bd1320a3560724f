"""Calibration: error models, residuals, identifiability and the identification pipeline.

A :class:`~iwr_calib.measure.dataset.Dataset` becomes residuals in ``objectives`` (for an
``errormodels`` parameter vector); ``registration`` places the measurement frame,
``identifiability`` finds the identifiable directions, ``identify`` fits them (LM, DE) and
rejects outliers, ``validate`` computes before/after statistics, ``calfile`` stores CAL.json.
"""
