"""A serial robot's part of ``iwr-calib compensate``: desired poses in, joint readings out.

For the shared job (:mod:`iwr_calib.jobs.compensate`) and the report's compensation page
(:mod:`iwr_calib.deploy.compensation_report`).  Per desired pose (or position) of the tip or of a
target frame, the joint readings come from the inverse kinematics of the calibrated model
(:func:`iwr_calib.serial.ik.serial_ik`: damped least squares within the joint limits,
warm-started row to row, or started at the file's joint columns); the nominal robot (world frame
= M) without a calibration.  A pose the solver cannot reach within the limits is unreachable,
with the reason of :func:`iwr_calib.serial.ik.why_unreachable`; nothing is clipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from iwr_calib.errors import ConfigError
from iwr_calib.family.protocol import Commands, DesiredColumns, DesiredPoses, DesiredTarget
from iwr_calib.serial.prediction import model_of
from iwr_calib.serial.robot import SerialRobot


def reading_units(rob: SerialRobot) -> tuple[str, ...]:
    """"m" for prismatic joints, "rad" for revolute and continuous ones."""
    return tuple("m" if k == "prismatic" else "rad" for k in rob.kinds)


def _targets(cal) -> tuple[list[int], list[str]]:
    """Column numbers and kinds of the targets (the nominal robot: one frame target, the tip)."""
    if cal is None:
        return [1], ["frame"]
    return list(cal.target_numbers), list(cal.target_kinds)


def desired_pose_columns(rob: SerialRobot, cal) -> DesiredColumns:
    """The tip's pose or position, or target k's; the joints as optional starting readings."""
    numbers, kinds = _targets(cal)
    targets = tuple(DesiredTarget(index=k, name=f"target{k}", kind=kind, slot=j)
                    for j, (k, kind) in enumerate(zip(numbers, kinds)))
    return DesiredColumns(tool="tip", start=tuple(rob.joint_names), start_units=reading_units(rob),
                          start_what="joint", start_rule="give the starting readings of all moving joints or of none",
                          targets=targets, positions=True)


def solve_commands(rob: SerialRobot, cal, desired: DesiredPoses, *, wrench=None,
                   max_reasons: int | None = None) -> Commands:
    """Joint readings for ``desired`` by :func:`~iwr_calib.serial.ik.serial_ik` on the calibrated (or
    nominal) model; the file's joint columns, where given, are the starting readings of their row."""
    from iwr_calib.messages import warn
    from iwr_calib.serial.ik import serial_ik, why_unreachable

    if wrench is not None:
        raise ConfigError("compensate: loads (a wrench per row) are not modelled yet for serial robots")
    model = model_of(rob, cal)
    frame = rob.tool_frame if desired.slot is None else rob.target_frame_names()[desired.slot]
    if cal is not None and cal.position_only and not desired.position_only:
        warn(f"{desired.source}: the calibration measured positions only: the orientation of the {desired.label} is "
             "the model's, not calibrated")
    q0 = desired.start_of(rob.joint_names)
    start = q0 if np.isfinite(q0).any() else None
    if desired.position_only:
        cmd = serial_ik(rob, model, p_desired=desired.p, frame=frame, q0=start)
    else:
        cmd = serial_ik(rob, model, desired.T, frame=frame, q0=start)
    reasons: list = [None] * desired.n
    bad = np.flatnonzero(~cmd.converged).tolist()
    for i in bad[:len(bad) if max_reasons is None else max_reasons]:
        target = desired.p[i] if desired.position_only else desired.T[i]      # type: ignore[index]
        reasons[i] = why_unreachable(rob, model, target, cmd.q[i], frame=frame)
    return Commands(readings=cmd.q, reachable=np.asarray(cmd.converged, dtype=bool), reasons=reasons,
                    how=f"joint readings {','.join(rob.joint_names)}; SI: rad, m")


@dataclass
class RegisteredNominal:
    """The nominal robot in the shape of a calibration: ``theta`` zero, the measurement frame ``base``
    (``T_M_W``) registered; the targets of the calibration it stands beside."""

    robot: SerialRobot
    base: np.ndarray
    target_kinds: list
    target_numbers: list

    @cached_property
    def model(self):
        """The nominal ``pin.Model`` with world frame M."""
        return self.robot.perturbed_model(self.robot.zero(), self.base)

    @property
    def position_only(self) -> bool:
        return "frame" not in self.target_kinds


def registered_nominal(rob: SerialRobot, cal, readings: np.ndarray, positions: np.ndarray) -> RegisteredNominal:
    """The nominal robot, its base registered (Kabsch) to measured target positions ``(N, 3)`` (first
    target) or ``(N, K, 3)`` (NaN where unseen) at joint readings ``(N, n_joints)``."""
    from iwr_calib.serial.calibration import register_serial_base

    numbers, kinds = _targets(cal)
    base = register_serial_base(rob, np.asarray(readings, dtype=float), np.asarray(positions, dtype=float))
    return RegisteredNominal(robot=rob, base=base, target_kinds=kinds, target_numbers=numbers)
