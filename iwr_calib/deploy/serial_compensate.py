"""``iwr-calib compensate`` for serial robots: desired poses in, joint commands out.

Called from :func:`iwr_calib.deploy.compensate.compensate_file` when ``--robot`` (or the
calibration) names a serial robot.  Per row of POSES.csv (:mod:`iwr_calib.deploy.serial_poses`)
the joint readings come from the inverse kinematics of the calibrated model
(:func:`iwr_calib.deploy.serial_ik.serial_ik`: damped least squares within the joint limits,
warm-started row to row); the nominal robot (world frame = M) without a calibration.  A row is
written only when the forward kinematics of its readings (what ``predict`` computes) gives the
desired pose back to :data:`TOL` (m and rad); the others are reported, one warning per row,
and left out (exit 3 at the command line).  Nothing is clipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.deploy.serial_ik import SerialCommands, serial_ik, why_unreachable

#: Largest distance (m, rad) between the desired pose and the forward kinematics of a written command.
TOL = 1e-9
#: Extra output column: the 1-based row of POSES.csv a command row belongs to.
ROW_COLUMN = "poses_row"


@dataclass
class SerialCompensationRun:
    """What :func:`compensate_file` did: the commands (all rows), which were written, the output."""

    commands: SerialCommands
    written: np.ndarray
    reasons: list
    rows: np.ndarray
    path: Path
    target: str
    joint_names: tuple[str, ...]
    position_only: bool

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def n_unreachable(self) -> int:
        return int(np.count_nonzero(~self.written))

    def line(self) -> str:
        """The command line's summary."""
        what = "position" if self.position_only else "pose"
        return (f"compensated {self.n - self.n_unreachable} of {self.n} {self.target} {what}s (joint readings "
                f"{','.join(self.joint_names)}; SI: rad, m) -> {self.path}")


def compensate_file(poses_path: str, out: str, *, calibration: str | None = None, robot: str | None = None,
                    tip: str | None = None, units: str = "si", force: bool = False) -> SerialCompensationRun:
    """Write COMMANDS.csv: joint readings that put the serial robot at the desired poses of POSES.csv.

    Robot: the calibration's (an explicit ``robot``/``tip`` must match it), else ``robot``/``tip``
    with its nominal model.  Output columns (a contract): one per moving joint, named as in the
    URDF (readings, SI: rad or m, calibrated offsets removed), then the file's other columns and
    ``poses_row`` (its 1-based row).
    """
    from iwr_calib.files import check_output_path
    from iwr_calib.measure.csv_table import write_table
    from iwr_calib.messages import MAX_ROW_WARNINGS, warn, warn_rows
    from iwr_calib.jobs.common import load_calibration
    from iwr_calib.serial.family import FAMILY
    from iwr_calib.deploy.serial_poses import read_serial_poses

    cal = load_calibration(FAMILY, calibration)
    rob = FAMILY.robot_for(robot, tip, cal)
    inputs = [p for p in (poses_path, calibration) if p]            # never written over, even with --force
    if rob.source and not rob.source.startswith("example-robot-data:"):
        inputs.append(rob.source)
    check_output_path(out, inputs=inputs, force=force)
    model = cal.model if cal is not None else rob.perturbed_model(rob.zero())
    kinds = cal.target_kinds if cal is not None else ["frame"]
    numbers = cal.target_numbers if cal is not None else [1]
    poses = read_serial_poses(poses_path, rob, units=units, numbers=numbers, kinds=kinds)
    frame = rob.tool_frame if poses.target == 0 else rob.target_frame_names()[numbers.index(poses.target)]
    if cal is not None and cal.position_only and not poses.position_only:
        warn(f"{poses_path}: the calibration measured positions only: the orientation of the {poses.name} is the "
             "model's, not calibrated")
    if poses.position_only:
        cmd = serial_ik(rob, model, p_desired=poses.p, frame=frame, q0=poses.q0)
    else:
        cmd = serial_ik(rob, model, poses.T, frame=frame, q0=poses.q0)
    rot_ok = True if poses.position_only else cmd.rotation_error <= TOL
    ok = cmd.converged & (cmd.position_error <= TOL) & rot_ok
    reasons: list = [None] * poses.n
    bad = np.nonzero(~ok)[0].tolist()
    for i in bad[:MAX_ROW_WARNINGS]:
        target = poses.p[i] if poses.position_only else poses.T[i]   # type: ignore[index]
        reasons[i] = why_unreachable(rob, model, target, cmd.q[i], frame=frame) if not cmd.converged[i] else \
            f"the forward kinematics of the commands is {cmd.position_error[i]:.3g} m away"
        warn_rows(poses_path, [int(poses.rows[i])], f"cannot be reached: {reasons[i]}; no command written")
    if len(bad) > MAX_ROW_WARNINGS:
        warn(f"{poses_path}: ... and {len(bad) - MAX_ROW_WARNINGS} more unreachable rows ({len(bad)} in all)")
    extra = {k: v[ok] for k, v in poses.extra.items()}
    if ROW_COLUMN not in extra:
        extra[ROW_COLUMN] = poses.rows[ok]
    path = write_table(out, list(rob.joint_names), cmd.q[ok], extra, force=force, inputs=inputs)
    return SerialCompensationRun(commands=cmd, written=ok, reasons=reasons, rows=poses.rows, path=Path(path),
                                 target=poses.name, joint_names=tuple(rob.joint_names),
                                 position_only=poses.position_only)
