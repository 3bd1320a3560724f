"""``iwr-calib simulate``: identification and validation data of a simulated robot."""

from __future__ import annotations

from iwr_calib.cli.common import add_common, count
from iwr_calib.measure.csv_read import MAX_ROWS
from iwr_calib.measure.dataset import NOISE_HELP


def add(sub) -> None:
    s = sub.add_parser("simulate", help="simulate identification and validation data")
    add_common(s, units=False, tip=True)
    s.add_argument("--out", required=True,
                   help="output directory (identification.csv, validation.csv, truth.json); serial robots: also "
                        "a FILE.csv with the --poses poses")
    s.add_argument("--poses", type=count(1, "pose count", MAX_ROWS), default=50)
    s.add_argument("--validation-poses", type=count(1, "pose count", MAX_ROWS), default=None,
                   help="poses of validation.csv (default 25)")
    s.add_argument("--noise", default="laser-tracker", help=NOISE_HELP)
    s.add_argument("--errors", choices=("thesis", "random", "none"), default="random")
    s.add_argument("--model", choices=("full", "dh54", "dh36", "poe60", "offsets"),
                   help="error model of the true robot (serial robots: full or offsets)")
    s.add_argument("--position-only", action="store_true",
                   help="serial robots: measure the tip position only (x1,y1,z1; default: the full pose)")
    s.add_argument("--truth", help="serial robots with --out FILE.csv: where to write the truth JSON")
    s.add_argument("--targets", help="serial robots: a target YAML (docs/targets.md); its markers are measured "
                                     "(columns xk,yk,zk[,qxk..qwk]) instead of the tip frame")
    s.add_argument("--missing", type=float, default=None,
                   help="serial robots with --targets: fraction of the target readings left empty (not seen), "
                        "0 to 0.9 (default 0)")
    s.add_argument("--seed", type=count(0, "seed"), default=0)
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.measure.dataset import parse_noise
    from iwr_calib.serial.family import refuse_serial_options, robot_family

    noise = parse_noise(args.noise)
    # SIGMA,SIGMA_ROT,SIGMA_LEG: the third number also perturbs the simulated leg readings
    leg_noise = noise.leg if (noise is not None and args.noise and args.noise.count(",") == 2) else 0.0
    if robot_family(args.robot) == "serial":
        from iwr_calib.serial.simulate_files import simulate_serial_files

        sim = simulate_serial_files(out_path(args.out), robot=args.robot, tip=args.tip, model=args.model,
                                    errors=args.errors, n_identification=args.poses,
                                    n_validation=args.validation_poses, noise=noise, noise_text=args.noise,
                                    leg_noise=leg_noise, position_only=args.position_only, truth=args.truth,
                                    seed=args.seed, force=args.force, targets=args.targets,
                                    missing=0.0 if args.missing is None else args.missing)
        print("\n".join(sim.lines()))
        return 0
    from iwr_calib.measure.simulate import simulate_to_directory

    refuse_serial_options(tip=args.tip, truth=args.truth, position_only=args.position_only or None,
                          model=args.model, targets=args.targets, missing=args.missing)
    n_validation = 25 if args.validation_poses is None else args.validation_poses
    rob, ex, files = simulate_to_directory(out_path(args.out), robot=args.robot, model=args.model, errors=args.errors,
                                      n_identification=args.poses, n_validation=n_validation,
                                      noise=noise, leg_noise=leg_noise, seed=args.seed, force=args.force)
    print(f"simulated {args.poses} identification + {n_validation} validation poses of "
          f"'{rob.name}' (model {ex.model.name}, errors {args.errors}, noise {args.noise or 'laser-tracker'}, "
          f"seed {args.seed})")
    for f in files:
        print(f"  wrote {f}")
    return 0
