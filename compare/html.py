"""A one-page, self-contained HTML report: the summary's markdown plus embedded figures."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import markdown

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; }
figure img { max-width: 520px; }
figcaption { font-size: 0.85em; color: #555; }
code { background: #f3f3f3; padding: 0 0.2em; }
"""


def write_html(path: Path, title: str, body_markdown: str, figures: list[tuple[str, Path]]) -> None:
    """Write `path`: the markdown rendered (tables included) and each PNG inlined as base64."""
    body = markdown.markdown(body_markdown, extensions=["tables", "fenced_code"])
    figs = []
    for caption, png in figures:
        data = base64.b64encode(Path(png).read_bytes()).decode("ascii")
        figs.append(f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    page = (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{STYLE}</style></head><body>\n{body}\n<h2>Figures</h2>\n" + "\n".join(figs)
            + "\n</body></html>\n")
    path.write_text(page)
