"""The report page of a measurement plan (``iwr-calib plan ... --report``): one self-contained HTML file.

Sections (``id`` of each ``<section>``, :data:`PLAN_SECTIONS`): ``summary`` (robot, model,
measurements, criterion, poses, identifiable parameters), ``accuracy`` (predicted held-out error
of the plan and of random sets of the same size, and the accuracy-vs-N curve: a matplotlib
figure embedded as a base64 PNG, and its table), ``view`` (the meshcat scene of
:func:`iwr_calib.present.plan_view.plan_scene`, planned vs random poses, embedded in an
``<iframe srcdoc>`` so that the page is one file that opens offline), ``poses`` (the plan's
readings, SI as in the plan CSV), ``identifiability`` (what the poses cannot identify) and
``settings``.  For plans of every robot family (:class:`~iwr_calib.plan.campaign.PlanResult`: its
reading names, the robot in words).  Accuracies in micrometres.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from iwr_calib.version import __version__
from iwr_calib.present import report_html as H

__all__ = ["plan_report_html", "write_plan_report", "PLAN_SECTIONS"]

PLAN_SECTIONS = ("summary", "accuracy", "view", "poses", "identifiability", "settings")


def _um(x) -> str:
    return H.num(x, ".3g", 1e6)


def _summary(d: dict, result) -> str:
    what = "positions" if d["position_only"] else "full poses"
    if d["settings"].get("targets"):
        what = "declared targets: " + ", ".join(f"{t['name']} ({t['kind']})" for t in d["settings"]["targets"])
    rows = [("robot", f"{d['robot']} ({result.robot_kind})"),
            ("error model", d["model"]), ("objective", d["objective"]), ("measured", what),
            ("noise", f"{d['noise']}" if not isinstance(d["noise"], dict) else
             ", ".join(f"{k} {v:g}" for k, v in d["noise"].items() if isinstance(v, (int, float)))),
            ("criterion", d["criterion"]), ("poses", f"{d['n_poses']} ({d['n_fixed']} kept, "
                                                      f"{d['n_poses'] - d['n_fixed']} planned)"),
            ("identifiable parameters", d["n_identifiable"]),
            ("candidates sampled", d["settings"].get("candidates"))]
    if "loads" in d:
        rows.append(("loads (N, N m on the tool frame)", f"{len(d['loads']['list'])} from {d['loads']['source'] or '-'}, "
                                                         f"--stiffness {d['loads']['stiffness']}"))
    if "joint_ranges" in d:
        rng = "; ".join(f"{k} [{v[0]:.4g}, {v[1]:.4g}]" for k, v in d["joint_ranges"].items())
        rows.append(("joint ranges sampled (rad, m)", rng))
    return H.table(("item", "value"), rows, left=(0, 1))


def _accuracy(d: dict, result) -> str:
    from iwr_calib.present.plan_plots import plot_accuracy_curve

    pred, rnd = d["predicted_rms_m"], d["random_rms_m"]
    rows = [("planned poses", _um(pred), "-"),
            (f"random sets of the same size (median of {len(rnd['values'])})", _um(rnd["median"]),
             H.num(d["ratio_plan_to_random"], ".2f"))]
    out = [H.p("Predicted RMS position error (um) of held-out poses (same region, "
               f"{d['settings'].get('heldout')} of them) after a calibration on the poses, from the linearised "
               "covariance of the weighted least-squares fit with the stated noise."),
           H.table(("poses", "predicted rms (um)", "plan / random"), rows, left=(0,))]
    if result.curve:
        import matplotlib.pyplot as plt

        fig = plot_accuracy_curve(result.curve, planned=d["n_poses"],
                                  title=f"{d['robot']}: predicted accuracy (criterion {d['criterion']})")
        out.append(H.img(fig, "predicted accuracy against the number of poses"))
        plt.close(fig)
        out.append(H.table(("poses", "new poses", "plan (um)", "random median (um)"),
                           [(c["n_poses"], c["n_new"], _um(c["plan_rms_m"]), _um(c["random_median_rms_m"]))
                            for c in result.curve], left=()))
    return "\n".join(out)


def _view(result, seed: int) -> str:
    from iwr_calib.present.plan_view import plan_scene

    scene_html = plan_scene(result, seed=seed).static_html()
    return (H.p("Offline meshcat scene (embedded): the robot at the first planned configuration, the planned tool "
                "(tip) poses in magenta with their frames, and as many random poses from the same candidates in "
                "grey. Drag to turn, scroll to zoom; the layers can be switched in the scene's Open Controls panel.")
            + f'<iframe title="planned vs random poses" srcdoc="{H.esc(scene_html)}"></iframe>')


def _poses(result, d: dict) -> str:
    cols = list(result.reading_names)
    R = np.asarray(result.readings(), dtype=float)
    W = result.wrenches()
    if W is not None:                        # the load of each pose: fx..mz (N, N m)
        cols += ["fx", "fy", "fz", "mx", "my", "mz"]
        R = np.concatenate([R, W], axis=1)
    kept = d["n_fixed"]
    rows = [[i + 1, "kept" if i < kept else "planned"] + [f"{v:.6g}" for v in r] for i, r in enumerate(R)]
    under = "" if W is None else ", each under its load (fx..mz: N, N m on the tool frame)"
    return (H.p(f"The readings to command{under}, in the order chosen (kept poses of --fixed first); SI (m, rad), "
                "as in the plan CSV.") + H.table(["pose", "kind"] + cols, rows, left=(1,)))


def _identifiability(d: dict) -> str:
    lost = d.get("unidentifiable") or []
    body = H.p(f"{d['n_identifiable']} parameters of the {d['model']} model are identifiable from the candidates and "
               "kept poses; the plan maximises the criterion on them.")
    if lost:
        body += "<ul class=\"dirs\">" + "".join(f"<li>{H.esc(x)}</li>" for x in lost) + "</ul>"
    if "loads" in d:
        body += H.p("Stiffness: " + d["loads"]["stiffness_words"] + ".")
    return body


def plan_report_html(result, *, seed: int = 0, title: str | None = None, plan_path=None) -> str:
    """The report page (HTML text) of a plan result (see the module docstring)."""
    d = result.to_dict()
    name = Path(plan_path).name if plan_path is not None else "plan"
    head = title or f"Measurement plan: {d['robot']}, {d['n_poses']} poses"
    parts = [f"<h1>{H.esc(head)}</h1>",
             H.p(f"{name}: {d['n_poses']} poses for {d['robot']}; report by iwr-calib {__version__}, "
                 f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}. SI inside; accuracies in um."),
             "<nav>" + "".join(f'<a href="#{s}">{s}</a>' for s in PLAN_SECTIONS) + "</nav>"]

    def section(sid: str, heading: str, body: str) -> None:
        parts.append(f'<section id="{sid}">\n<h2>{H.esc(heading)}</h2>\n{body}\n</section>')

    section("summary", "Summary", _summary(d, result))
    section("accuracy", "Predicted accuracy", _accuracy(d, result))
    section("view", "Planned vs random poses (3-D)", _view(result, seed))
    section("poses", "The plan", _poses(result, d))
    section("identifiability", "Identifiability", _identifiability(d))
    section("settings", "Settings", H.table(("item", "value"), [(k, json.dumps(v) if isinstance(v, (dict, list))
                                                                 else v) for k, v in d["settings"].items()],
                                            left=(0, 1)))
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>iwr-calib plan: {H.esc(name)}</title>\n<style>{H.CSS}</style>\n</head>\n<body>\n"
            + "\n".join(parts) + "\n</body>\n</html>\n")


def write_plan_report(result, path, *, seed: int = 0, title: str | None = None, force: bool = False,
                      inputs=()) -> Path:
    """Write :func:`plan_report_html` to ``path`` (atomically; never over an input, over a file only with ``force``)."""
    from iwr_calib.files import atomic_write_text

    return atomic_write_text(path, plan_report_html(result, seed=seed, title=title, plan_path=path), force=force,
                             inputs=inputs)
