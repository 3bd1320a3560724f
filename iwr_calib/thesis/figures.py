"""Thesis figures with data, reproduced as PNGs by ``iwr-calib thesis`` (not in ``--quick``; Figure 11's
numbers are computed in both).

* :func:`figure11` -- Figure 11 as the thesis made it (Ch. 4.1, step 6): the DH hybrid model
  (``dh54`` on robot ``thesis_dh``, Table 3's preset errors), 100 random noise-free poses, and five
  data sets of 15 consecutive poses ("data set 1: pose number 1 to number 15; data set 2: pose
  number 16 to number 30, etc."); per set the fitness against generations.  The thesis finds that
  all sets reach about the same small fitness (1e-22).  DE here is the whitened DE of
  :class:`iwr_calib.calibrate.de.DEOptions` (a short run), and the LM optimum of each set is given
  too.  Fitness: the thesis' SS in mm^2.  (Publication 1's Fig. 7 is the same experiment.)
* :func:`figure18` -- Figure 18: 2-D marginals of the posterior of the refined 36-parameter model
  with laser-tracker noise (Table 5: ``dh36`` on robot ``thesis_dh``, 100 poses), for the thesis'
  four parameters da4, dtheta4, db1x, db6z; adaptive Metropolis of
  :func:`iwr_calib.bayes.pipeline.run_mcmc` with the thesis' chain length (200,000 samples, 8 chains),
  started at the LM optimum with the linearised covariance as proposal.  R-hat, ESS and time are
  returned with the figure (the chains converge at that length: R-hat < 1.01, ESS > 400).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figure11", "figure18", "write_figures"]


def figure11(robot=None, seed: int = 0, generations: int = 120, population: int = 60) -> dict:
    """Five sets of 15 consecutive poses: per set the DE fitness history (mm^2), the LM optimum and the poses."""
    from iwr_calib.calibrate.de import DEOptions
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.measure.dataset import LASER_TRACKER
    from iwr_calib.iwr.simulation import simulate
    from iwr_calib.model.robot import load_robot

    robot = robot or load_robot("thesis_dh")
    ex = simulate(robot, model="dh54", errors="thesis", n_identification=100, n_validation=1, noise=None, seed=seed)
    data = ex.identification
    out = []
    for k in range(5):
        rows = np.arange(15 * k, 15 * k + 15)
        sub = data.subset(rows)
        hist: list = []
        opts = DEOptions(population=population, maxiter=generations, seed=seed + k)
        calibrate(robot, sub, model="dh54", method="de", de=opts, register=False, reject_outliers=False,
                  progress=lambda g, n, f, h=hist: h.append(f))
        lm = calibrate(robot, sub, model="dh54", method="lm", register=False, reject_outliers=False)
        leg2 = LASER_TRACKER.leg ** 2     # weighted cost -> SS in m^2 (calibrate's default noise)
        out.append({"subset": k + 1, "poses": (rows + 1).tolist(), "q2_range_m": [float(sub.q[:, 1].min()),
                                                                                   float(sub.q[:, 1].max())],
                    "de_ss_mm2": [float(f * leg2 * 1e6) for f in hist],
                    "lm_ss_mm2": float(lm.fit["chi2"] * leg2 * 1e6)})
    return {"subsets": out, "generations": generations, "population": population, "seed": seed, "model": "dh54"}


def _plot11(fig11: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from iwr_calib.present.mcmc_plots import save_figure

    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    for s in fig11["subsets"]:
        line, = ax.semilogy(np.arange(1, len(s["de_ss_mm2"]) + 1), s["de_ss_mm2"],
                            label=f"set {s['subset']}: poses {s['poses'][0]}-{s['poses'][-1]}")
        ax.axhline(max(s["lm_ss_mm2"], 1e-30), color=line.get_color(), ls=":", lw=0.8)
    ax.set_xlabel("generation")
    ax.set_ylabel("SS (mm$^2$)")
    ax.set_title("Figure 11: dh54, DE on five sets of 15 consecutive poses (dotted: LM)", fontsize=9)
    ax.legend(fontsize=8)
    save_figure(fig, path, 120)
    plt.close(fig)


#: The parameters of thesis Figure 18 (da4, dtheta4, db1x, db6z).
FIGURE18_PARAMETERS = ("link4.dh.a", "link4.dh.theta", "B1.point.x", "B6.point.z")


def figure18(seed: int = 0, n_samples: int = 200_000, n_chains: int = 8, n_poses: int = 100):
    """Posterior of ``dh36`` on ``n_poses`` poses with laser-tracker noise (Table 5's setting): returns
    ``(posterior, truth, summary)``; ``summary`` has ``max_rhat``, ``min_ess`` (over all 36), ``seconds``."""
    from iwr_calib.bayes.pipeline import run_mcmc
    from iwr_calib.bayes.posterior import Posterior
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.calibrate.objectives import LASER_TRACKER
    from iwr_calib.iwr.simulation import simulate
    from iwr_calib.model.robot import load_robot

    robot = load_robot("thesis_dh")
    ex = simulate(robot, model="dh36", errors="thesis", n_identification=n_poses, n_validation=1,
                  noise=LASER_TRACKER, seed=seed)
    cal = calibrate(robot, ex.identification, model="dh36", method="lm", register=False, reject_outliers=False)
    cal = run_mcmc(robot, ex.identification, cal, n_samples=n_samples, n_chains=n_chains, seed=seed)
    post, info = cal.posterior_samples, cal.posterior
    assert isinstance(post, Posterior) and info is not None   # run_mcmc sets both
    d = info["diagnostics"]
    summary = {"max_rhat": d["max_rhat"], "min_ess": d["min_ess"], "converged": d["converged"],
               "seconds": info["seconds"], "n_samples": n_samples, "n_chains": n_chains,
               "n_poses": n_poses, "parameters": list(FIGURE18_PARAMETERS)}
    truth = np.zeros(post.n_params)
    names = [p.name for p in cal.parameters]
    for k, name in enumerate(post.names):
        truth[k] = ex.theta_true[names.index(name)]
    return post, truth, summary


def write_figures(out_dir, f11: dict, budget_figure=None, seed: int = 0, force: bool = False) -> tuple[list[Path], dict]:
    """Write ``figure11.png`` (from :func:`figure11`'s data ``f11``), ``figure18.png`` (computed here, the slow
    part) and, given, ``publication4_budget.png`` (Publication 4's Figs. 5-6) into ``out_dir``; returns the
    paths and Figure 18's convergence summary."""
    from iwr_calib.files import check_output_path
    from iwr_calib.present.mcmc_plots import plot_corner
    from iwr_calib.thesis.demo import limit_blas_threads

    out = Path(out_dir)
    paths = [out / "figure11.png", out / "figure18.png"] + ([out / "publication4_budget.png"] if budget_figure else [])
    for p in paths:
        check_output_path(p, force=force)
    out.mkdir(parents=True, exist_ok=True)
    _plot11(f11, paths[0])
    with limit_blas_threads(1):
        post, truth, f18 = figure18(seed=seed)
    import matplotlib.pyplot as plt

    scale = [1e3 if not n.endswith(("alpha", "theta")) else 180 / np.pi for n in FIGURE18_PARAMETERS]
    sel = [post.index(n) for n in FIGURE18_PARAMETERS]
    full_scale = np.ones(post.n_params)
    full_scale[sel] = scale
    fig = plot_corner(post, list(FIGURE18_PARAMETERS), truth=truth, scale=full_scale, path=paths[1])
    plt.close(fig)
    if budget_figure is not None:
        budget_figure.savefig(paths[2], dpi=120)
        plt.close(budget_figure)
    return paths, f18
