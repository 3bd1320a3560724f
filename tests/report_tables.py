"""Reading a report page in the tests: the rows of a section's tables as cell texts."""

from __future__ import annotations

import html
import re


def section_rows(text: str, section: str) -> list[list[str]]:
    """The rows (cell texts, tags removed, entities unescaped) of the tables of ``<section id=section>``."""
    body = re.search(rf'<section id="{section}">(.*?)</section>', text, re.S).group(1)
    out = []
    for tr in re.findall(r"<tr[^>]*>(.*?)</tr>", body, re.S):
        cells = [html.unescape(re.sub(r"<[^>]+>", "", c)).strip() for c in re.findall(r"<td[^>]*>(.*?)</td>", tr, re.S)]
        if cells:
            out.append(cells)
    return out
