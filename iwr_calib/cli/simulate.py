"""``iwr-calib simulate``: identification and validation data of a simulated robot (any family)."""

from __future__ import annotations

from iwr_calib.cli.common import add_common, count
from iwr_calib.measure.csv_read import MAX_ROWS
from iwr_calib.measure.dataset import NOISE_HELP


def add(sub) -> None:
    s = sub.add_parser("simulate", help="simulate identification and validation data")
    add_common(s, units=False, tip=True)
    s.add_argument("--out", required=True,
                   help="output directory (identification.csv, validation.csv, truth.json), or a FILE.csv with the "
                        "--poses poses (the truth then goes to --truth)")
    s.add_argument("--poses", type=count(1, "pose count", MAX_ROWS), default=50)
    s.add_argument("--validation-poses", type=count(1, "pose count", MAX_ROWS), default=None,
                   help="poses of validation.csv (default 25)")
    s.add_argument("--noise", default="laser-tracker", help=NOISE_HELP)
    s.add_argument("--errors", choices=("thesis", "random", "none"), default="random",
                   help="true errors: the thesis' preset errors (the IWR's models dh54, dh36, poe60), random within "
                        "the tolerances, or none")
    s.add_argument("--model", choices=("full", "dh54", "dh36", "poe60", "offsets"),
                   help="error model of the true robot (the IWR: full, dh54, dh36, poe60; serial robots: full or "
                        "offsets)")
    s.add_argument("--position-only", action="store_true",
                   help="measure the tool (tip) position only (x,y,z; serial robots x1,y1,z1; default: the full pose)")
    s.add_argument("--truth", help="with --out FILE.csv: where to write the truth JSON")
    s.add_argument("--targets", help="a target YAML (docs/targets.md); its markers are measured (columns "
                                     "xk,yk,zk[,qxk..qwk]) instead of the tool (tip) frame")
    s.add_argument("--missing", type=float, default=None,
                   help="with --targets: fraction of the target readings left empty (not seen), 0 to 0.9 (default 0)")
    s.add_argument("--loads", metavar="F_MAX,M_MAX",
                   help="a random wrench per row on the tool (tip) frame, force up to F_MAX N and moment up to M_MAX "
                        "N m (columns fx..mz), with secret joint stiffnesses (in truth.json)")
    s.add_argument("--seed", type=count(0, "seed"), default=0)
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path
    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.simulate import simulate_files

    sim = simulate_files(out_path(args.out), robot=args.robot, tip=args.tip, model=args.model, errors=args.errors,
                         n_identification=args.poses, n_validation=args.validation_poses, noise=args.noise,
                         truth=args.truth, targets=args.targets, missing=args.missing,
                         position_only=args.position_only, seed=args.seed, force=args.force,
                         family=resolve(args.robot), loads=args.loads)
    print("\n".join(sim.lines()))
    return 0
