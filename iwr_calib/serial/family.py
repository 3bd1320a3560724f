"""The serial family for the shared jobs: :data:`FAMILY`, a :class:`SerialFamily` (the RobotFamily of
:mod:`iwr_calib.family.protocol`) that delegates to the modules of :mod:`iwr_calib.serial`.

The top of the serial package: it imports the others, none of them imports it.  Light on purpose
(no Pinocchio import at module level): the registry asks :meth:`SerialFamily.claims` before anything
is loaded.
"""

from __future__ import annotations

from pathlib import Path

from iwr_calib.errors import ConfigError
from iwr_calib.family.defaults import CalibrationRecord
from iwr_calib.serial.sources import ERD_PREFIX


def _erd_has(name: str) -> bool:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - optional dependency
        return False
    return name in ROBOTS


class SerialFamily(CalibrationRecord):
    """Plain serial chains of a URDF (example-robot-data names or URDF paths) for the shared jobs.

    Its robots are :class:`~iwr_calib.serial.robot.SerialRobot` s (tip frame, targets, moving
    joints); their readings are one column per moving joint, named as in the URDF.
    """

    name = "serial"

    # ------------------------------------------------------------------ robots
    def claims(self, robot: str) -> bool:
        text = str(robot)
        low = text.lower()
        if low.endswith((".urdf", ".xml")) or text.startswith(ERD_PREFIX):
            return True
        return "/" not in text and not low.endswith((".yaml", ".yml")) and _erd_has(text)

    def load_robot(self, robot: str | None, *, tip: str | None = None):
        if robot is None:
            raise ConfigError("--robot: give an example-robot-data name or a URDF path")
        from iwr_calib.serial.load import load_serial

        return load_serial(robot, tip)

    def robot_for(self, robot: str | None, tip: str | None, cal):
        """The calibration's robot (an explicit ``robot``/``tip`` must match it), else ``robot``/``tip``'s."""
        if cal is not None:
            src = cal.data["urdf"]["source"]
            if robot is not None and robot not in (src, cal.robot.name) and \
                    str(Path(robot).resolve()) != src and f"{ERD_PREFIX}{robot}" != src:
                raise ConfigError(f"{cal.path}: the calibration was made for robot {src!r}, not {robot!r} "
                                  "(--robot); leave out --robot to use the calibration's own")
            if tip is not None and tip != cal.robot.tool_frame:
                raise ConfigError(f"{cal.path}: the calibration's tip frame is {cal.robot.tool_frame!r}, not "
                                  f"{tip!r} (--tip)")
            return cal.robot
        return self.load_robot(robot, tip=tip)

    def robot_inputs(self, rob) -> list[Path]:
        return [Path(rob.source)] if rob.source and not rob.source.startswith(ERD_PREFIX) else []

    def reading_names(self, rob) -> tuple[str, ...]:
        return tuple(rob.joint_names)

    # ------------------------------------------------------------------ data
    def read_data(self, rob, path: str, *, units: str = "si", targets=None, need_measurements: bool = True):
        from iwr_calib.serial.workflow import read_data

        return read_data(rob, path, units=units, targets=targets, need_measurements=need_measurements)

    # ------------------------------------------------------------------ error models
    default_model = "full"

    def check_model(self, model: str | None) -> None:
        from iwr_calib.serial.workflow import MODELS

        if model is not None and model not in MODELS:
            raise ConfigError(f"--model {model}: serial robots have the error models {', '.join(MODELS)}")

    def analyse(self, rob, data, *, model, objective, noise):
        if objective not in ("auto", "forward"):
            raise ConfigError(f"--objective {objective}: serial robots have the forward objective only")
        from iwr_calib.serial.validation import analyse

        return analyse(rob, data, model=model, objective=objective, noise=noise)

    def describe(self, rob) -> dict:
        """What identifies the robot in a summary besides its name."""
        return {"tip": rob.tool_frame}

    # ------------------------------------------------------------------ calibrate
    def check_calibrate_options(self, opts, tip: str | None = None) -> None:
        from iwr_calib.serial.workflow import check_options

        check_options(opts, tip)

    def calibration_outputs(self, path: Path, opts) -> list[Path]:
        return []

    def calibrate(self, rob, data, opts):
        from iwr_calib.serial.workflow import calibrate_robot

        return calibrate_robot(rob, data, opts)

    def divergence(self, cal) -> str | None:
        from iwr_calib.serial.workflow import divergence

        return divergence(cal)

    def fit_statistics(self, cal) -> dict:
        return cal.fit

    def has_leg_noise(self, cal) -> bool:
        return False

    def save_calibration(self, cal, path, *, force: bool, inputs, provenance: dict) -> Path:
        from iwr_calib.serial.workflow import save_calibration

        return save_calibration(cal, path, force=force, inputs=inputs, provenance=provenance)

    def calibration_summary(self, rob, cal, data, filename: str) -> list[str]:
        from iwr_calib.serial.workflow import summary_lines

        return summary_lines(cal)

    # ------------------------------------------------------------------ validate
    def validation_targets(self, cal, targets):
        return None            # the file's own target columns (the calibration's, when given)

    def before_after(self, rob, cal, data, data_path) -> dict:
        from iwr_calib.serial.validation import before_after

        return before_after(rob, cal, data, data_path)

    # ------------------------------------------------------------------ predict
    #: Why a row's pose could not be computed (warnings name the rows).
    unevaluated = "the chain could not be evaluated (non-finite readings?)"

    def read_readings(self, rob, path: str, *, units: str = "si"):
        from iwr_calib.serial.prediction import read_readings

        return read_readings(rob, path, units)

    def predict(self, rob, cal, readings, wrench=None):
        from iwr_calib.serial.prediction import predict

        return predict(rob, cal, readings, wrench)

    def joint_yield(self, rob, cal, readings, wrench):
        from iwr_calib.serial.prediction import joint_yield

        return joint_yield(rob, cal, readings, wrench)

    def reading_limits(self, rob):
        from iwr_calib.serial.prediction import reading_limits

        return reading_limits(rob)

    def prediction_covariances(self, rob, cal, readings, wrench=None) -> dict:
        from iwr_calib.serial.prediction import prediction_covariances

        return prediction_covariances(rob, cal, readings, wrench)

    def station_frames(self, cal) -> dict | None:
        return None if cal is None else cal.station_frames

    def prediction_columns(self, rob, cal, readings, pred):
        from iwr_calib.serial.prediction import prediction_columns

        return prediction_columns(rob, cal, readings, pred)

    # ------------------------------------------------------------------ export
    def export(self, rob, cal, out_dir, *, name=None, force: bool = False, targets=None) -> list[Path]:
        """The calibrated (or nominal) URDF: world = M, the target frames added."""
        from iwr_calib.serial.export import NominalCalibration, export_serial

        if targets is not None:
            raise ConfigError("export: a serial calibration carries its own targets")
        return export_serial(cal if cal is not None else NominalCalibration(rob), out_dir, name=name, force=force)

    def load_calibration(self, path):
        from iwr_calib.serial.calfile import load_serial_calibration

        return load_serial_calibration(path)

    # ---- simulate
    def simulation_model(self, rob, opts) -> str:
        from iwr_calib.serial.simulate import simulation_model

        return simulation_model(rob, opts)

    def true_robot(self, rob, opts, rng):
        from iwr_calib.serial.simulate import true_robot

        return true_robot(rob, opts, rng)

    def sample_readings(self, rob, truth, n: int, rng):
        from iwr_calib.serial.simulate import sample_readings

        return sample_readings(rob, truth, n, rng)

    def true_stiffness(self, rob, rng):
        from iwr_calib.serial.simulate import true_stiffness

        return true_stiffness(rob, rng)

    def stiffness_truth(self, rob, s) -> dict:
        from iwr_calib.serial.simulate import stiffness_truth

        return stiffness_truth(rob, s)

    def true_poses(self, rob, truth, readings, *, tool=None, wrench=None, stiffness=None):
        from iwr_calib.serial.simulate import true_poses

        return true_poses(rob, truth, readings, tool=tool, wrench=wrench, stiffness=stiffness)

    def add_reading_noise(self, rob, readings, sigma: float, rng):
        """Serial robots have no sensor readings to perturb (refused by :meth:`simulation_model`)."""
        raise ConfigError("--noise: serial robots have no legs; give SIGMA or SIGMA,SIGMA_ROT (m, rad)")

    def truth_block(self, rob, truth) -> dict:
        from iwr_calib.serial.simulate import truth_block

        return truth_block(rob, truth)
    # ---- compensate
    def held_readings(self, keep) -> tuple[str, ...]:
        """Refused: every joint of a serial robot comes from the inverse kinematics."""
        if keep is not None:
            raise ConfigError("--keep: only for the IWR's carriage joints q1..q4; a serial robot's joints all come "
                              "from the inverse kinematics")
        return ()

    def reading_units(self, rob) -> tuple[str, ...]:
        from iwr_calib.serial.compensation import reading_units

        return reading_units(rob)

    def desired_pose_columns(self, rob, cal):
        """The tip's pose or position (or target k's), the joints as optional starting readings."""
        from iwr_calib.serial.compensation import desired_pose_columns

        return desired_pose_columns(rob, cal)

    def solve_commands(self, rob, cal, desired, *, wrench=None, max_reasons=None):
        """Damped least squares within the joint limits (:func:`iwr_calib.serial.ik.serial_ik`)."""
        from iwr_calib.serial.compensation import solve_commands

        return solve_commands(rob, cal, desired, wrench=wrench, max_reasons=max_reasons)

    def registered_nominal(self, rob, cal, readings, positions):
        from iwr_calib.serial.compensation import registered_nominal

        return registered_nominal(rob, cal, readings, positions)
    # ---- plan
    def check_plan_options(self, opts) -> None:
        """Refuse plan options serial robots do not have (the IWR's ``--max-condition``, leg noise...)."""
        from iwr_calib.serial.planning import check_options

        self.check_model(opts.model)
        check_options(opts)

    def plan_region(self, rob):
        """``--exclude``: a moving joint held (bare: at 0) or limited (rad, m)."""
        from iwr_calib.serial.planning import region_rules

        return region_rules(rob)

    def plan_candidates(self, rob, n: int, rng, region, opts):
        """Joint readings uniform in the joint ranges (continuous joints: one turn) limited by ``region``."""
        from iwr_calib.serial.planning import plan_candidates

        return plan_candidates(rob, n, rng, region, opts)

    def plan_fixed(self, rob, path: str, units: str = "si"):
        """The joint readings of a serial CSV (``--fixed``; target columns not needed)."""
        from iwr_calib.serial.planning import fixed_poses

        return fixed_poses(rob, path, units)

    def plan_model(self, rob, opts):
        """The forward objective of the measured targets (the tip frame by default) at the nominal robot."""
        from iwr_calib.serial.planning import plan_model

        return plan_model(rob, opts)

    def draw_plan_robots(self, scene, rob, readings) -> None:
        """The frame M and the nominal robot's skeleton at each of ``readings (k, n_joints)``."""
        from iwr_calib.serial.planning import draw_robots

        draw_robots(scene, rob, readings)

    def plan_compliance(self, rob, stiffness: str):
        """One compliance per moving joint; ``--stiffness all|none``."""
        from iwr_calib.serial.planning import plan_compliance

        return plan_compliance(rob, stiffness)

    # ---- iso9283
    def iso_positions(self, rob, cal, side=None):
        """The largest cube around the best-conditioned of a seeded sample of configurations, its tip
        orientation kept; joints by the inverse kinematics from that configuration (:mod:`iwr_calib.serial.iso`)."""
        from iwr_calib.serial.iso import iso_positions

        return iso_positions(rob, cal, side)

    def prediction_joint_covariance(self, rob, cal, readings):
        from iwr_calib.serial.prediction import prediction_joint_covariance

        return prediction_joint_covariance(rob, cal, readings)

    # ---- report (iwr_calib.present.report: the one page of every family; the serial parts in serial/report.py)
    report_sections = ("summary", "validation", "pose-errors", "compensation", "parameters", "stiffness",
                       "uncertainty", "prior", "identifiability", "outliers", "view", "provenance")

    def report_workspace(self, rob, cal, n: int, seed: int):
        import numpy as np

        return rob.random_configurations(n, np.random.default_rng(seed))

    def report_data(self, rob, cal, path, units: str = "si"):
        from iwr_calib.serial.report import report_data

        return report_data(rob, cal, path, units)

    def report_errors(self, rob, cal, data):
        from iwr_calib.serial.report import report_errors

        return report_errors(rob, cal, data)

    def report_section(self, sid: str, page):
        from iwr_calib.serial.report import report_section

        return report_section(sid, page)

    def draw_report_robots(self, scene, rob, cal, view, idx, numbers):
        from iwr_calib.serial.view import draw_report_robots

        return draw_report_robots(scene, rob, cal, view, idx, numbers)

    # ---- show
    def show_readings(self, robot, readings, out, *, force: bool = False, tip: str | None = None):
        from iwr_calib.serial.show import show_serial_readings

        rob = self.load_robot(robot, tip=tip)
        return show_serial_readings(rob, readings, out, force=force, inputs=self.robot_inputs(rob))


FAMILY = SerialFamily()
