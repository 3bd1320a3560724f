"""The IWR family: the 10-DOF hybrid robot (carriage q1..q4 + hexapod legs l1..l6) for the shared jobs.

Its robots are the geometry configs of ``robots/config`` (``iwr``, ``thesis_dh``) or a config YAML
(:func:`iwr_calib.model.robot.load_robot`); its model room is :mod:`iwr_calib.model` (exact
closed-loop kinematics), its error models and objectives are in :mod:`iwr_calib.calibrate`.  This
object is what the jobs (:mod:`iwr_calib.jobs`) call; it imports nothing heavy until a method
runs, so resolving ``--robot`` stays cheap.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.errors import ConfigError
from iwr_calib.family.defaults import CalibrationRecord

#: The reading columns of every IWR file, in order.
READINGS = ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")


class IWRFamily(CalibrationRecord):
    """The IWR hybrid robot family (see the module docstring)."""

    name = "iwr"

    # ------------------------------------------------------------------ robots
    def claims(self, robot: str) -> bool:
        low = str(robot).lower()
        if low.endswith((".yaml", ".yml")):
            return True
        from iwr_calib.model.config import builtin_configs

        return low in builtin_configs()

    def load_robot(self, robot: str | None, *, tip: str | None = None):
        if tip is not None:
            raise ConfigError("--tip: only for serial robots (--robot <example-robot-data name> or <file.urdf>)")
        from iwr_calib.model.robot import load_robot

        return load_robot(robot or "iwr")

    def robot_for(self, robot: str | None, tip: str | None, cal):
        """The robot of ``--robot`` (default: the calibration's own config, else ``iwr``); an explicit
        ``robot`` must be the config ``cal`` was made for."""
        if tip is not None:
            raise ConfigError("--tip: only for serial robots (--robot <example-robot-data name> or <file.urdf>)")
        from iwr_calib.model.robot import load_robot_from_dict

        if robot is None and cal is not None:
            return load_robot_from_dict(cal.robot_config, source=f"{cal.path}: robot_config")
        r = self.load_robot(robot)
        if cal is not None and cal.robot_config.get("name") != r.name:
            raise ConfigError(f"{cal.path}: the calibration was made for robot config "
                              f"{cal.robot_config.get('name')!r}, not {r.name!r} (--robot {robot}); "
                              "leave out --robot to use the calibration's own")
        return r

    def robot_inputs(self, rob) -> list[Path]:
        path = getattr(rob, "config_path", None)
        return [Path(path)] if path is not None else []

    def reading_names(self, rob) -> tuple[str, ...]:
        return READINGS

    # ------------------------------------------------------------------ data
    def read_data(self, rob, path: str, *, units: str = "si", targets=None, need_measurements: bool = True):
        """A measurement CSV (:func:`iwr_calib.measure.load.load_dataset`); ``targets``: a target YAML
        path or declared targets."""
        from iwr_calib.measure.load import load_dataset

        if isinstance(targets, (str, Path)):
            from iwr_calib.measure.targets import load_targets

            targets = load_targets(targets)
        return load_dataset(path, rob, units, need_pose=need_measurements, targets=targets)

    # ------------------------------------------------------------------ error models
    default_model = "full"

    def check_model(self, model: str | None) -> None:
        from iwr_calib.iwr.calibration import MODELS

        if model == "offsets":
            raise ConfigError("--model offsets: only for serial robots (--robot <example-robot-data name> or "
                              "<file.urdf>)")
        if model is not None and model not in MODELS:
            raise ConfigError(f"--model {model}: the IWR has the error models {', '.join(MODELS)}")

    def analyse(self, rob, data, *, model, objective, noise):
        from iwr_calib.iwr.validation import analyse

        return analyse(rob, data, model=model, objective=objective, noise=noise)

    def describe(self, rob) -> dict:
        """What identifies the robot in a summary besides its name."""
        return {}

    # ------------------------------------------------------------------ calibrate
    def check_calibrate_options(self, opts, tip: str | None = None) -> None:
        from iwr_calib.iwr.calibration import check_options

        check_options(opts, tip)

    def calibration_outputs(self, path: Path, opts) -> list[Path]:
        """Files ``calibrate`` writes besides CAL.json (MCMC: the chain)."""
        if opts.method != "mcmc":
            return []
        from iwr_calib.iwr.calibration import chain_path

        opts.chain_path = chain_path(path)
        return [opts.chain_path]

    def calibrate(self, rob, data, opts):
        from iwr_calib.iwr.calibration import calibrate_robot

        return calibrate_robot(rob, data, opts)

    def divergence(self, cal) -> str | None:
        from iwr_calib.iwr.calibration import divergence

        return divergence(cal)

    def fit_statistics(self, cal) -> dict:
        return cal.fit

    def has_leg_noise(self, cal) -> bool:
        return True

    def save_calibration(self, cal, path, *, force: bool, inputs, provenance: dict) -> Path:
        from iwr_calib.calibrate.calfile import save_calibration

        return save_calibration(cal, path, force=force, inputs=inputs, extra_provenance=provenance)

    def calibration_summary(self, rob, cal, data, filename: str) -> list[str]:
        from iwr_calib.iwr.calibration import summary_lines

        return summary_lines(rob, cal)

    # ------------------------------------------------------------------ validate
    def validation_targets(self, cal, targets):
        from iwr_calib.iwr.validation import validation_targets

        return validation_targets(cal, targets)

    def before_after(self, rob, cal, data, data_path) -> dict:
        from iwr_calib.iwr.validation import before_after

        return before_after(rob, cal, data, data_path)

    # ------------------------------------------------------------------ predict
    #: Why a row's pose could not be computed (warnings name the rows).
    unevaluated = "loops could not be closed (outside the workspace or at a singularity?)"

    def read_readings(self, rob, path: str, *, units: str = "si"):
        from iwr_calib.iwr.prediction import read_readings

        return read_readings(rob, path, units)

    def predict(self, rob, cal, readings, wrench=None):
        from iwr_calib.iwr.prediction import predict

        return predict(rob, cal, readings, wrench)

    def joint_yield(self, rob, cal, readings, wrench):
        from iwr_calib.iwr.prediction import joint_yield

        return joint_yield(rob, cal, readings, wrench)

    def reading_limits(self, rob):
        from iwr_calib.iwr.prediction import reading_limits

        return reading_limits(rob)

    def prediction_covariances(self, rob, cal, readings, wrench=None) -> dict:
        from iwr_calib.iwr.prediction import prediction_covariances

        return prediction_covariances(rob, cal, readings, wrench)

    def station_frames(self, cal) -> dict | None:
        return None if cal is None else cal.station_frames

    def prediction_columns(self, rob, cal, readings, pred):
        from iwr_calib.iwr.prediction import prediction_columns

        return prediction_columns(rob, cal, readings, pred)

    def joint_columns(self, rob, cal, rd, ok):
        from iwr_calib.iwr.prediction import joint_columns

        return joint_columns(rob, cal, rd, ok)

    # ------------------------------------------------------------------ export
    def export(self, rob, cal, out_dir, *, name=None, force: bool = False, targets=None) -> list[Path]:
        """Config YAML, URDF, loops file and MJCF of the calibrated (``cal``) or nominal robot."""
        from iwr_calib.deploy.export import export_calibrated, export_nominal

        if cal is None:
            return export_nominal(rob, out_dir, name=name, force=force, targets=targets or ())
        return export_calibrated(cal, out_dir, name=name, force=force, targets=targets)

    def load_calibration(self, path):
        from iwr_calib.calibrate.calfile import load_calibration

        return load_calibration(path)

    # ---- simulate
    def simulation_model(self, rob, opts) -> str:
        from iwr_calib.iwr.simulation import simulation_model

        return simulation_model(rob, opts)

    def true_robot(self, rob, opts, rng):
        from iwr_calib.iwr.simulation import true_robot

        return true_robot(rob, opts, rng)

    def sample_readings(self, rob, truth, n: int, rng):
        from iwr_calib.iwr.simulation import sample_readings

        return sample_readings(rob, truth, n, rng)

    def true_stiffness(self, rob, rng):
        from iwr_calib.iwr.simulation import true_stiffness

        return true_stiffness(rob, rng)

    def stiffness_truth(self, rob, s) -> dict:
        from iwr_calib.iwr.simulation import stiffness_truth

        return stiffness_truth(rob, s)

    def true_poses(self, rob, truth, readings, *, tool=None, wrench=None, stiffness=None):
        from iwr_calib.iwr.simulation import true_poses

        return true_poses(rob, truth, readings, tool=tool, wrench=wrench, stiffness=stiffness)

    def add_reading_noise(self, rob, readings, sigma: float, rng):
        """Gaussian noise ``sigma`` (m) on the leg readings ``l1..l6``."""
        from iwr_calib.iwr.simulation import add_leg_noise

        return add_leg_noise(readings, sigma, rng)

    def truth_block(self, rob, truth) -> dict:
        from iwr_calib.iwr.simulation import truth_block

        return truth_block(rob, truth)
    # ---- compensate
    def held_readings(self, keep) -> tuple[str, ...]:
        """``--keep q1,q3``: the carriage joints held at the desired-pose file's values."""
        from iwr_calib.iwr.compensation import parse_keep

        return parse_keep(keep)

    def reading_units(self, rob) -> tuple[str, ...]:
        from iwr_calib.iwr.compensation import READING_UNITS

        return READING_UNITS

    def desired_pose_columns(self, rob, cal):
        """The tool pose x..qw (or a frame target's), carriage q1..q4 given, held or chosen."""
        from iwr_calib.iwr.compensation import desired_pose_columns

        return desired_pose_columns(rob, cal)

    def setpoints_under_load(self, rob, cal, desired, cmd, wrench):
        from iwr_calib.iwr.compensation import setpoints_under_load

        return setpoints_under_load(rob, cal, desired, cmd, wrench)

    def solve_commands(self, rob, cal, desired, *, wrench=None, max_reasons=None):
        """Carriage given, held or chosen (legs near mid-stroke, away from singularities), the legs
        by the exact inverse kinematics (:func:`iwr_calib.iwr.compensation.compensate`)."""
        from iwr_calib.iwr.compensation import solve_commands

        return solve_commands(rob, cal, desired, wrench=wrench, max_reasons=max_reasons)

    def registered_nominal(self, rob, cal, readings, positions):
        from iwr_calib.iwr.compensation import registered_nominal

        return registered_nominal(rob, cal, readings, positions)
    # ---- plan
    def check_plan_options(self, opts) -> None:
        """Refuse plan options the IWR does not have (the model: :meth:`check_model`)."""
        from iwr_calib.iwr.planning import check_options

        self.check_model(opts.model)
        check_options(opts)

    def plan_region(self, rob):
        """``--exclude``: a carriage reading q1..q4 held (bare: at home) or any reading limited (m, rad)."""
        from iwr_calib.iwr.planning import region_rules

        return region_rules(rob)

    def plan_candidates(self, rob, n: int, rng, region, opts):
        """Configurations sampled in the workspace (``region``, ``opts.limits``), loops closing from home,
        the hexapod's condition number at most ``opts.max_condition`` (default 20)."""
        from iwr_calib.iwr.planning import plan_candidates

        return plan_candidates(rob, n, rng, region, opts)

    def plan_fixed(self, rob, path: str, units: str = "si"):
        """The configurations of a measurement CSV (``--fixed``) with their nominal tool poses."""
        from iwr_calib.iwr.planning import fixed_poses

        return fixed_poses(rob, path, units)

    def plan_model(self, rob, opts):
        """The error model's identification problem at the nominal robot (inverse or forward objective)."""
        from iwr_calib.iwr.planning import plan_model

        return plan_model(rob, opts)

    def draw_plan_robots(self, scene, rob, readings) -> None:
        """The frames M, S and the robot's meshes at each of ``readings (k, 10)``."""
        from iwr_calib.iwr.planning import draw_robots

        draw_robots(scene, rob, readings)

    def plan_compliance(self, rob, stiffness: str):
        """q1..q4 (lambda_1..4) and the legs' hose term (B_h,1..6); ``--stiffness all|carriage|legs|none``."""
        from iwr_calib.iwr.planning import plan_compliance

        return plan_compliance(rob, stiffness)

    # ---- iso9283
    def iso_positions(self, rob, cal, side=None):
        """P1 with the carriage at mid-range and the platform at mid-height, untilted; the carriage chosen
        per position and the legs by the exact inverse kinematics (:mod:`iwr_calib.iwr.iso`)."""
        from iwr_calib.iwr.iso import iso_positions

        return iso_positions(rob, cal, side)

    def prediction_joint_covariance(self, rob, cal, readings):
        from iwr_calib.iwr.prediction import prediction_joint_covariance

        return prediction_joint_covariance(rob, cal, readings)

    # ---- report (iwr_calib.present.report: the one page of every family; the IWR's parts in iwr/report.py)
    report_sections = ("summary", "validation", "pose-errors", "compensation", "parameters", "stiffness",
                       "uncertainty", "identifiability", "outliers", "convergence", "posterior", "view", "provenance")

    def report_workspace(self, rob, cal, n: int, seed: int):
        from iwr_calib.model.workspace import sample_configurations

        cfg = sample_configurations(cal.geometry, rob.ranges, n, seed)
        return np.hstack([cfg.q, cfg.legs])

    def report_data(self, rob, cal, path, units: str = "si"):
        from iwr_calib.iwr.report import report_data

        return report_data(rob, cal, path, units)

    def report_errors(self, rob, cal, data):
        from iwr_calib.iwr.report import report_errors

        return report_errors(rob, cal, data)

    def report_section(self, sid: str, page):
        from iwr_calib.iwr.report import report_section

        return report_section(sid, page)

    def draw_report_robots(self, scene, rob, cal, view, idx, numbers):
        from iwr_calib.iwr.report import draw_report_robots

        return draw_report_robots(scene, rob, cal, view, idx, numbers)

    # ---- show
    def show_readings(self, robot, readings, out, *, force: bool = False, tip: str | None = None):
        if tip is not None:
            raise ConfigError("--tip: only for serial robots (--robot <example-robot-data name> or <file.urdf>)")
        from iwr_calib.iwr.show import show_readings

        return show_readings(robot, readings, str(out), force=force)


FAMILY = IWRFamily()
