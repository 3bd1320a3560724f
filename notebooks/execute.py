"""Execute the notebooks and store them WITH their outputs (``make notebooks``).

    python notebooks/execute.py [--full] [--check] [NOTEBOOK ...]

Each notebook (default: all ``notebooks/*.ipynb``) runs top to bottom in a kernel of *this*
interpreter (a kernelspec in a temporary Jupyter path points at ``sys.executable``), in the
directory ``notebooks/``, with ``IWR_NOTEBOOK_QUICK=1`` (unless ``--full``) and its files in
``IWR_NOTEBOOK_OUT`` (default ``out``, i.e. ``notebooks/out/``, not committed).  The executed
notebook is written back in place, with ``metadata.iwr_calib``::

    {"code_sha256": <hash of the code cells' sources>, "settings": "quick", "seconds": <run time>}

so that a test can tell a stored notebook whose code changed after its execution (stale) from
a fresh one.  Cell timing metadata is not stored (it would change at every run).  ``--check``
only reports which stored notebooks are stale or hold errors (exit 1 if any).  Only the
notebooks run with quick settings are written: ``--full`` runs report their time and leave the
stored file alone.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

NOTEBOOK_DIR = Path(__file__).resolve().parent
KERNEL_NAME = "iwr-calib-notebooks"
META_KEY = "iwr_calib"
CELL_TIMEOUT = 900  # s per cell


def code_sha256(nb) -> str:
    """SHA-256 of the sources of the notebook's code cells, in order (what staleness compares)."""
    sources = [c["source"] if isinstance(c["source"], str) else "".join(c["source"])
               for c in nb["cells"] if c["cell_type"] == "code"]
    return hashlib.sha256(json.dumps(sources, ensure_ascii=False).encode("utf-8")).hexdigest()


def problems(nb) -> list[str]:
    """Why a stored notebook is not fresh: stale code, cells not executed, error outputs."""
    out = []
    meta = nb.get("metadata", {}).get(META_KEY) or {}
    if meta.get("code_sha256") != code_sha256(nb):
        out.append("stale: its code changed since it was executed (run `make notebooks`)")
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    if any(not c.get("execution_count") for c in code):
        out.append("not executed: code cells without an execution count")
    for c in code:
        for o in c.get("outputs", []):
            if o.get("output_type") == "error":
                out.append(f"error output: {o.get('ename')}: {o.get('evalue')}")
            if o.get("output_type") == "stream" and o.get("name") == "stderr" and "Traceback" in "".join(
                    o.get("text", "")):
                out.append("a traceback in stderr")
    return out


def kernel_dir(root: Path) -> Path:
    """Write a kernelspec running ipykernel in this interpreter under ``root``; returns ``root``."""
    spec = root / "kernels" / KERNEL_NAME
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "iwr-calib notebooks", "language": "python",
        "env": {"PYDEVD_DISABLE_FILE_VALIDATION": "1"}}))
    return root


def execute(path: Path, *, quick: bool = True, out_dir: str | None = None):
    """Run notebook ``path``; returns (the executed notebook, seconds).  Raises on a cell error."""
    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    env = {"IWR_NOTEBOOK_QUICK": "1" if quick else "", "IWR_NOTEBOOK_OUT": out_dir or "out",
           "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    saved = {k: os.environ.get(k) for k in (*env, "JUPYTER_PATH")}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.update(env)
        os.environ["JUPYTER_PATH"] = str(kernel_dir(Path(tmp)))
        try:
            client = nbclient.NotebookClient(nb, kernel_name=KERNEL_NAME, timeout=CELL_TIMEOUT if quick else None,
                                             allow_errors=False,
                                             record_timing=False, resources={"metadata": {"path": str(NOTEBOOK_DIR)}})
            t0 = time.perf_counter()
            client.execute()
            seconds = time.perf_counter() - t0
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    for c in nb.cells:
        c.get("metadata", {}).pop("execution", None)
    nb.metadata[META_KEY] = {"code_sha256": code_sha256(nb), "settings": "quick" if quick else "full",
                             "seconds": round(seconds)}
    return nb, seconds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="*", type=Path)
    ap.add_argument("--full", action="store_true", help="full settings: report the time, do not store")
    ap.add_argument("--check", action="store_true", help="only check that the stored notebooks are fresh")
    args = ap.parse_args(argv)
    paths = args.notebooks or sorted(NOTEBOOK_DIR.glob("*.ipynb"))
    bad = 0
    for path in paths:
        if args.check:
            found = problems(json.loads(path.read_text(encoding="utf-8")))
            bad += bool(found)
            print(f"{path.name}: " + ("; ".join(found) if found else "fresh"))
            continue
        import nbformat

        nb, seconds = execute(path, quick=not args.full)
        print(f"{path.name}: {'full' if args.full else 'quick'} settings, {seconds:.0f} s", flush=True)
        if not args.full:
            tmp = path.with_suffix(".ipynb.tmp")
            nbformat.write(nb, tmp)
            os.replace(tmp, path)
            print(f"  stored {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
