"""Planning a measurement campaign: which configurations to measure (issue 17), for every robot family.

* :mod:`iwr_calib.plan.design`: greedy + exchange over per-pose Jacobian blocks (D, A, E, O1);
* :mod:`iwr_calib.plan.engine`: :class:`~iwr_calib.plan.engine.DesignProblem` (blocks, covariance,
  predicted accuracy) and :func:`~iwr_calib.plan.engine.run_campaign` (plan, random sets,
  accuracy-vs-N curve);
* :mod:`iwr_calib.plan.problem`: the planning problem of any robot from its family's candidates
  and calibration problem (:func:`~iwr_calib.plan.problem.build_problem`);
* :mod:`iwr_calib.plan.campaign`: :func:`~iwr_calib.plan.campaign.plan_poses` and its result;
* :mod:`iwr_calib.plan.region`: ``--exclude`` with the family's rules;
* :mod:`iwr_calib.plan.loads`: ``--loads``: (configuration, load) candidates and the compliance columns.

What each family does differently is in its folder (``iwr_calib/iwr/planning.py``,
``iwr_calib/serial/planning.py``); the ``iwr-calib plan`` job is :mod:`iwr_calib.jobs.plan`.
"""
