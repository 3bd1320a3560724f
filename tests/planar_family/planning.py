"""The planar arm's part of ``iwr-calib plan``: its calibration problem at the nominal robot
(:class:`~iwr_calib.plan.problem.PlanModel`) and its drawing.

The blocks are the shared :class:`~iwr_calib.calibrate.target_objective.TargetProblem`'s Jacobian of
the tip's measured position (x, y, z per pose, weighted by the stated noise, as the calibration fits
it) at the nominal robot (base at M's origin); identifiability by the shared analysis.
"""

from __future__ import annotations

import numpy as np

from planar_family import kinematics as K


class PlanarPlanModel:
    """The planar arm's plan model (module docstring)."""

    name = "full"
    objective = "forward"
    position_only = True
    measured = "positions"
    robot_kind = "planar two-link arm"
    tool_word = "tip"
    parameters = K.PARAMETERS

    def __init__(self, rob: K.PlanarRobot, noise):
        self.rob, self.noise = rob, noise
        self.robot_label = f"the planar arm '{rob.name}'"
        self.prior_std = np.full(K.N_PAR, np.inf)

    def blocks(self, c) -> np.ndarray:
        from iwr_calib.measure.targets import TargetData, default_target
        from planar_family.calibration import problem

        if c.n == 0:
            return np.zeros((0, 3, K.N_PAR))
        p = K.tip_poses(self.rob, np.zeros(K.N_PAR), c.readings)[:, None, :3, 3]
        td = TargetData((default_target(1, "point"),), p, np.full((c.n, 1, 3, 3), np.nan))
        return problem(self.rob, c.readings, td, self.noise).jacobian(np.zeros(K.N_PAR)).reshape(c.n, 3, K.N_PAR)

    def position_blocks(self, c) -> np.ndarray:
        return self.blocks(c)

    def residual_covariance(self, c):
        return None

    def analyse(self, J, parameters, prior_std):
        from iwr_calib.calibrate.identifiability import analyse

        return analyse(J, tuple(parameters))

    def noise_record(self) -> dict:
        return {"position_m": self.noise.position}

    def record(self, poses) -> dict:
        return {"links_m": [self.rob.a1, self.rob.a2]}


def draw_robots(scene, rob: K.PlanarRobot, readings: np.ndarray) -> None:
    """The frame M and the tip frame of the nominal arm at each of ``readings (k, 2)``."""
    scene.add_triad("frames/M", np.eye(4), length=0.25)
    for i, T in enumerate(K.tip_poses(rob, np.zeros(K.N_PAR), readings)):
        scene.add_triad(f"robot/planned_{i + 1}", T, length=0.05)
    scene.add_legend(f"planar arm {rob.name}: tip frames at the planned poses")
