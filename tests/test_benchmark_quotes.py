"""benchmarks/README.md quotes the committed benchmark results (benchmarks/results/results.json) verbatim.

The findings block is rendered by ``benchmarks/run.py --findings`` from the committed JSON; this test renders
it again and fails when the README's block, the JSON or results.md no longer agree (the benchmark itself is
too slow to run in the tests: its numbers are what the committed run measured).
"""

import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def _run_module():
    spec = importlib.util.spec_from_file_location("bench_run", ROOT / "benchmarks" / "run.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, mod)      # run.py's dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_readme_findings_block_is_the_committed_results():
    run = _run_module()
    payload = json.loads((RESULTS / "results.json").read_text())
    block = run.findings(payload)
    readme = (ROOT / "benchmarks" / "README.md").read_text()
    assert block in readme, "regenerate the block with `python benchmarks/run.py --findings`"
    assert readme.count(run.FINDINGS_BEGIN) == 1


def test_results_md_is_from_the_same_run():
    run = _run_module()
    payload = json.loads((RESULTS / "results.json").read_text())
    md = (RESULTS / "results.md").read_text()
    assert payload["meta"]["summary"] in md
    rows = [r for r in payload["rows"] if r.get("group") == "main" and r.get("ok")]
    assert len(rows) > 20
    for r in rows:
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| {r['label'].replace('|', '/')} |"))
        assert f"| {run._fmt(r['value'], r['unit'])} |" in line, r["key"]


def test_figure18_convergence_quoted_in_docs_is_the_benchmark_row():
    """docs/thesis.md quotes Figure 18's R-hat/ESS; the benchmark row mcmc_dh36_100 runs the same sampling
    (dh36, 100 noisy poses, 200,000 samples, 8 chains, seed 0) and gave the committed values."""
    payload = json.loads((RESULTS / "results.json").read_text())
    row = next(r for r in payload["rows"] if r["key"] == "mcmc_dh36_100")
    docs = " ".join((ROOT / "docs" / "thesis.md").read_text().split())
    assert f"max R-hat {row['max_rhat']:.4f} and min bulk ESS {row['min_ess']:.0f}" in docs
    assert row["max_rhat"] < 1.01 and row["min_ess"] >= 400


def test_thesis_de_preset_quotes_are_the_committed_run():
    """README and docs/thesis.md quote benchmarks/de_thesis_preset.json (the thesis' DE preset, 120 s here)."""
    run = json.loads((ROOT / "benchmarks" / "de_thesis_preset.json").read_text())
    g, ss = run["generations"], run["ss_mm2"]
    assert run["budget_s"] == 120.0 and not run["reached_stop"]
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"ran {g} generations in {run['seconds']:.0f} s here and stalled at SS = {ss[str(g)]:.0f} mm^2" in readme
    docs = " ".join((ROOT / "docs" / "thesis.md").read_text().split())
    assert f"{g} generations in {run['seconds']:.1f} s ({run['ms_per_generation']} ms per generation" in docs
    assert (f"{ss['1']:.0f} mm^2 (generation 1) to {ss['100']:.0f} mm^2 at generation 100, {ss['1000']:.0f} mm^2 "
            f"at 1000 and {ss[str(g)]:.0f} mm^2 at {g}") in docs


def test_view_benchmark_quoted_in_docs():
    """docs/views.md and docs/hardening.md quote benchmarks/bench_view.json (size and first frame of the
    report's 3-D view, issue 27); the committed run met the size goal (under 1 MB for 60 poses)."""
    spec = importlib.util.spec_from_file_location("bench_view", ROOT / "benchmarks" / "bench_view.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    result = json.loads((ROOT / "benchmarks" / "bench_view.json").read_text())
    assert bench.markdown_table(result) in (ROOT / "docs" / "views.md").read_text()
    before = [k for k, v in result["pages"].items() if v.get("title", "").endswith("(before)")]
    assert len(before) == 1
    hardening = " ".join((ROOT / "docs" / "hardening.md").read_text().split())
    assert bench.summary(result, before[0]) in hardening
    view = result["pages"]["view"]
    assert result["poses"] == 60 and view["bytes"] < 1_000_000 and view["by_type"]["set_object"] < 100
