"""The 3-D view of a measurement plan: planned against random tool poses (meshcat, offline HTML).

IWR plans draw the robot's meshes; serial plans (:class:`~iwr_calib.plan.serial_campaign.SerialPlanResult`)
draw the chain as the skeleton of their report's view (:mod:`iwr_calib.present.serial_view`:
spheres at the base and joint origins, cylinders to the tip), since a URDF's meshes need not be
at hand.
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

    if getattr(result, "family", "hybrid") == "serial":
        return serial_plan_scene(result, random_count=random_count, seed=seed, robots=robots)
    c = result.configurations
    n = c.n
    cand = result.problem.candidates
    k = n if random_count is None else int(random_count)
    idx = np.random.default_rng(seed).choice(cand.n, min(k, cand.n), replace=False)
    scene = RobotScene(f"iwr-calib: {n} planned vs {len(idx)} random poses")
    scene.add_frames(result.robot.geometry)
    for i in range(min(robots, n)):
        scene.add_robot(result.robot, c.readings()[i], name="robot", label=f"planned {i + 1}")
    scene.add_measured(c.T_M_T, labels=[f"planned {i + 1}" for i in range(n)], name="planned", triad=0.06,
                       radius=0.02, legend=False)
    kept = f" ({result.n_fixed} kept)" if result.n_fixed else ""
    scene.add_legend(f"planned: {n} tool poses to measure{kept}", palette.TARGET)
    scene.add_measured(cand.T_M_T[idx][:, :3, 3], labels=[f"random {i + 1}" for i in range(len(idx))], name="random",
                       radius=0.02, color=palette.GHOST, legend=False)
    scene.add_legend(f"random: {len(idx)} random tool positions from the same candidates (for comparison)",
                     palette.GHOST)
    return scene


def serial_plan_scene(result, *, random_count: int | None = None, seed: int = 0, robots: int = 1):
    """:func:`plan_scene` of a serial plan: the nominal robot's skeleton (orange, ``/meshcat/robot/planned_1``)
    at the first ``robots`` planned configurations, the planned tip poses (magenta spheres with
    their frames) and as many random tip positions from the same candidates (grey), in M (the
    nominal base at M)."""
    from iwr_calib.present.drawing import safe_name
    from iwr_calib.present.scene import RobotScene
    from iwr_calib.present.serial_view import _draw_skeleton, skeleton_points

    rob = result.robot
    n = result.n
    cand = result.problem.candidates
    k = n if random_count is None else int(random_count)
    idx = np.random.default_rng(seed).choice(len(cand), min(k, len(cand)), replace=False)
    scene = RobotScene(f"iwr-calib: {rob.name}, {n} planned vs {len(idx)} random poses")
    scene.add_triad("frames/M", np.eye(4), length=0.25)
    scene.add_legend("frame M (measurement; the nominal robot's base): axes x/y/z red/green/blue, 0.25 m; the tip "
                     "frames: smaller triads", palette.AXIS_COLORS[0])
    k_rob = min(robots, n)
    pts, tips = skeleton_points(rob, rob.perturbed_model(rob.zero()), result.q[:k_rob], np.eye(4))
    for i in range(k_rob):
        _draw_skeleton(scene, f"robot/{safe_name(f'planned {i + 1}')}", pts[i], tips[i], palette.ROBOT, 1.0)
    scene.add_legend(f"robot {rob.name} at planned pose 1 (skeleton: base, joint origins, tip "
                     f"{rob.tool_frame})", palette.ROBOT)
    scene.add_measured(result.tip_poses(), labels=[f"planned {i + 1}" for i in range(n)], name="planned", triad=0.06,
                       radius=0.02, legend=False)
    kept = f" ({result.n_fixed} kept)" if result.n_fixed else ""
    scene.add_legend(f"planned: {n} tip poses to measure{kept}", palette.TARGET)
    scene.add_measured(result.tip_poses(cand[idx])[:, :3, 3], labels=[f"random {i + 1}" for i in range(len(idx))],
                       name="random", radius=0.02, color=palette.GHOST, legend=False)
    scene.add_legend(f"random: {len(idx)} random tip positions from the same candidates (for comparison)",
                     palette.GHOST)
    return scene


def write_plan_html(result, path: str | Path, *, overwrite: bool = True, **options) -> Path:
    """Write :func:`plan_scene` as an offline HTML page; returns the path."""
    return plan_scene(result, **options).save_html(path, overwrite=overwrite)
