"""The vectorised CSV paths (issue 16: predict of 100k rows) give what the per-cell paths give.

Reading: blocks of plain number lines go through ``np.loadtxt`` (:func:`csv_read._fast_block`);
the oracle is the same reader with the fast path switched off (every row through ``csv`` and
``float``).  Values (bit for bit), row numbers, hash and every error message must agree, also
when the bad cell or the blank line is in a later block.  Writing: whole columns through
``float.__repr__`` and joined rows; the oracle is the per-cell ``csv_cell`` / ``_format_value``
with ``csv.writer``.
"""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from iwr_calib.measure import csv_read
from iwr_calib.measure.csv_table import csv_cell, write_table
from iwr_calib.measure.csv_write import _format_value
from iwr_calib.measure.csvio import read_measurements
from csv_paths import fast_and_careful

HEADER = "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6"


def _lines(n: int, seed: int = 0) -> list[str]:
    rng = np.random.default_rng(seed)
    v = rng.uniform(0.3, 0.5, size=(n, 10)) * rng.choice([1.0, -1.0, 1e-7, 7.0], size=(n, 10))
    return [",".join(repr(float(x)) for x in row) for row in v]


def _both(monkeypatch, path, **kw):
    """(fast result or error text, careful result or error text)."""
    fast, careful, blocks = fast_and_careful(monkeypatch, lambda: read_measurements(path, require_legs=True, **kw))
    _both.fast_blocks = blocks   # blocks the fast path took in the first read
    return [fast, careful]


def _same(a, b):
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    for name in ("q", "legs", "rows"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert a.sha256 == b.sha256


@pytest.fixture
def small_blocks(monkeypatch):
    monkeypatch.setattr(csv_read, "FAST_LINES", 7)   # several blocks in a small file


def _variants() -> dict[str, str]:
    body = _lines(40)
    spaced = [" " + line.replace(",", " ,\t") + " " for line in body]
    v = {
        "plain": HEADER + "\n" + "\n".join(body) + "\n",
        "no final newline": HEADER + "\n" + "\n".join(body),
        "crlf": HEADER + "\r\n" + "\r\n".join(body) + "\r\n",
        "semicolon": HEADER.replace(",", ";") + "\n" + "\n".join(x.replace(",", ";") for x in body) + "\n",
        "tab": HEADER.replace(",", "\t") + "\n" + "\n".join(x.replace(",", "\t") for x in body) + "\n",
        "spaces around numbers": HEADER + "\n" + "\n".join(spaced) + "\n",
        "blank lines in a later block": HEADER + "\n" + "\n".join(body[:20] + ["", "  ", ",,,"] + body[20:]) + "\n",
        "blank lines at the end": HEADER + "\n" + "\n".join(body) + "\n\n\n",
        "plus signs and short forms": HEADER + "\n" + "\n".join(body[:30] + ["+.4,5.,0.3e0,1E-1,.3,+0.3,0.3,0.3,0.3,0.3"]) + "\n",
        "utf-8 bom": "\ufeff" + HEADER + "\n" + "\n".join(body) + "\n",
    }
    bad = {
        "text cell in a later block": (33, 4, "abc"),
        "nan in a later block": (25, 2, "nan"),
        "too large a number": (12, 9, "1e999"),
        "empty cell": (30, 0, ""),
        "decimal comma": (22, 3, '"0,4"'),
        "unicode digit": (18, 1, "\u0664"),
        "nbsp around a number": (16, 5, "\u00a00.4"),
        "comment sign": (9, 7, "#0.4"),
    }
    for name, (i, j, cell) in bad.items():
        rows = [line.split(",") for line in body]
        rows[i][j] = cell
        v[name] = HEADER + "\n" + "\n".join(",".join(r) for r in rows) + "\n"
    rows = body[:28] + [body[28] + ",0.4"] + body[29:]
    v["too many cells"] = HEADER + "\n" + "\n".join(rows) + "\n"
    v["trailing empty cell"] = HEADER + "\n" + "\n".join(body[:35] + [body[35] + ","] + body[36:]) + "\n"
    v["quoted line break"] = HEADER + "\n" + "\n".join(body[:26] + ['"0.4\n",' + body[26].split(",", 1)[1]] + body[27:]) + "\n"
    return v


@pytest.mark.parametrize("name", sorted(_variants()))
def test_fast_reader_is_the_careful_reader(name, tmp_path, monkeypatch, small_blocks):
    path = tmp_path / "m.csv"
    path.write_bytes(_variants()[name].encode("utf-8"))
    fast, careful = _both(monkeypatch, path)
    _same(fast, careful)
    if name.startswith(("plain", "crlf", "tab", "semicolon", "blank lines at", "utf-8")):
        assert not isinstance(fast, str) and fast.n == 40
        assert _both.fast_blocks >= 5          # 40 rows in blocks of 7 lines: the fast path was taken


def test_fast_reader_row_limit_and_values(tmp_path, monkeypatch, small_blocks):
    path = tmp_path / "m.csv"
    body = _lines(40, seed=3)
    path.write_text(HEADER + "\n" + "\n".join(body) + "\n")
    for limit in (6, 7, 8, 39, 40):
        fast, careful = _both(monkeypatch, path, max_rows=limit)
        _same(fast, careful)
        assert isinstance(fast, str) == (limit < 40)
    m = read_measurements(path)
    expect = np.array([[float(x) for x in line.split(",")] for line in body])   # Python's float()
    assert m.q.tobytes() == np.ascontiguousarray(expect[:, :4]).tobytes()
    assert m.rows.tolist() == list(range(1, 41))


def _csv_writer_text(columns, rows, cell) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([cell(v) for v in r])
    return buf.getvalue()


def test_table_writer_is_the_per_cell_writer(tmp_path):
    rng = np.random.default_rng(1)
    values = rng.normal(size=(30, 4)) * np.array([1e-9, 1.0, 1e12, 3.0])
    values[3, 1] = np.nan
    values[5, 2] = np.inf
    values[7, 0] = -0.0
    extra = {"n": np.arange(30), "ok": np.arange(30) % 2 == 0, "f32": rng.normal(size=30).astype(np.float32),
             "label": np.array([f'a,"b"\n{i}' if i % 5 == 0 else f"p{i}" for i in range(30)], dtype=object)}
    cols = ["a", "b", "c", "d"]
    for ex in (extra, {k: extra[k] for k in ("n", "ok", "f32")}, {}):
        out = write_table(tmp_path / "t.csv", cols, values, ex, force=True, inputs=[])
        rows = [list(values[j]) + [c[j] for c in ex.values()] for j in range(30)]
        assert out.read_text() == _csv_writer_text(cols + list(ex), rows, csv_cell)


def test_measurement_writer_is_the_per_cell_writer(tmp_path):
    from iwr_calib.measure.csvio import write_measurements

    path = tmp_path / "m.csv"
    path.write_text(HEADER + ",note,set\n" + "\n".join(f'{line},"x, {i}",{i % 3}'
                                                        for i, line in enumerate(_lines(12))) + "\n")
    m = read_measurements(path)
    out = write_measurements(tmp_path / "w.csv", m)
    cols = [m.q[:, k] for k in range(4)] + [m.legs[:, k] for k in range(6)] + list(m.extra.values())
    rows = [[c[i] for c in cols] for i in range(m.n)]
    assert out.read_text() == _csv_writer_text(HEADER.split(",") + list(m.extra), rows, _format_value)
    again = read_measurements(out)
    assert again.q.tobytes() == m.q.tobytes() and again.legs.tobytes() == m.legs.tobytes()
