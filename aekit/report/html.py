"""One self-contained HTML page: inline CSS, figures embedded as base64 PNG, no scripts,
no external resources, so the file opens offline and can be mailed as is."""

from __future__ import annotations

import base64
import html
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["Section", "figure_html", "render_page", "table_html"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0;
color:#222;background:#fafafa;line-height:1.45}
header{background:#1f4e79;color:#fff;padding:18px 28px}
header h1{margin:0 0 4px 0;font-size:1.6em}
header p{margin:0;opacity:.85}
nav{padding:8px 28px;background:#e8eef5;font-size:.95em}
nav a{margin-right:14px;color:#1f4e79;text-decoration:none}
main{padding:0 28px 28px 28px;max-width:1100px}
section{margin-top:26px}
h2{border-bottom:2px solid #1f4e79;padding-bottom:3px;color:#1f4e79}
table{border-collapse:collapse;margin:8px 0;font-size:.92em}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#eef2f7}
td.num{text-align:right;font-variant-numeric:tabular-nums}
figure{margin:12px 0;background:#fff;border:1px solid #ddd;padding:8px;display:inline-block}
figure img{max-width:100%;height:auto;display:block}
figcaption{font-size:.9em;color:#444;margin-top:4px;max-width:1000px}
.headline{font-size:1.1em;background:#fff;border-left:5px solid #c0392b;padding:8px 12px}
.ok{color:#1e8449;font-weight:600}.bad{color:#c0392b;font-weight:600}
.note{color:#666;font-size:.9em}
code{background:#eef2f7;padding:0 3px}
footer{color:#777;font-size:.85em;padding:12px 28px}
"""


class Section:
    """A titled block of the page; ``body`` is already-escaped HTML."""

    def __init__(self, ident: str, title: str, body: str) -> None:
        self.ident, self.title, self.body = ident, title, body


def esc(value: Any) -> str:
    """HTML-escape ``str(value)``."""
    return html.escape(str(value), quote=True)


def fmt(value: Any, digits: int = 4) -> str:
    """Compact text of a number (significant digits) or any value."""
    if isinstance(value, bool) or value is None:
        return "—" if value is None else str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != value:  # NaN
            return "NaN"
        return f"{value:.{digits}g}"
    return str(value)


def table_html(
    rows: Iterable[Sequence[Any]], header: Sequence[str] | None = None, *, ident: str = ""
) -> str:
    """An HTML table of ``rows`` (values escaped; numbers right-aligned)."""
    out = [f'<table id="{esc(ident)}">' if ident else "<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>")
    for row in rows:
        cells = []
        for v in row:
            cls = ' class="num"' if isinstance(v, (int, float)) and not isinstance(v, bool) else ""
            cells.append(f"<td{cls}>{esc(fmt(v))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def mapping_table(d: Mapping[str, Any], *, ident: str = "") -> str:
    """Two-column table of a flat mapping (nested values shown as text)."""
    return table_html(((k, v) for k, v in d.items()), ("setting", "value"), ident=ident)


def figure_html(name: str, png: Path, caption: str) -> str:
    """A <figure> with the PNG embedded as base64 (id ``fig-<name>``)."""
    data = base64.b64encode(Path(png).read_bytes()).decode("ascii")
    return (
        f'<figure id="fig-{esc(name)}"><img alt="{esc(caption)}" '
        f'src="data:image/png;base64,{data}"><figcaption>{esc(caption)}</figcaption></figure>'
    )


def render_page(title: str, subtitle: str, sections: Sequence[Section], footer: str) -> str:
    """The complete HTML document."""
    nav = " ".join(f'<a href="#{esc(s.ident)}">{esc(s.title)}</a>' for s in sections)
    body = "\n".join(
        f'<section id="{esc(s.ident)}">\n<h2>{esc(s.title)}</h2>\n{s.body}\n</section>'
        for s in sections
    )
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{esc(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"<header><h1>{esc(title)}</h1><p>{esc(subtitle)}</p></header>\n"
        f"<nav>{nav}</nav>\n<main>\n{body}\n</main>\n<footer>{esc(footer)}</footer>\n"
        "</body>\n</html>\n"
    )
