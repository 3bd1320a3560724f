"""The planar two-link test family: a third robot family built only from the shared interface.

Registered by the tests (``family.registry.register("planar", "planar_family.family:FAMILY")``);
nothing in ``iwr_calib`` knows it.  ``--robot planar2`` names its one robot.  Files:

* measurement CSV: ``q1,q2`` (rad; degrees with ``--units mm-deg``) and the tip's measured
  position ``x,y,z`` in M (m), z being 0 for this robot (target 1, a point at the tip);
* ``predict``'s output: ``q1,q2,x,y,z,qx,qy,qz,qw`` (the tip pose in M) and the input's other columns;
* desired-pose file of ``compensate``: the tip's ``x,y,z`` (z = 0) and optionally ``q1,q2``, the
  start readings that choose the elbow branch (without them: elbow +, model angle 2 >= 0);
* ``export``: ``<name>.json`` with the calibrated link lengths, base and offsets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.errors import ConfigError, InputError
from iwr_calib.family.records import Commands, DesiredColumns, Prediction, Readings
from planar_family import calibration as C
from planar_family import kinematics as K


def _columns():
    from iwr_calib.measure.reading_columns import ReadingColumns, ReadingGroup, ReadingLimit

    return ReadingColumns(groups=(ReadingGroup("q", K.READINGS),), angles=frozenset(K.READINGS),
                          limits={n: ReadingLimit(lo, hi, 1e-6) for n, (lo, hi) in K.LIMITS.items()},
                          missing_hint="the planar arm's readings q1,q2 (rad)", example="q1,q2,x,y,z")


def _read(path: str, units: str, need_targets: bool):
    """The readings, the tip's measured position (N, 3) and rotation (N, 3, 3) (None without
    them; a measured rotation is about z, the yaw, for this robot) and the other columns of a CSV."""
    from iwr_calib.measure.csv_read import read_measurements
    from iwr_calib.measure.target_columns import is_target_column, read_targets, target_groups

    meas = read_measurements(path, units=units, columns=_columns())
    scale = 1e-3 if units == "mm-deg" else 1.0
    cols = {k: np.asarray(v, dtype=float) * (scale if k.startswith(("x", "y", "z")) else 1.0)
            for k, v in meas.extra.items() if is_target_column(k)}
    extra = {k: v for k, v in meas.extra.items() if k not in cols}
    if not cols:
        if need_targets:
            raise InputError(f"{path}: header: the tip's measured position x,y,z is missing")
        return meas, None, None, extra
    tc = read_targets(str(path), target_groups(str(path), cols), cols, np.asarray(meas.rows))
    if tuple(tc.numbers) != (1,):
        raise InputError(f"{path}: header: the planar arm measures its tip (x,y,z[,qx..qw]), no other targets")
    R = tc.rotation()[:, 0] if tc.kinds[0] == "frame" else None
    return meas, tc.position[:, 0], R, extra


def _no_loads(wrench, what: str) -> None:
    from iwr_calib.calibrate.loads import has_loads

    if has_loads(wrench):
        raise ConfigError(f"{what}: the planar arm has no stiffness model (loads fx..mz)")


class PlanarFamily:
    """The planar two-link arm (module docstring), for the shared jobs."""

    name = C.FAMILY_NAME
    default_model = "full"
    unevaluated = "non-finite readings"

    # ---- robots and files
    def claims(self, robot: str) -> bool:
        return str(robot).lower() == "planar2"

    def load_robot(self, robot, *, tip=None):
        if tip is not None:
            raise ConfigError("--tip: the planar arm has one tip")
        if robot is not None and not self.claims(robot):
            raise ConfigError(f"--robot {robot}: the planar family has the robot planar2")
        return K.PlanarRobot()

    def robot_for(self, robot, tip, cal):
        rob = self.load_robot(robot, tip=tip)
        return cal.robot if cal is not None else rob

    def robot_inputs(self, rob) -> list[Path]:
        return []

    def reading_names(self, rob) -> tuple[str, ...]:
        return K.READINGS

    def reading_units(self, rob) -> tuple[str, ...]:
        return ("rad", "rad")

    def reading_limits(self, rob):
        return rob.lower, rob.upper

    def read_data(self, rob, path, *, units="si", targets=None, need_measurements=True):
        from iwr_calib.files import file_sha256
        from iwr_calib.measure.dataset import Dataset
        from iwr_calib.measure.targets import TargetData, default_target

        if targets is not None:
            raise ConfigError("--targets: the planar arm measures its tip only")
        meas, p, R, extra = _read(path, units, need_measurements)
        n = len(meas.q)
        td = None
        if p is not None:
            kind = "point" if R is None else "frame"
            td = TargetData((default_target(1, kind),), p[:, None],
                            np.full((n, 1, 3, 3), np.nan) if R is None else R[:, None])
        return Dataset(q=np.asarray(meas.q), legs=np.zeros((n, 0)), rows=np.asarray(meas.rows), source=str(path),
                       sha256=file_sha256(path), extra=extra, targets=td, position=p, wrench=meas.wrench,
                       station=meas.station)

    def read_readings(self, rob, path, *, units="si"):
        meas, _, _, extra = _read(path, units, need_targets=False)
        return Readings(readings=np.asarray(meas.q), rows=np.asarray(meas.rows), extra=extra, source=str(path),
                        wrench=meas.wrench, station=meas.station)

    def load_calibration(self, path):
        return C.load(path)

    # ---- calibrate
    def check_model(self, model) -> None:
        if model not in (None,) + C.MODELS:
            raise ConfigError(f"--model {model}: the planar arm has the error models {', '.join(C.MODELS)}")

    def check_calibrate_options(self, opts, tip=None) -> None:
        self.check_model(opts.model)
        for what, value, ok in (("--method", opts.method, "lm"), ("--loss", opts.loss, "linear"),
                                ("--stiffness", opts.stiffness, "all")):
            if value != ok:
                raise ConfigError(f"{what} {value}: the planar arm takes {ok}")
        if opts.objective not in ("auto", "forward") or opts.prior is not None or tip is not None:
            raise ConfigError("--objective/--prior/--tip: the planar arm has the forward objective only")

    def calibration_outputs(self, path, opts) -> list[Path]:
        return []

    def calibrate(self, rob, data, opts):
        _no_loads(data.wrench, "calibrate")
        if data.station is not None:
            raise ConfigError("calibrate: the planar arm is measured from one station")
        return C.calibrate(rob, data, opts)

    def divergence(self, cal):
        if np.any(np.abs(cal.theta[2:4]) > np.pi) or np.any(np.abs(cal.theta[4:]) > 0.1):
            return "the fit diverged (an offset beyond pi or a length error beyond 0.1 m)"
        return None

    def fit_statistics(self, cal) -> dict:
        return cal.fit

    def has_leg_noise(self, cal) -> bool:
        return False

    def save_calibration(self, cal, path, *, force, inputs, provenance):
        return C.save(cal, path, force=force, inputs=inputs, provenance=provenance)

    def calibration_summary(self, rob, cal, data, filename):
        lines = [f"calibrated the planar arm {rob.name}: {len(cal.ident.identifiable)} of {K.N_PAR} "
                 f"parameters, {cal.fit['n_used']}/{cal.fit['n_poses']} poses"]
        for p, v, s in zip(K.PARAMETERS, cal.theta, cal.std):
            scale, unit = (1e3, "mm") if p.unit == "m" else (1e3, "mrad")
            lines.append(f"  {p.name}: {v * scale:.4f} +/- {s * scale:.4f} {unit}")
        return lines

    def describe(self, rob) -> dict:
        return {}

    def analyse(self, rob, data, *, model, objective, noise):
        """The shared analysis of the data's Jacobian at the registered nominal robot."""
        from iwr_calib.calibrate.identifiability import analyse

        if model not in (None, "full"):
            raise ConfigError(f"--model {model}: the planar arm's identifiability is of the error model full")
        if objective not in ("auto", "forward"):
            raise ConfigError(f"--objective {objective}: the planar arm has the forward objective only")
        theta = K.register_base(rob, data.q, data.targets.position[:, 0])
        J = C.problem(rob, data.q, data.targets, noise).jacobian(theta)
        return analyse(J, K.PARAMETERS), "forward", [], rob

    # ---- validate
    def validation_targets(self, cal, targets):
        return targets

    def before_after(self, rob, cal, data, data_path) -> dict:
        """Position statistics of the registered nominal (before) and the calibration (after), m."""
        p = data.targets.position[:, 0]

        def stats(theta):
            e = np.linalg.norm(K.tip_poses(rob, theta, data.q)[:, :3, 3] - p, axis=1)
            return {"legs_rms_m": None, "legs_max_m": None, "pos_rms_m": float(np.sqrt(np.mean(e ** 2))),
                    "pos_max_m": float(e.max()), "rot_rms_rad": None, "rot_max_rad": None}

        before = stats(K.register_base(rob, data.q, p))
        return {"before": before, "after": None if cal is None else stats(cal.theta), "unclosed_rows": []}

    # ---- predict
    def predict(self, rob, cal, readings, wrench=None) -> Prediction:
        _no_loads(wrench, "predict")
        theta = np.zeros(K.N_PAR) if cal is None else cal.theta
        T = K.tip_poses(rob, theta, readings)
        return Prediction(tool=T, targets=T[:, None], converged=np.all(np.isfinite(readings), axis=1),
                          target_names=("target1",), target_kinds=("point",))

    def prediction_columns(self, rob, cal, readings, pred):
        from iwr_calib.model import se3

        values = np.column_stack([readings, pred.tool[:, :3, 3], se3.matrix_to_quat(pred.tool[:, :3, :3])])
        values[~pred.converged, 2:] = np.nan
        return list(K.READINGS) + ["x", "y", "z", "qx", "qy", "qz", "qw"], values

    def prediction_covariances(self, rob, cal, readings, wrench=None) -> dict:
        from iwr_calib.calibrate.uncertainty import pose_covariances, read_covariance

        _no_loads(wrench, "predict")
        if not cal.covariance:
            raise ConfigError(f"{cal.path}: --uncertainty needs the calibration's parameter covariance")
        Cov = read_covariance(cal.covariance, [p.name for p in K.PARAMETERS])
        T, G = K.tip_jacobian(rob, cal.theta, readings)
        pos, _ = pose_covariances(T, G, Cov)
        return {"tool_position": pos, "tool_rotation": None, "target_position": pos[:, None], "target_rotation": None}

    def station_frames(self, cal):
        return None

    def calibration_record(self, cal) -> dict:
        return cal.document

    def held_at_nominal(self, cal) -> list[str]:
        return [K.PARAMETERS[i].name for i in cal.ident.dropped]

    # ---- export
    def export(self, rob, cal, out_dir, *, name=None, force=False, targets=None) -> list[Path]:
        """``<name>.json``: the calibrated (or nominal) link lengths, base and joint offsets (SI)."""
        import json

        from iwr_calib.files import atomic_write_text

        theta = np.zeros(K.N_PAR) if cal is None else cal.theta
        d = {"robot": rob.name, "a1_m": rob.a1 + theta[4], "a2_m": rob.a2 + theta[5], "base_xy_m": list(theta[:2]),
             "offsets_rad": list(theta[2:4])}
        path = Path(out_dir) / f"{name or rob.name}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        return [atomic_write_text(path, json.dumps(d, indent=1) + "\n", force=force)]

    # ---- simulate
    def simulation_model(self, rob, opts) -> str:
        self.check_model(opts.model)
        if opts.errors not in ("random", "none") or opts.targets or opts.reading_noise:
            raise ConfigError("simulate: the planar arm takes --errors random|none, its tip as the measured point, no "
                              "reading noise")
        return "full"

    def true_robot(self, rob, opts, rng):
        """Random errors: the base within +/-0.2 m, offsets +/-0.02 rad, lengths +/-2 mm (uniform)."""
        from iwr_calib.family.records import TrueRobot

        tol = np.array([0.2, 0.2, 0.02, 0.02, 2e-3, 2e-3])
        theta = np.zeros(K.N_PAR) if opts.errors == "none" else rng.uniform(-1, 1, K.N_PAR) * tol
        return TrueRobot(robot=rob, model="full", theta=theta, parameters=K.PARAMETERS)

    def sample_readings(self, rob, truth, n, rng):
        return K.sample_readings(rob, n, rng), None

    def true_poses(self, rob, truth, readings, *, tool=None, wrench=None, stiffness=None):
        _no_loads(wrench, "simulate")
        T = K.tip_poses(rob, truth.theta, readings)
        return Prediction(tool=T, targets=T[:, None], converged=np.ones(len(T), dtype=bool))

    def add_reading_noise(self, rob, readings, sigma, rng):
        raise ConfigError("--noise: the planar arm's readings are exact; give SIGMA[,SIGMA_ROT]")

    def true_stiffness(self, rob, rng):
        raise ConfigError("--loads: the planar arm has no stiffness model")

    def truth_block(self, rob, truth) -> dict:
        return {"robot": self.name, "robot_name": rob.name,
                "parameters": [dict(p.to_dict(), value=float(v)) for p, v in zip(K.PARAMETERS, truth.theta)]}

    # ---- compensate
    def held_readings(self, keep) -> tuple[str, ...]:
        if keep is not None:
            raise ConfigError("--keep: the planar arm's two joints both come from the inverse kinematics")
        return ()

    def desired_pose_columns(self, rob, cal) -> DesiredColumns:
        return DesiredColumns(tool="tip", start=K.READINGS, start_units=("rad", "rad"), start_what="joint",
                              start_rule="give q1,q2 (the elbow branch) or neither", positions=True)

    def solve_commands(self, rob, cal, desired, *, wrench=None, max_reasons=None) -> Commands:
        """Closed-form inverse kinematics of the tip position (z must be 0); the branch: the start
        readings' elbow sign, else elbow + (a full pose: the branch whose yaw it is)."""
        _no_loads(wrench, "compensate")
        theta = np.zeros(K.N_PAR) if cal is None else cal.theta
        start = desired.start_of(K.READINGS)
        elbow = np.where(np.isfinite(start[:, 1]) & (start[:, 1] + theta[3] < 0), -1.0, 1.0)
        q, reach = K.inverse(rob, theta, desired.p, elbow)
        if desired.T is not None:                   # the orientation picks the branch
            q2, reach2 = K.inverse(rob, theta, desired.p, -elbow)
            yaw = np.arctan2(desired.T[:, 1, 0], desired.T[:, 0, 0])

            def miss(qq):
                return np.abs(np.angle(np.exp(1j * (qq.sum(axis=1) + theta[2] + theta[3] - yaw))))
            other = miss(q2) < miss(q)
            q[other], reach[other] = q2[other], reach2[other]
        lo, hi = rob.lower, rob.upper
        reasons: list = [None] * desired.n
        ok = np.ones(desired.n, dtype=bool)
        for i in range(desired.n):
            why = None
            if abs(desired.p[i, 2]) > 1e-9:
                why = f"the planar arm moves in z = 0 (desired z = {desired.p[i, 2]:.6g} m)"
            elif not reach[i]:
                why = "outside the annulus the calibrated links reach"
            elif np.any((q[i] < lo) | (q[i] > hi)):
                why = f"joint readings {q[i].round(6).tolist()} outside their ranges"
            if why:
                ok[i] = False
                reasons[i] = why
        return Commands(readings=q, reachable=ok, reasons=reasons, how="closed-form inverse kinematics, rad")

    def registered_nominal(self, rob, cal, readings, positions):
        p = np.asarray(positions, dtype=float).reshape(len(readings), -1, 3)[:, 0]
        return C.PlanarCalibration(robot=rob, theta=K.register_base(rob, readings, p), std=np.full(K.N_PAR, np.nan))

    # ---- plan
    def check_plan_options(self, opts) -> None:
        if opts.model not in (None, "full"):
            raise ConfigError(f"--model {opts.model}: the planar arm plans for the error model full")
        if opts.max_condition is not None or opts.limits is not None or opts.leg_noise > 0 or opts.targets:
            raise ConfigError("plan: the planar arm has no --max-condition, limits, leg noise or --targets")
        if opts.objective not in ("auto", "forward") or opts.loaded:
            raise ConfigError("plan: the planar arm has the forward objective, without loads")

    def plan_region(self, rob):
        from iwr_calib.plan.region import RegionRules

        help_text = "q1=LO:HI, q2=VALUE or a bare q1/q2 (held at 0), rad"
        return RegionRules(ranges=dict(K.LIMITS), hold=lambda name: 0.0, help_text=help_text, units="rad",
                           unknown=lambda item, name: f"--exclude {item!r}: {name!r} is not q1 or q2; {help_text}")

    def _candidates(self, rob, q):
        from iwr_calib.plan.problem import Candidates

        return Candidates(readings=q, tool=K.tip_poses(rob, np.zeros(K.N_PAR), q))

    def plan_candidates(self, rob, n, rng, region, opts):
        return self._candidates(rob, K.sample_readings(rob, n, rng, region))

    def plan_fixed(self, rob, path, units="si"):
        meas, _, _, _ = _read(path, units, need_targets=False)
        return self._candidates(rob, np.asarray(meas.q))

    def plan_model(self, rob, opts):
        from planar_family.planning import PlanarPlanModel

        return PlanarPlanModel(rob, opts.noise)

    def draw_plan_robots(self, scene, rob, readings) -> None:
        from planar_family.planning import draw_robots

        draw_robots(scene, rob, readings)


FAMILY = PlanarFamily()
