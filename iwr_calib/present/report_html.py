"""HTML building blocks of the calibration report: escaping, tables, embedded figures, numbers in mm/deg.

Everything here returns HTML text without scripts or external URLs (the report opens offline).
"""

from __future__ import annotations

import base64
import html
import math
from typing import Sequence

CSS = """
body { font: 14px/1.45 -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; color: #1a1a1a;
       max-width: 1180px; margin: 0 auto; padding: 0 18px 40px; }
h1 { font-size: 24px; margin: 22px 0 4px; } h2 { font-size: 19px; margin-top: 30px;
     border-bottom: 2px solid #dde; padding-bottom: 3px; } h3 { font-size: 15px; margin: 18px 0 6px; }
table { border-collapse: collapse; margin: 8px 0 12px; font-size: 13px; }
th, td { border: 1px solid #ccd; padding: 3px 8px; text-align: right; vertical-align: top; }
th { background: #eef0f6; } td.l, th.l { text-align: left; }
tr.held td { color: #888; } tr.bad td { background: #fde8e8; }
tr:target td { background: #fff5c8; }
.note { color: #555; font-size: 13px; } .warn { color: #a33; }
img { max-width: 100%; height: auto; border: 1px solid #eee; margin: 4px 0; }
.posemap { position: relative; display: inline-block; max-width: 100%; }
.posemap img { display: block; margin: 0; }
.posemap a { position: absolute; display: block; }
.posemap a:hover { background: rgba(255, 200, 0, 0.18); outline: 1px solid rgba(200, 140, 0, 0.6); }
nav a { margin-right: 10px; } code, pre { font: 12px/1.35 Menlo, Consolas, monospace; }
pre { background: #f6f7f9; padding: 8px; overflow-x: auto; }
iframe { width: 100%; height: 620px; border: 1px solid #ccd; }
ul.dirs li { margin-bottom: 4px; }
"""


def esc(x) -> str:
    """``x`` as HTML text (quotes escaped too)."""
    return html.escape(str(x), quote=True)


def table(headers, rows, *, left=(0,), row_classes=None, row_ids=None, raw_cols=()) -> str:
    """An HTML table; columns in ``left`` are left-aligned, cells of ``raw_cols`` are HTML already."""
    left, raw = set(left), set(raw_cols)
    out = ["<table><tr>" + "".join(f'<th class="l">{esc(h)}</th>' if i in left else f"<th>{esc(h)}</th>"
                                   for i, h in enumerate(headers)) + "</tr>"]
    for k, row in enumerate(rows):
        cls = f' class="{row_classes[k]}"' if row_classes and row_classes[k] else ""
        rid = f' id="{esc(row_ids[k])}"' if row_ids else ""
        cells = []
        for i, c in enumerate(row):
            text = str(c) if i in raw else esc(c)
            cells.append(f'<td class="l">{text}</td>' if i in left else f"<td>{text}</td>")
        out.append(f"<tr{rid}{cls}>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def img(fig, alt: str) -> str:
    """The matplotlib figure as an embedded PNG ``<img>``."""
    from iwr_calib.present.plots import png_bytes

    data = base64.b64encode(png_bytes(fig)).decode("ascii")
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{data}">'


def pose_linked_img(fig, alt: str, numbers: Sequence[int], href: str) -> str:
    """:func:`img` of a per-pose bar chart, each bar group a link to ``href.format(number)``.

    The figure's axes with one x tick per pose (bars at x = 0..N-1, as
    :func:`iwr_calib.present.plots.plot_pose_errors` draws them) get one transparent link per
    pose over its column, placed in percent of the image so that it scales with it.
    """
    fig.canvas.draw()
    W, H = fig.bbox.width, fig.bbox.height
    links = []
    for ax in fig.axes:
        if len(ax.get_xticks()) != len(numbers):
            continue
        bb = ax.get_window_extent()
        top, height = 100 * (H - bb.y1) / H, 100 * bb.height / H
        for i, num in enumerate(numbers):
            x0 = ax.transData.transform((i - 0.5, 0))[0]
            x1 = ax.transData.transform((i + 0.5, 0))[0]
            links.append(f'<a href="{esc(href.format(num))}" title="pose {num}" aria-label="pose {num}" '
                         f'style="left:{100 * x0 / W:.3f}%;top:{top:.3f}%;width:{100 * (x1 - x0) / W:.3f}%;'
                         f'height:{height:.3f}%"></a>')
    return f'<div class="posemap">{img(fig, alt)}{"".join(links)}</div>'


def p(text: str, cls: str = "note") -> str:
    """A paragraph of (escaped) text."""
    return f'<p class="{cls}">{esc(text)}</p>'


def num(x, fmt: str = ".4f", scale: float = 1.0) -> str:
    """``x * scale`` formatted, ``-`` for None/NaN, the text itself when not a number."""
    if x is None:
        return "-"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "-" if not math.isfinite(v) else f"{v * scale:{fmt}}"


def mm(x) -> str:
    """A length in m written in mm (4 decimals)."""
    return num(x, ".4f", 1e3)


def deg(x) -> str:
    """An angle in rad written in degrees (5 decimals)."""
    return num(x, ".5f", 180.0 / math.pi)


def section(sid: str, title: str, body: str) -> str:
    """A report section ``<section id=sid>`` with its ``<h2>`` title."""
    return f'<section id="{esc(sid)}">\n<h2>{esc(title)}</h2>\n{body}\n</section>'


def document(title: str, parts: Sequence[str]) -> str:
    """The standalone page: the blocks ``parts`` with the inline CSS (no script, no URL)."""
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{esc(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n"
            + "\n".join(parts) + "\n</body>\n</html>\n")


__all__ = ["CSS", "esc", "table", "img", "pose_linked_img", "p", "num", "mm", "deg", "section", "document"]
