"""``iwr-calib calibrate``: identify the parameters from measurements (writes CAL.json)."""

from __future__ import annotations

import sys

from iwr_calib.cli.common import add_common, count
from iwr_calib.measure.dataset import NOISE_HELP_TRACKER


def add(sub) -> None:
    s = sub.add_parser("calibrate", help="identify the parameters from measurements")
    add_common(s, tip=True)
    s.add_argument("data")
    s.add_argument("--targets", help="YAML of the measured targets (reflectors, probes) on the platform")
    s.add_argument("--out", required=True)
    s.add_argument("--model", default=None,
                   help="error model (default: the family's, full): full, dh54, dh36, poe60, dh54-linear (the thesis' "
                        "first-order DH model) (IWR); full or offsets (serial robots)")
    s.add_argument("--prior", default=None,
                   help="serial robots: Gaussian prior on the joint parameters (MAP): cv (default: scales of "
                        "translations, rotations and offsets chosen by 5-fold cross-validation, no prior unless "
                        "it helps), none, or one scale of the default std (1 mm, 1 mrad)")
    s.add_argument("--method", choices=("lm", "de", "de+lm", "mcmc"), default="lm")
    s.add_argument("--reference-station", metavar="S", default=None,
                   help="files with a station column: the station whose frame is M (default: the first row's)")
    s.add_argument("--stiffness", choices=("all", "carriage", "legs", "none"), default="all",
                   help="data under load (columns fx,fy,fz,mx,my,mz): which joint stiffnesses are identified with the "
                        "geometry (the others held at nominal; serial robots: all or none)")
    s.add_argument("--objective", choices=("auto", "inverse", "forward"), default="auto")
    s.add_argument("--noise", default="laser-tracker", help="stated measurement uncertainty: " + NOISE_HELP_TRACKER)
    s.add_argument("--loss", choices=("linear", "soft_l1", "huber", "cauchy"), default="linear")
    s.add_argument("--keep-outliers", action="store_true", help="do not reject outlying poses (only flag them)")
    s.add_argument("--de-preset", choices=("default", "thesis"), default="default")
    s.add_argument("--generations", type=count(1, "generation count"), help="maximum DE generations")
    s.add_argument("--workers", type=count(1, "worker count"), default=1,
                   help="processes for DE population evaluation")
    s.add_argument("--samples", type=count(1, "sample count"), default=200000, help="MCMC samples (all chains)")
    s.add_argument("--chains", type=count(1, "chain count"), default=4)
    s.add_argument("--seed", type=count(0, "seed"), default=0)
    s.add_argument("--quiet", dest="no_progress", action="store_true", help="no progress bars")
    s.set_defaults(func=run)


def run(args) -> int:
    from iwr_calib.cli.common import out_path, require
    from iwr_calib.family.registry import resolve
    from iwr_calib.jobs.calibrate import calibrate_file
    from iwr_calib.measure.dataset import parse_noise
    from iwr_calib.messages import progress_bar

    if args.method == "mcmc":
        require("bayes", "--method mcmc")
    family = resolve(args.robot)
    noise = parse_noise(args.noise, allow_none=False, tracker=True)
    assert noise is not None   # allow_none=False
    command = " ".join(["iwr-calib"] + list(getattr(args, "argv", sys.argv[1:])))
    with progress_bar("differential evolution", enabled=not (args.no_progress or args.quiet)) as de_bar, \
            progress_bar("mcmc", enabled=not (args.no_progress or args.quiet)) as mcmc_bar:
        run_ = calibrate_file(args.data, out_path(args.out), robot=args.robot, units=args.units, model=args.model,
                              method=args.method, objective=args.objective, noise=noise, loss=args.loss,
                              keep_outliers=args.keep_outliers, de_preset=args.de_preset,
                              generations=args.generations, workers=args.workers, samples=args.samples,
                              chains=args.chains, seed=args.seed, force=args.force, progress=de_bar,
                              mcmc_progress=mcmc_bar, provenance={"command": command},
                              targets=args.targets, tip=args.tip, prior=args.prior, family=family,
                              stiffness=args.stiffness, reference_station=args.reference_station)
    print("\n".join(run_.lines()))
    return 0
