#!/usr/bin/env python3
"""Small mutation-testing run over the core modules (``make mutants``).

Each mutant is ONE operator or constant change in one module (AST based):

* arithmetic ``+ <-> -``, ``* <-> /``, ``** -> *``; unary minus removed;
* comparisons ``< <-> <=``, ``> <-> >=``, ``== <-> !=``, ``in <-> not in``, ``is <-> is not``;
* boolean ``and <-> or``, ``not x -> x``; ``True <-> False``;
* numeric constants: ``0 -> 1``, ``1 -> 2`` (ints), a float ``c -> 2c`` (``0.0 -> 1.0``).

Strings, docstrings, f-strings, annotations and lines marked ``# pragma: no mutate`` are never
mutated.  A sample of the mutation points (seeded, spread over the modules in proportion to
the square root of their size, at least ``--min-per-module`` each) is run: for each mutant a copy of the
repository gets the mutated file and only that module's test files run (``pytest -x``, one
process, a per-mutant timeout).  A mutant is *killed* when the tests fail or time out.

Usage::

    python tools/mutants.py                 # default sample (90 mutants), report on stdout
    python tools/mutants.py -n 120 --seed 3 --json out/mutants.json
    python tools/mutants.py --list          # only count the mutation points

Survivors are printed with file, line and the change, to be killed by a better test or
listed as equivalent (see ``docs/mutation-testing.md``).
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: module (relative to the repository) -> the test files that exercise it
TARGETS: dict[str, list[str]] = {
    "iwr_calib/model/kinematics.py": ["tests/test_edges.py", "tests/test_jacobians.py",
                                      "tests/test_registration_direct.py", "tests/test_statistics.py"],
    "iwr_calib/calibrate/errormodels.py": ["tests/test_errormodel_maps.py", "tests/test_jacobians.py",
                                           "tests/test_roundtrips.py"],
    "iwr_calib/calibrate/tangent.py": ["tests/test_errormodel_maps.py", "tests/test_jacobians.py",
                                       "tests/test_roundtrips.py"],
    "iwr_calib/calibrate/dh_first_order.py": ["tests/test_dh_first_order.py"],
    "iwr_calib/model/first_order.py": ["tests/test_dh_first_order.py"],
    "iwr_calib/calibrate/objectives.py": ["tests/test_jacobians.py", "tests/test_outlier_scores.py"],
    "iwr_calib/calibrate/identifiability.py": ["tests/test_edges.py", "tests/test_outlier_scores.py"],
    "iwr_calib/calibrate/registration.py": ["tests/test_registration_direct.py", "tests/test_statistics.py"],
    "iwr_calib/calibrate/identify.py": ["tests/test_outlier_scores.py", "tests/test_identify.py"],
    "iwr_calib/calibrate/validate.py": ["tests/test_statistics.py"],
    # measure/csvio.py (since split: csv_cells, csv_columns, csv_read, csv_write, measurements)
    "iwr_calib/measure/csv*.py": ["tests/test_units.py", "tests/test_io.py"],
    "iwr_calib/measure/measurements.py": ["tests/test_units.py", "tests/test_io.py"],
    "iwr_calib/deploy/export.py": ["tests/test_roundtrips.py"],
    # measure/wires.py (since split: trilateration, wire_pose, wire_system)
    "iwr_calib/measure/wires.py": ["tests/test_edges.py", "tests/test_wires.py"],
    "iwr_calib/measure/trilateration.py": ["tests/test_edges.py", "tests/test_wires.py"],
    "iwr_calib/measure/wire_*.py": ["tests/test_edges.py", "tests/test_wires.py"],
    # the MCMC code: mcmc.py, or after its split the sampler/diagnostics/posterior/target/options modules
    "iwr_calib/bayes/mcmc*.py": ["tests/test_mcmc*.py", "tests/test_bayes_diagnostics.py"],
    "iwr_calib/bayes/sampler.py": ["tests/test_mcmc*.py"],
    "iwr_calib/bayes/emcee_sampler.py": ["tests/test_mcmc*.py"],
    "iwr_calib/bayes/diagnostics.py": ["tests/test_mcmc*.py", "tests/test_bayes_diagnostics.py"],
    "iwr_calib/bayes/posterior.py": ["tests/test_mcmc*.py"],
    "iwr_calib/bayes/target.py": ["tests/test_mcmc*.py"],
    # added 2026-12-19: the serial family, the planning engine, the carriage, show
    "iwr_calib/serial/priors.py": ["tests/test_serial_priors.py", "tests/test_serial_hostile.py"],
    "iwr_calib/serial/calschema.py": ["tests/test_serial_hostile.py"],
    "iwr_calib/serial/compensation.py": ["tests/test_compensate.py", "tests/test_serial_ik.py"],
    "iwr_calib/deploy/poses.py": ["tests/test_compensate.py", "tests/test_carriage.py", "tests/test_serial_hostile.py"],
    "iwr_calib/plan/engine.py": ["tests/test_plan.py", "tests/test_plan_serial.py"],
    "iwr_calib/iwr/carriage.py": ["tests/test_carriage.py"],
    "iwr_calib/iwr/show.py": ["tests/test_cli.py"],
}

COMPARE_SWAP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
                ast.NotEq: ast.Eq, ast.In: ast.NotIn, ast.NotIn: ast.In, ast.Is: ast.IsNot, ast.IsNot: ast.Is}
BINOP_SWAP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.Pow: ast.Mult}


@dataclass
class Mutant:
    module: str
    index: int          # position in the module's list of mutation points
    line: int
    col: int
    end_line: int
    end_col: int
    original: str
    mutated: str
    status: str = ""    # killed / survived / timeout / error
    seconds: float = 0.0


def _skip_lines(src: str) -> set[int]:
    return {i for i, line in enumerate(src.splitlines(), 1) if "pragma: no mutate" in line}


def _docstring_nodes(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = getattr(node, "body", [])
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                ids.add(id(body[0].value))
    return ids


def _excluded_subtrees(tree: ast.AST) -> set[int]:
    """Ids of nodes inside annotations, f-strings and raise statements' messages."""
    out: set[int] = set()

    def mark(n):
        for sub in ast.walk(n):
            out.add(id(sub))

    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            mark(node)
        if isinstance(node, (ast.AnnAssign,)) and node.annotation is not None:
            mark(node.annotation)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if node.returns is not None:
                mark(node.returns)
            for a in node.args.args + node.args.kwonlyargs + node.args.posonlyargs:
                if a.annotation is not None:
                    mark(a.annotation)
    return out


def mutation_points(path: Path, rel: str) -> list[Mutant]:
    src = path.read_text()
    tree = ast.parse(src)
    skip = _skip_lines(src)
    docs = _docstring_nodes(tree)
    excl = _excluded_subtrees(tree)
    out: list[Mutant] = []

    def add(node, new_node):
        if node.lineno in skip or id(node) in excl:
            return
        seg = ast.get_source_segment(src, node)
        if seg is None:
            return
        out.append(Mutant(rel, len(out), node.lineno, node.col_offset, node.end_lineno, node.end_col_offset,
                          seg, "(" + ast.unparse(new_node) + ")"))

    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and type(node.op) in BINOP_SWAP:
            add(node, ast.BinOp(left=node.left, op=BINOP_SWAP[type(node.op)](), right=node.right))
        elif isinstance(node, ast.Compare):
            for k, op in enumerate(node.ops):
                if type(op) in COMPARE_SWAP:
                    ops = list(node.ops)
                    ops[k] = COMPARE_SWAP[type(op)]()
                    add(node, ast.Compare(left=node.left, ops=ops, comparators=node.comparators))
        elif isinstance(node, ast.BoolOp):
            other = ast.Or() if isinstance(node.op, ast.And) else ast.And()
            add(node, ast.BoolOp(op=other, values=node.values))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
            if isinstance(node.op, ast.USub) and isinstance(node.operand, ast.Constant):
                continue   # -1.0: mutated as a constant instead
            add(node, node.operand)
        elif isinstance(node, ast.Constant) and id(node) not in docs:
            v = node.value
            if isinstance(v, bool):
                add(node, ast.Constant(not v))
            elif isinstance(v, int):
                add(node, ast.Constant(v + 1))
            elif isinstance(v, float):
                add(node, ast.Constant(v * 2 if v != 0 else 1.0))
    return out


def apply(src: str, m: Mutant) -> str:
    lines = src.splitlines(keepends=True)
    offs = [0]
    for line in lines:
        offs.append(offs[-1] + len(line))
    # ast columns are UTF-8 byte offsets; the core modules are ASCII in code positions
    a = offs[m.line - 1] + len(lines[m.line - 1].encode()[:m.col].decode(errors="ignore"))
    b = offs[m.end_line - 1] + len(lines[m.end_line - 1].encode()[:m.end_col].decode(errors="ignore"))
    assert src[a:b] == m.original, (m, src[a:b])
    return src[:a] + m.mutated + src[b:]


def expand_targets() -> dict[str, list[str]]:
    out = {}
    for mod, tests in TARGETS.items():
        mods = sorted(str(p.relative_to(ROOT)) for p in ROOT.glob(mod)) if "*" in mod else [mod]
        files = sorted({str(p.relative_to(ROOT)) for t in tests for p in ROOT.glob(t)})
        for m in mods:
            if (ROOT / m).is_file() and files:
                out[m] = files
    return out


def sample(points: dict[str, list[Mutant]], n: int, seed: int, min_per_module: int) -> list[Mutant]:
    rng = random.Random(seed)
    # in proportion to the square root of the module's number of points: the big modules
    # (wires' thesis formulas, mcmc) do not crowd out the small core ones
    weight = {mod: len(pts) ** 0.5 for mod, pts in points.items()}
    total = sum(weight.values())
    chosen: list[Mutant] = []
    for mod, pts in points.items():
        k = min(len(pts), max(min_per_module, round(n * weight[mod] / max(total, 1e-300))))
        chosen += rng.sample(pts, k)
    rng.shuffle(chosen)
    return chosen[:max(n, min_per_module * len(points))]


def _pytest(workdir: Path, tests: list[str], timeout: float) -> tuple[str, float]:
    env = dict(os.environ, PYTHONPATH=str(workdir), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1", NUMBA_CACHE_DIR=str(workdir / ".numba"))
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider", "-p", "no:randomly",
           "--hypothesis-seed=0", *tests]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, cwd=workdir, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    return ("survived" if r.returncode == 0 else "killed" if r.returncode == 1 else "error"), time.perf_counter() - t0


def copy_repo(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    for f in files:
        s = ROOT / f
        if s.is_symlink():   # the package-data links (iwr_calib/_robots -> ../robots): keep them links
            d = dst / f
            d.parent.mkdir(parents=True, exist_ok=True)
            d.symlink_to(os.readlink(s))
        elif s.is_file():
            d = dst / f
            d.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(s, d)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=90, help="number of mutants to run (default 90)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--min-per-module", type=int, default=4)
    ap.add_argument("--module", action="append", help="only these modules (repeatable)")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--list", action="store_true", help="only count mutation points per module")
    args = ap.parse_args(argv)

    targets = expand_targets()
    if args.module:
        targets = {m: t for m, t in targets.items() if any(m.endswith(x) for x in args.module)}
    points = {m: mutation_points(ROOT / m, m) for m in targets}
    for m, pts in points.items():
        print(f"{len(pts):5d} mutation points  {m}  (tests: {' '.join(Path(t).name for t in targets[m])})")
    if args.list:
        return 0
    chosen = sample(points, args.n, args.seed, args.min_per_module)
    with tempfile.TemporaryDirectory(prefix="iwr-mutants-") as tmp:
        work = Path(tmp)
        copy_repo(work)
        baseline, by_tests = {}, {}
        for m in sorted({c.module for c in chosen}):
            key = tuple(targets[m])
            if key not in by_tests:   # one clean run per set of test files
                status, sec = _pytest(work, targets[m], timeout=900)
                if status != "survived":
                    print(f"baseline tests of {m} do not pass ({status}); fix them first", file=sys.stderr)
                    return 2
                by_tests[key] = sec
            baseline[m] = by_tests[key]
        print(f"baseline: {', '.join(f'{Path(m).name} {s:.0f}s' for m, s in baseline.items())}")
        for k, mu in enumerate(chosen, 1):
            path = work / mu.module
            orig = path.read_text()
            path.write_text(apply(orig, mu))
            try:
                mu.status, mu.seconds = _pytest(work, targets[mu.module], timeout=max(60.0, 4 * baseline[mu.module]))
            finally:
                path.write_text(orig)
            print(f"[{k:3d}/{len(chosen)}] {mu.status:8s} {mu.seconds:5.1f}s {mu.module}:{mu.line}  "
                  f"{mu.original[:60]!r} -> {mu.mutated[:60]!r}", flush=True)
    killed = [m for m in chosen if m.status in ("killed", "timeout", "error")]
    survived = [m for m in chosen if m.status == "survived"]
    print(f"\n{len(chosen)} mutants, {len(killed)} killed ({100 * len(killed) / max(len(chosen), 1):.1f} %), "
          f"{len(survived)} survived")
    for mu in survived:
        print(f"  SURVIVED {mu.module}:{mu.line}: {mu.original!r} -> {mu.mutated!r}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"seed": args.seed, "n": len(chosen), "killed": len(killed),
                                               "mutants": [asdict(m) for m in chosen]}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
