"""The report's 3-D view (issue 27, "Also"): size of ``view.html`` and time to its first frame in Chromium.

    .venv/bin/python benchmarks/bench_view.py [--poses 60] [--runs 5] [--page OLD_VIEW.html --title NAME ...]

Simulates ``--poses`` IWR poses (seed 1), calibrates them and writes the report of that data
(``iwr-calib report CAL --data identification.csv``), as a user would; then opens its
``view.html`` ``--runs`` times in headless Chromium (``/usr/bin/chromium``, SwiftShader WebGL,
800x600, a fresh profile each time) and reads the page's ``data-first-frame-ms``: the time from
the start of the navigation to the second animation frame after the scene was built (set by the
page itself, :mod:`iwr_calib.present.scene_html`).  Chromium is driven over its DevTools pipe
(``--remote-debugging-pipe``), without virtual time, so the figure is wall time in the browser.
The one-pose ``iwr-calib show`` page is measured the same way, as the floor (unpacking the
viewer, WebGL set-up, one robot).  ``--page`` measures other pages too (e.g. a view written by
an older release; a page without the attribute gets a script that sets it after its own scripts).

Writes ``benchmarks/bench_view.json`` (sizes, meshcat commands by type, per-run times, medians,
load average, git commit) and prints a summary and the Markdown table that docs/views.md quotes
(:func:`markdown_table`).  On a shared machine the times move with the load.
"""

from __future__ import annotations

import argparse
import base64
import collections
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--window-size=800,600", "--enable-unsafe-swiftshader"]
MARKER = ("<script>requestAnimationFrame(function () { requestAnimationFrame(function () { "
          "document.body.dataset.firstFrameMs = Math.round(performance.now()); }); });</script>")


class DevTools:
    """A minimal Chrome DevTools Protocol client over ``--remote-debugging-pipe`` (fds 3 and 4)."""

    def __init__(self, profile: Path) -> None:
        to_chrome, self._w = os.pipe()
        self._r, from_chrome = os.pipe()

        def child_fds():                     # the browser reads commands on fd 3, answers on fd 4
            os.dup2(to_chrome, 100)
            os.dup2(from_chrome, 101)
            os.dup2(100, 3)
            os.dup2(101, 4)

        self.proc = subprocess.Popen([str(CHROMIUM), "--headless", "--remote-debugging-pipe", *FLAGS,
                                      f"--user-data-dir={profile}", "about:blank"], preexec_fn=child_fds,
                                     close_fds=False, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        os.close(to_chrome)
        os.close(from_chrome)
        self._id, self._buf = 0, b""
        page = next(t for t in self.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"]

    def call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self._buf:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed its DevTools pipe")
                self._buf += chunk
            raw, self._buf = self._buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def evaluate(self, expression: str):
        res = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True}, self.session)
        return res.get("result", {}).get("value")

    def close(self) -> None:
        try:
            self.call("Browser.close")
            self.proc.wait(timeout=20)
        except Exception:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)


def first_frame_ms(page: Path, tmp: Path, timeout: float = 600.0) -> dict:
    """Open ``page`` in a fresh headless Chromium: the page's first-frame time (ms) and the label it shows."""
    browser = DevTools(tmp / f"profile{time.monotonic_ns()}")
    try:
        t0 = time.perf_counter()
        browser.call("Page.navigate", {"url": page.resolve().as_uri()}, browser.session)
        while True:
            value = browser.evaluate("document.body ? (document.body.dataset.firstFrameMs || '') : ''")
            if value:
                break
            if time.perf_counter() - t0 > timeout:
                raise RuntimeError(f"{page}: no first frame after {timeout:.0f} s")
            time.sleep(0.05)
        label = browser.evaluate("(document.getElementById('iwr-label') || {}).textContent || ''")
        error = browser.evaluate("(document.getElementById('iwr-error') || {}).textContent || ''")
        return {"first_frame_ms": float(value), "wall_s": time.perf_counter() - t0, "label": label.split("\n")[0],
                "error": error}
    finally:
        browser.close()


def page_stats(html: str) -> dict:
    """Bytes of the page and of its parts, meshcat commands by type."""
    import umsgpack

    block = html[html.index("var commands = ["):]
    block = block[:block.index("];")]
    encoded = re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    kinds = collections.Counter(umsgpack.unpackb(base64.b64decode(s))["type"] for s in encoded)
    table = re.search(r'<script type="application/json" id="iwr-poses">(.*?)</script>', html, re.S)
    viewer = re.search(r'<script id="iwr-viewer-gz"[^>]*>(.*?)</script>', html, re.S)
    return {"bytes": len(html.encode("utf-8")), "commands": sum(kinds.values()), "by_type": dict(kinds),
            "command_bytes": len(block), "pose_table_bytes": len(table.group(1)) if table else 0,
            "viewer_bytes": len(viewer.group(1)) if viewer else None}


def _iwr(*argv, env) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "iwr_calib", *map(str, argv)], env=env, check=True, capture_output=True)
    return time.perf_counter() - t


def measure(page: Path, runs: int, tmp: Path) -> dict:
    html = page.read_text(encoding="utf-8")
    if "firstFrameMs" not in html:                    # an older page: mark its first frame after its scripts
        marked = tmp / f"marked_{page.parent.name}_{page.name}"
        marked.write_text(html.replace("</body>", MARKER + "\n</body>"), encoding="utf-8")
        page = marked
    out = page_stats(html)
    out["runs"] = [first_frame_ms(page, tmp) for _ in range(runs)]
    out["first_frame_ms_median"] = statistics.median(r["first_frame_ms"] for r in out["runs"])
    return out


def markdown_table(result: dict) -> str:
    """The table docs/views.md quotes (tests/test_benchmark_quotes.py checks it is this JSON's)."""
    rows = ["| page | size | meshcat commands (`set_object`) | pose table | first frame, median (runs) |",
            "| --- | --- | --- | --- | --- |"]
    names = {"view": f"`view.html`, {result['poses']} poses", "show": "`show` (one pose, for comparison)"}
    for name, r in result["pages"].items():
        runs = ", ".join(f"{x['first_frame_ms'] / 1e3:.2f}" for x in r["runs"])
        rows.append(f"| {names.get(name, r.get('title', name))} | {r['bytes'] / 1e6:.3f} MB | {r['commands']} "
                    f"({r['by_type'].get('set_object', 0)}) | {r['pose_table_bytes'] / 1e3:.0f} kB | "
                    f"{r['first_frame_ms_median'] / 1e3:.2f} s ({runs} s) |")
    rows.append(f"\nLoad average {result['load_average'][0]:.1f}, commit {result['commit']}, {result['chromium']}.")
    return "\n".join(rows)


def summary(result: dict, before: str) -> str:
    """The sentence docs/hardening.md quotes: page ``before`` (a ``--page``) against this view."""
    b, a = result["pages"][before], result["pages"]["view"]
    return (f"{result['poses']} IWR poses: {b['bytes'] / 1e6:.2f} MB and {b['commands']:,} meshcat commands before, "
            f"{a['bytes'] / 1e6:.2f} MB and {a['commands']} now; first frame in headless Chromium "
            f"{b['first_frame_ms_median'] / 1e3:.1f} s before, {a['first_frame_ms_median'] / 1e3:.1f} s now (medians "
            f"of {result['runs']}, load average {result['load_average'][0]:.1f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=60)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--page", type=Path, action="append", default=[], help="also measure this page")
    ap.add_argument("--title", action="append", default=[], help="the name of each --page in the table")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "bench_view.json")
    args = ap.parse_args()
    if not CHROMIUM.exists():
        raise SystemExit(f"needs {CHROMIUM}")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result: dict = {"poses": args.poses, "runs": args.runs}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        _iwr("simulate", "--poses", args.poses, "--seed", 1, "--out", tmp / "sim", env=env)
        _iwr("calibrate", tmp / "sim" / "identification.csv", "--out", tmp / "cal.json", env=env)
        result["report_wall_s"] = _iwr("report", tmp / "cal.json", "--data", tmp / "sim" / "identification.csv",
                                       "--out", tmp / "report", env=env)
        _iwr("show", "--robot", "iwr", "--out", tmp / "show.html", env=env)
        pages = {"view": tmp / "report" / "view.html", "show": tmp / "show.html"}
        pages.update({str(p): p for p in args.page})
        result["pages"] = {name: measure(p, args.runs, tmp) for name, p in pages.items()}
        for p, title in zip(args.page, args.title):
            result["pages"][str(p)]["title"] = title
    result["load_average"] = os.getloadavg()
    result["commit"] = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                                      text=True).stdout.strip()
    result["chromium"] = subprocess.run([str(CHROMIUM), "--version"], capture_output=True, text=True).stdout.strip()
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, r in result["pages"].items():
        times = ", ".join(f"{x['first_frame_ms'] / 1e3:.2f}" for x in r["runs"])
        print(f"{name}: {r['bytes'] / 1e6:.3f} MB, {r['commands']} meshcat commands "
              f"({r['by_type'].get('set_object', 0)} set_object), pose table {r['pose_table_bytes'] / 1e3:.0f} kB; "
              f"first frame {r['first_frame_ms_median'] / 1e3:.2f} s (median of {args.runs}: {times} s); "
              f"label {r['runs'][0]['label']!r}")
    print(f"report (simulated {args.poses} poses) written in {result['report_wall_s']:.1f} s; load average "
          f"{result['load_average'][0]:.1f}; wrote {args.out}")
    print(markdown_table(result))
    for p in args.page:
        print(summary(result, str(p)))


if __name__ == "__main__":
    main()
