"""An HTML-parser check of a report folder: every image and link the page references exists
and is what it says, and the page holds its tables (shared by the report tests)."""

from html.parser import HTMLParser
from pathlib import Path

import pandas as pd

__all__ = ["ReportPage", "html_problems"]


class ReportPage(HTMLParser):
    """Images, links, section ids and the number of tables (with their rows) of a page."""

    def __init__(self):
        super().__init__()
        self.img, self.href, self.sections, self.table_rows = [], [], [], []
        self._in_table = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.img.append(a.get("src", ""))
        elif tag == "a" and not a.get("href", "#").startswith("#"):
            self.href.append(a["href"])
        elif tag == "section":
            self.sections.append(a.get("id"))
        elif tag == "table":
            self.table_rows.append(0)
            self._in_table = True
        elif tag == "tr" and self._in_table:
            self.table_rows[-1] += 1

    def handle_endtag(self, tag):
        if tag == "table":
            self._in_table = False


def html_problems(out: Path, *, min_tables: int = 1) -> list[str]:
    """What is wrong with ``out/report.html`` (empty list: nothing)."""
    p = ReportPage()
    p.feed((out / "report.html").read_text(encoding="utf-8"))
    bad = []
    if not p.img:
        bad.append("no images")
    for ref in p.img + p.href:
        f = out / ref
        if not f.is_file():
            bad.append(f"missing {ref}")
        elif ref.endswith(".png"):
            if f.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
                bad.append(f"not a PNG: {ref}")
        elif ref.endswith(".csv") and pd.read_csv(f).empty:
            bad.append(f"empty CSV: {ref}")
    if len(p.table_rows) < min_tables:
        bad.append(f"{len(p.table_rows)} tables, expected at least {min_tables}")
    bad += [f"table {i} has no data rows" for i, n in enumerate(p.table_rows) if n < 2]
    return bad
