"""Bayesian identification: MCMC samplers, posterior summaries and correlation analysis.

``mcmc`` (samplers and diagnostics on any residual function), ``pipeline`` (:func:`run_mcmc`
on a calibration), ``correlation`` (dependencies between parameters from a posterior).
"""


def __getattr__(name: str):
    # release 0.1's ``iwr_calib.bayes`` module was today's pipeline: ``bayes.run_mcmc`` still works
    if name in ("run_mcmc", "posterior_problem"):
        from iwr_calib.bayes import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'iwr_calib.bayes' has no attribute {name!r}")
