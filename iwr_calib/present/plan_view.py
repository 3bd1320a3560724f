"""The 3-D view of a measurement plan: planned against random tool (tip) poses (meshcat, offline HTML).

The robot is drawn the way its family draws it (:meth:`~iwr_calib.plan.campaign.PlanResult.draw_robots`:
the IWR's meshes; a serial robot's skeleton of spheres at the base and joint origins and cylinders
to the tip, since a URDF's meshes need not be at hand); the poses are the plan's nominal tool (tip)
poses, all in the measurement frame M.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.present import palette


def plan_scene(result, *, random_count: int | None = None, seed: int = 0, robots: int = 1):
    """A :class:`~iwr_calib.present.scene.RobotScene` of a :class:`~iwr_calib.plan.campaign.PlanResult`.

    The robot (solid) at the first ``robots`` planned configurations, the planned tool poses
    (target-coloured spheres with their frames; kept poses of ``--fixed`` too) and, for
    comparison, ``random_count`` (default: as many as planned) tool positions drawn at random
    from the same candidates (grey spheres), all in the measurement frame M.
    """
    from iwr_calib.present.scene import RobotScene

    c = result.configurations
    n = c.n
    cand = result.problem.candidates
    k = n if random_count is None else int(random_count)
    idx = np.random.default_rng(seed).choice(cand.n, min(k, cand.n), replace=False)
    tool = result.tool_word
    scene = RobotScene(f"iwr-calib: {result.robot.name}, {n} planned vs {len(idx)} random poses")
    result.draw_robots(scene, min(robots, n))
    scene.add_measured(c.tool, labels=[f"planned {i + 1}" for i in range(n)], name="planned", triad=0.06,
                       radius=0.02, legend=False)
    kept = f" ({result.n_fixed} kept)" if result.n_fixed else ""
    scene.add_legend(f"planned: {n} {tool} poses to measure{kept}", palette.TARGET)
    scene.add_measured(cand.tool[idx][:, :3, 3], labels=[f"random {i + 1}" for i in range(len(idx))], name="random",
                       radius=0.02, color=palette.GHOST, legend=False)
    scene.add_legend(f"random: {len(idx)} random {tool} positions from the same candidates (for comparison)",
                     palette.GHOST)
    return scene


def write_plan_html(result, path: str | Path, *, overwrite: bool = True, **options) -> Path:
    """Write :func:`plan_scene` as an offline HTML page; returns the path."""
    return plan_scene(result, **options).save_html(path, overwrite=overwrite)
