"""Planning a measurement campaign: which configurations to measure (issue 17).

* :mod:`iwr_calib.plan.design`: greedy + exchange over per-pose Jacobian blocks (D, A, E, O1);
* :mod:`iwr_calib.plan.problem`: candidates, identification blocks, predicted accuracy;
* :mod:`iwr_calib.plan.campaign`: :func:`plan_poses` (the library call);
* :mod:`iwr_calib.plan.job`: :func:`plan_file` (the ``iwr-calib plan`` job and its files).
"""
