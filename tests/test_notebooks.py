"""The notebooks of ``notebooks/`` are stored with fresh outputs and run top to bottom (quick settings).

Stored notebooks come from ``make notebooks`` (``notebooks/execute.py``), which records the hash
of the code cells in ``metadata.iwr_calib``: a notebook whose code changed afterwards is stale.

Each notebook is executed with nbclient in a kernel of *this* interpreter (a kernelspec written
to a temporary Jupyter path points at ``sys.executable``, so the kernel sees the same installed
``iwr_calib`` whatever is on PATH or in the user's Jupyter directories), with
``IWR_NOTEBOOK_QUICK=1``, the working directory ``notebooks/`` and the notebooks' output files
(``IWR_NOTEBOOK_OUT``) in a temporary directory.  Any cell error fails the test.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

from _ci import need_module  # noqa: E402  (skips locally, fails in CI)

nbformat = need_module("nbformat")
nbclient = need_module("nbclient")
need_module("ipykernel")

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
EXPECTED = ["01_robot_model", "02_dh_model_de", "03_mcmc_correlation", "04_poe_model_de", "05_solidworks",
            "06_serial_robot", "08_planning", "09_error_budget", "10_robot_under_load"]
KERNEL_NAME = "iwr-calib-notebook-test"
CELL_TIMEOUT = 300  # s per cell; the quick settings take a few seconds per cell


@pytest.fixture(scope="module")
def kernel_path(tmp_path_factory) -> Path:
    """A Jupyter data directory holding a kernelspec that runs ipykernel in this interpreter."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL_NAME
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "iwr-calib tests", "language": "python",
        "env": {"IWR_NOTEBOOK_QUICK": "1", "PYDEVD_DISABLE_FILE_VALIDATION": "1"}}))
    return root


def test_the_six_notebooks_exist():
    assert [p.stem for p in NOTEBOOKS] == EXPECTED


def _executor():
    """``notebooks/execute.py`` as a module (it is a script, not part of the package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("notebook_execute", NOTEBOOK_DIR / "execute.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


MAX_BYTES = 1_500_000  # a stored notebook (outputs included)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_stored_with_fresh_outputs(path: Path):
    doc = json.loads(path.read_text(encoding="utf-8"))  # valid JSON
    nb = nbformat.reads(json.dumps(doc), as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "no code cells"
    assert "IWR_NOTEBOOK_QUICK" in code[0].source, "the first code cell reads IWR_NOTEBOOK_QUICK"
    assert _executor().problems(doc) == [], "run `make notebooks` and commit the result"
    assert doc["metadata"]["iwr_calib"]["settings"] == "quick"
    outputs = [o for c in code for o in c.outputs]
    assert outputs and "".join(o.get("text", "") for o in code[0].outputs).startswith("quick settings")
    assert any("image/png" in o.get("data", {}) or "text/markdown" in o.get("data", {}) for o in outputs)
    assert path.stat().st_size < MAX_BYTES, f"{path.name}: {path.stat().st_size / 1e6:.1f} MB stored"
    first = nb.cells[0].source
    assert first.startswith("#") and "Run time" in first and "full settings" in first, \
        "the first cell says how long the full settings take"


def test_staleness_is_detected():
    ex = _executor()
    doc = json.loads(NOTEBOOKS[0].read_text(encoding="utf-8"))
    assert ex.problems(doc) == []
    code = [c for c in doc["cells"] if c["cell_type"] == "code"]
    code[-1]["source"] = "".join(code[-1]["source"]) + "\nprint('changed')"
    assert any(p.startswith("stale") for p in ex.problems(doc))
    doc["metadata"]["iwr_calib"]["code_sha256"] = ex.code_sha256(doc)
    assert ex.problems(doc) == []
    code[-1]["outputs"].append({"output_type": "error", "ename": "ValueError", "evalue": "boom", "traceback": []})
    assert ex.problems(doc) == ["error output: ValueError: boom"]
    code[0]["execution_count"] = None
    assert any(p.startswith("not executed") for p in ex.problems(doc))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path: Path, kernel_path: Path, tmp_path: Path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_path))       # searched first for kernelspecs
    monkeypatch.setenv("IWR_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("IWR_NOTEBOOK_OUT", str(tmp_path / "out"))
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name=KERNEL_NAME, timeout=CELL_TIMEOUT, allow_errors=False,
                                     resources={"metadata": {"path": str(NOTEBOOK_DIR)}})
    t0 = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as err:  # the traceback of the failing cell, trimmed
        pytest.fail(f"{path.name}: a cell failed:\n{str(err)[-4000:]}", pytrace=False)
    seconds = time.perf_counter() - t0
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, [f"{e.ename}: {e.evalue}" for e in errors]
    executed = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in executed)
    # quick settings were used (the first code cell prints them), files went where they were told
    first = "".join(o.get("text", "") for o in executed[0].outputs if o.output_type == "stream")
    assert first.startswith("quick settings"), first
    assert (tmp_path / "out").is_dir()
    print(f"{path.name}: {seconds:.1f} s")
