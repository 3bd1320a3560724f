"""The IWR planning numbers docs/planning.md and the README quote are benchmarks/plan_iwr.json's, and its
curve is what the command the docs quote (``iwr-calib plan --poses 30``) prints today.

The simulated calibrations behind the achieved ratios take about 20 s (``python benchmarks/plan_iwr.py``
regenerates the file); their setting is tests/test_plan.py's, which asserts their bounds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = json.loads((ROOT / "benchmarks" / "plan_iwr.json").read_text())


def _text(path: str) -> str:
    return " ".join((ROOT / path).read_text().split())


def test_docs_quote_the_committed_run():
    doc, readme = _text("docs/planning.md"), _text("README.md")
    c, t, s3 = RUN["curve"], RUN["achieved_test"], RUN["achieved_3_seeds"]
    um = 1e6
    for n in ("15", "30"):
        assert (f"| {n} | {t[n]['achieved_ratio']:.2f} | {s3[n]['achieved_ratio']:.2f} | "
                f"{t[n]['predicted_ratio']:.2f} |") in doc, n
    tg, t8 = RUN["targets_test"], RUN["targets_800"]
    for phrase in (f"{t['pooled_achieved_over_predicted']:.2f} (test) and {s3['pooled_achieved_over_predicted']:.2f} "
                   "(3 seeds), pooled",
                   f"the sandwich covariance gives {RUN['leg_noise']['pooled_achieved_over_predicted']:.2f}",
                   f"predicted {t8['predicted_plan_m'] * um:.1f} um for the plan against "
                   f"{t8['predicted_random_median_m'] * um:.1f} um for random sets",
                   f"achieved {t8['achieved_m'][0] * um:.1f} um on the plan and {t8['achieved_m'][1] * um:.1f} / "
                   f"{t8['achieved_m'][2] * um:.1f} um on two random sets (predicted {t8['predicted_m'][1] * um:.1f} / "
                   f"{t8['predicted_m'][2] * um:.1f} um)",
                   f"the test (500 candidates) sees {tg['pooled_achieved_over_predicted']:.2f}",
                   f"about {c['ratio_poses']:.1f} times as many measurements",
                   f"plan {c['plan_15_m'] * um:.2f} um at 15 poses, random sets {c['random_above'][1] * um:.2f} um at "
                   f"{c['random_above'][0]} and {c['random_below'][1] * um:.2f} um at {c['random_below'][0]}",
                   f"{t['15']['achieved_ratio']:.2f} / {t['30']['achieved_ratio']:.2f} achieved, above"):
        assert phrase in doc, phrase
    assert (f"{t['15']['achieved_ratio']:.2f}x (N = 15) and {t['30']['achieved_ratio']:.2f}x (N = 30) that of random "
            f"sets") in readme
    assert f"to about {round(100 * (1 - t['pooled_achieved_over_predicted'])):.0f} %" in readme


def test_the_curve_is_what_the_command_gives(tmp_path):
    """``iwr-calib plan --poses 30`` (seeded) still prints the committed curve (5.32 um at 15 poses ...)."""
    import contextlib
    import io

    from iwr_calib.cli.app import main

    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["plan", "--poses", "30", "--out", str(tmp_path / "plan.csv")]) == 0
    now = json.loads((tmp_path / "plan.json").read_text())["curve"]
    assert [p["n_poses"] for p in now] == [p["n_poses"] for p in RUN["curve"]["curve"]]
    for a, b in zip(now, RUN["curve"]["curve"]):
        assert a["plan_rms_m"] == pytest.approx(b["plan_rms_m"], rel=1e-6)
        assert a["random_median_rms_m"] == pytest.approx(b["random_median_rms_m"], rel=1e-6)
    # the interpolated number of random poses with the plan's error at 15 (independent recomputation)
    c = {p["n_poses"]: p for p in now}
    lo, hi = RUN["curve"]["random_above"][0], RUN["curve"]["random_below"][0]
    r1, r2, target = c[lo]["random_median_rms_m"], c[hi]["random_median_rms_m"], c[15]["plan_rms_m"]
    assert r1 > target >= r2
    n = lo + (hi - lo) * math.log(r1 / target) / math.log(r1 / r2)
    assert n / 15 == pytest.approx(RUN["curve"]["ratio_poses"], rel=1e-6)
