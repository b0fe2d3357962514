"""A report as one markdown document with figure groups: written as summary markdown
(figures linked) and as a one-page, self-contained HTML report (figures inlined).

The HTML page has a table of contents built from the h2/h3 headings, tables whose cells
wrap so that they fit the page from 900 px up (a table wider still scrolls inside itself,
never the page), an experiment's captures in one row at every width, and a click on any
figure opens it at full size. Figures are drawn at `compare.report.figures.DPI` and shown at
`DISPLAY_DPI` px per inch (their PNG's pHYs chunk says the dots per inch), i.e. at 2x; a
figure may link a full-size file (a schematic's SVG) under its caption.
"""

from __future__ import annotations

import base64
import html
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import markdown

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1400px; margin: 1.5em auto; padding: 0 1.2em;
       color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.15em; margin-top: 1.8em; }
nav.toc { background: #f6f6f6; border: 1px solid #ddd; padding: 0.4em 1.2em; margin: 1em 0; }
nav.toc ul { margin: 0.2em 0; padding-left: 1.2em; } nav.toc li { margin: 0.1em 0; }
.scroll { overflow-x: auto; max-width: 100%; margin: 0.8em 0; }
table { border-collapse: collapse; font-size: 0.88em; }
th, td { border: 1px solid #bbb; padding: 0.22em 0.55em; white-space: normal; overflow-wrap: break-word; }
td:not([style*="right"]) { max-width: 36em; }
@media (max-width: 1100px) { table { font-size: 0.8em; } th, td { padding: 0.2em 0.35em; } }
th { background: #f0f0f0; font-weight: 600; }
td { font-variant-numeric: tabular-nums; }
.figs { display: grid; grid-template-columns: repeat(auto-fill, minmax(min(100%, 400px), 1fr)); gap: 0.8em;
        margin: 0.8em 0; }
.figs.single { grid-template-columns: 1fr; justify-items: start; }
.figs.row { grid-template-columns: repeat(var(--columns), minmax(0, var(--cell))); gap: 0.5em; }
figure { margin: 0; min-width: 0; }
figure img { max-width: 100%; height: auto; cursor: zoom-in; border: 1px solid #ddd; box-sizing: border-box; }
.figs:not(.single) figure img { width: 100%; }
figcaption { font-size: 0.85em; color: #444; }
code { background: #f3f3f3; padding: 0 0.2em; overflow-wrap: anywhere; }
p, li { overflow-wrap: anywhere; }
dialog.zoom { padding: 0; border: none; max-width: 98vw; max-height: 98vh; background: #000; }
dialog.zoom img { display: block; max-width: 98vw; max-height: 98vh; cursor: zoom-out; }
figcaption a.full { white-space: nowrap; }
dialog.zoom::backdrop { background: rgba(0, 0, 0, 0.75); }
"""

SCRIPT = """
const zoom = document.getElementById('zoom');
document.querySelectorAll('a.zoom').forEach(a => a.addEventListener('click', event => {
  event.preventDefault();
  const img = a.querySelector('img');
  zoom.querySelector('img').src = img.src;
  zoom.querySelector('img').alt = img.alt;
  zoom.showModal();
}));
zoom.addEventListener('click', () => zoom.close());
"""


#: CSS px per inch a figure is shown at: a figure drawn at 200 dpi shows at half its pixels (2x).
DISPLAY_DPI = 100


@dataclass(frozen=True)
class Figure:
    """One PNG with its caption (plain text) and, optionally, a full-size file to link (e.g. an SVG)."""

    caption: str
    path: Path
    full: Path | None = None


@dataclass
class Document:
    """A report under construction: markdown parts and figure groups, in reading order."""

    title: str
    parts: list[str] = field(default_factory=list)
    groups: list[tuple[list[Figure], str]] = field(default_factory=list)

    def add(self, text: str) -> None:
        """Append markdown (a heading, a paragraph, a table); empty text adds nothing."""
        if text and text.strip():
            self.parts.append(text.strip("\n") + "\n")

    def figures(self, figures: list[Figure], single: bool = False, row: bool = False) -> None:
        """Append a group of figures: side by side in a grid that wraps, one per row at their display size
        (`single`), or all in one row at every width (`row`: e.g. an experiment's captures)."""
        if figures:
            self.parts.append(f"{_token(len(self.groups))}\n")
            self.groups.append((list(figures), "single" if single else "row" if row else ""))

    def markdown(self, base: Path) -> str:
        """The document as markdown, each figure an image link relative to `base`."""
        text = f"# {self.title}\n\n" + "\n".join(self.parts)
        for i, (figs, _) in enumerate(self.groups):
            links = "\n".join(f"![{f.caption.replace(']', ')')}]({_relative(f.path, base)})" for f in figs)
            text = text.replace(_token(i), links)
        return text

    def html(self, base: Path) -> str:
        """The document as one self-contained HTML page (figures inlined, links relative to `base`)."""
        md = markdown.Markdown(extensions=["tables", "fenced_code", "toc"])
        body = md.convert("\n".join(self.parts))
        body = body.replace("<table>", '<div class="scroll"><table>').replace("</table>", "</table></div>")
        body = body.replace(" ± ", " ±&nbsp;")           # "50.0 ± 1.5" wraps before the ±, never after it
        for i, (figs, kind) in enumerate(self.groups):
            block = "\n".join(_figure_html(f, base) for f in figs)
            cell = max(display_size(Path(f.path).read_bytes())[0] for f in figs)     # no wider than shown at 2x
            columns = f' style="--columns: {len(figs)}; --cell: {cell}px"' if kind == "row" else ""
            body = body.replace(f"<p>{_token(i)}</p>", f'<div class="figs {kind}"{columns}>\n{block}\n</div>')
        return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
                f"<meta name='viewport' content='width=device-width, initial-scale=1'>"
                f"<title>{html.escape(self.title)}</title><style>{STYLE}</style></head><body>\n"
                f"<h1>{html.escape(self.title)}</h1>\n{_toc(md.toc_tokens)}\n{body}\n"
                f"<dialog id='zoom' class='zoom'><img alt=''></dialog>\n<script>{SCRIPT}</script>\n</body></html>\n")

    def write(self, markdown_path: Path, html_path: Path) -> None:
        """Write the markdown and the HTML page; figures are linked relative to their folder."""
        base = Path(html_path).parent
        Path(markdown_path).write_text(self.markdown(base))
        Path(html_path).write_text(self.html(base))


def _token(i: int) -> str:
    return f"@@figure-group-{i}@@"


def _relative(path: Path, base: Path) -> str:
    return Path(os.path.relpath(Path(path), Path(base))).as_posix()


def _png_size(data: bytes) -> tuple[int, int]:
    """(width, height) [px] from a PNG's header."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    return struct.unpack(">II", data[16:24])


def _png_dpi(data: bytes) -> float:
    """The dots per inch of a PNG's pHYs chunk (metres as unit); `DISPLAY_DPI` without one."""
    at = 8
    while at + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        if kind == b"pHYs" and length == 9:
            x, _, unit = struct.unpack(">IIB", data[at + 8:at + 17])
            return x * 0.0254 if unit == 1 and x > 0 else DISPLAY_DPI
        if kind in (b"IDAT", b"IEND"):
            break
        at += 12 + length
    return DISPLAY_DPI


def display_size(data: bytes) -> tuple[int, int]:
    """(width, height) [CSS px] a PNG shows at: its size in inches (pHYs) at `DISPLAY_DPI`."""
    width, height = _png_size(data)
    scale = DISPLAY_DPI / _png_dpi(data)
    return round(width * scale), round(height * scale)


def _figure_html(fig: Figure, base: Path) -> str:
    data = Path(fig.path).read_bytes()
    width, height = display_size(data)
    caption = html.escape(fig.caption)
    src = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    full = ("" if fig.full is None else
            f' <a class="full" href="{html.escape(_relative(fig.full, base))}">full size ({Path(fig.full).suffix[1:].upper()})</a>')
    return (f'<figure><a class="zoom" href="{html.escape(_relative(fig.path, base))}" title="click for full size">'
            f'<img alt="{caption}" src="{src}" width="{width}" height="{height}"></a>'
            f"<figcaption>{caption}{full}</figcaption></figure>")


def _toc(tokens: list[dict]) -> str:
    """A nested list of links to the h2 (and their h3) headings."""
    def items(level_tokens, depth):
        if not level_tokens or depth > 2:
            return ""
        lis = "".join(f'<li><a href="#{t["id"]}">{t["name"]}</a>{items(t["children"], depth + 1)}</li>'
                      for t in level_tokens)
        return f"<ul>{lis}</ul>"
    return f'<nav class="toc"><strong>Contents</strong>{items(tokens, 1)}</nav>' if tokens else ""
