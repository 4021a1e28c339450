"""The report as data (sections of paragraphs, figures and tables) and its HTML / Markdown.

Studies return :class:`Section` objects; :func:`write_report` writes
``report.html`` and ``report.md`` beside the PNG figures and CSV tables they
reference (paths relative to the report, so the folder can be moved). The HTML
is one self-contained page with inline CSS and no scripts.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from pathlib import Path

from ..outputs import write_atomic, write_text_atomic

__all__ = ["Figure", "Table", "Section", "write_report", "markdown_table", "fmt"]


@dataclass(frozen=True)
class Figure:
    """A PNG under the report folder (``path`` relative to it) and its caption."""

    path: str
    caption: str


@dataclass(frozen=True)
class Table:
    """A table shown in the report and written in full to ``csv`` (relative path).

    ``columns`` maps frame columns to the headers shown (with units); ``formats`` maps
    frame columns to format specs (default ``.4g`` for floats). ``csv_frame``, when given,
    is what the CSV holds (e.g. every row, where the report shows a digest).
    """

    frame: object
    caption: str
    csv: str
    columns: dict | None = None
    formats: dict = field(default_factory=dict)
    csv_frame: object = None


@dataclass(frozen=True)
class Section:
    """A report section: an id (HTML anchor), a title and blocks in order.

    Blocks are paragraphs (``str``), :class:`Figure` or :class:`Table`; a paragraph
    starting with ``"- "`` on every line is a bullet list.
    """

    id: str
    title: str
    blocks: tuple = ()


def fmt(value, spec: str = ".4g") -> str:
    """A number for the report: ``spec`` for floats, '-' for missing values."""
    import math

    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isinf(value):
            return "> horizon" if value > 0 else "-inf"
        return format(value, spec)
    if hasattr(value, "item"):
        return fmt(value.item(), spec)
    return str(value)


def _cells(t: Table) -> tuple[list[str], list[list[str]]]:
    df = t.frame
    cols = list(t.columns) if t.columns else list(df.columns)
    heads = [t.columns[c] if t.columns else str(c) for c in cols]
    rows = [[fmt(r[c], t.formats.get(c, ".4g")) for c in cols] for r in df.to_dict("records")]
    return heads, rows


def markdown_table(t: Table) -> str:
    heads, rows = _cells(t)
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _html_table(t: Table) -> str:
    heads, rows = _cells(t)
    e = html.escape
    th = "".join(f"<th>{e(h)}</th>" for h in heads)
    body = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows)
    return (
        f"<figure class='table'><table><thead><tr>{th}</tr></thead><tbody>{body}</tbody>"
        f"</table><figcaption>{e(t.caption)} (<a href='{e(t.csv)}'>CSV</a>)</figcaption>"
        f"</figure>"
    )


def _is_list(p: str) -> bool:
    return all(line.startswith("- ") for line in p.splitlines())


_CSS = """
body{font-family:system-ui,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #345}h2{border-bottom:1px solid #ccc;margin-top:2em}
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9em;color:#444}table{border-collapse:collapse;font-size:.9em}
th,td{border:1px solid #bbb;padding:.25em .6em;text-align:right}th{background:#eef2f6}
td:first-child,th:first-child{text-align:left}nav li{display:inline;margin-right:1em}
.meta{color:#666;font-size:.85em}
"""


def _html(title: str, meta: str, sections: list[Section]) -> str:
    e = html.escape
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{e(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{e(title)}</h1><p class='meta'>{e(meta)}</p><nav><ul>",
        *(f"<li><a href='#{s.id}'>{e(s.title)}</a></li>" for s in sections),
        "</ul></nav>",
    ]
    for s in sections:
        parts.append(f"<section id='{s.id}'><h2>{e(s.title)}</h2>")
        for b in s.blocks:
            if isinstance(b, Figure):
                parts.append(
                    f"<figure><img src='{e(b.path)}' alt='{e(b.caption)}'>"
                    f"<figcaption>{e(b.caption)}</figcaption></figure>"
                )
            elif isinstance(b, Table):
                parts.append(_html_table(b))
            elif _is_list(b):
                items = "".join(f"<li>{e(line[2:])}</li>" for line in b.splitlines())
                parts.append(f"<ul>{items}</ul>")
            else:
                parts.append(f"<p>{e(b)}</p>")
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _markdown(title: str, meta: str, sections: list[Section]) -> str:
    out = [f"# {title}", "", f"*{meta}*", ""]
    for s in sections:
        out += [f"## {s.title}", ""]
        for b in s.blocks:
            if isinstance(b, Figure):
                out += [f"![{b.caption}]({b.path})", "", f"*{b.caption}*", ""]
            elif isinstance(b, Table):
                out += [markdown_table(b), "", f"*{b.caption}* ([CSV]({b.csv}))", ""]
            else:
                out += [b, ""]
    return "\n".join(out)


def write_report(out_dir: Path, title: str, meta: str, sections: list[Section]) -> dict:
    """Write the tables' CSVs, ``report.html`` and ``report.md`` under ``out_dir``.

    Returns ``{"html": path, "markdown": path}``. Files are written to a temporary
    name and renamed, so an interrupted run never leaves a half-written report.
    """
    out_dir = Path(out_dir)
    for s in sections:
        for b in s.blocks:
            if isinstance(b, Table):
                p = out_dir / b.csv
                p.parent.mkdir(parents=True, exist_ok=True)
                frame = b.frame if b.csv_frame is None else b.csv_frame
                write_atomic(p, lambda t, frame=frame: frame.to_csv(t, index=False))
    paths = {"html": out_dir / "report.html", "markdown": out_dir / "report.md"}
    for kind, text in (("html", _html(title, meta, sections)), ("markdown", _markdown(title, meta, sections))):
        write_text_atomic(paths[kind], text)
    return paths
