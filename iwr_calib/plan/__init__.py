"""Planning a measurement campaign: which configurations to measure (issue 17), for every robot family.

* :mod:`iwr_calib.plan.design`: greedy + exchange over per-pose Jacobian blocks (D, A, E, O1);
* :mod:`iwr_calib.plan.engine`: the family-independent part: :class:`~iwr_calib.plan.engine.DesignProblem`
  (blocks, covariance, predicted accuracy) and :func:`~iwr_calib.plan.engine.run_campaign`
  (plan, random sets, accuracy-vs-N curve);
* the IWR: :mod:`iwr_calib.plan.problem` (candidates, blocks) and :mod:`iwr_calib.plan.campaign`
  (:func:`plan_poses`); serial robots: :mod:`iwr_calib.plan.serial_problem` and
  :mod:`iwr_calib.plan.serial_campaign` (:func:`plan_serial_poses`);
* :mod:`iwr_calib.plan.job` (:func:`plan_file`, the ``iwr-calib plan`` job and its files) and
  :mod:`iwr_calib.plan.serial_job` (its serial branch).
"""
