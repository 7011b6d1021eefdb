"""Self-contained HTML reports: headings, text, tables and matplotlib figures inlined as
PNG, one file that opens offline."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

from workcell.files import write_atomically

__all__ = ["HtmlReport", "Html", "new_figure"]

_CONTENTS = "<!--lfd-contents-->"  # where :meth:`HtmlReport.contents` puts the list
_STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; font-size: 0.92em; }
th { background: #f2f2f2; } .fail { color: #b00020; font-weight: bold; } .pass { color: #1b7f2a; font-weight: bold; }
figure { margin: 0.8em 0; } figcaption { font-size: 0.9em; color: #555; }
img { max-width: 100%; }
table.facts th { width: 11em; background: #f7f7f7; } p.links a { margin-right: 0.2em; }
nav.contents { background: #f7f7f7; border: 1px solid #ddd; padding: 0.4em 1em; margin: 0.8em 0; }
nav.contents ol { margin: 0.3em 0; padding-left: 1.4em; } nav.contents li { margin: 0.15em 0; }
nav.contents ul { margin: 0.1em 0; padding-left: 1.4em; font-size: 0.92em; }
"""


def figure_png(fig) -> bytes:
    """A matplotlib figure laid out and rendered as PNG (90 dpi), then closed: laid out by
    matplotlib's ``tight_layout`` unless :func:`new_figure` gave it fixed margins."""
    import matplotlib.pyplot as plt  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    buffer = io.BytesIO()
    if not getattr(fig, "has_fixed_margins", False):
        fig.tight_layout()
    fig.savefig(buffer, format="png", dpi=90)
    plt.close(fig)
    return buffer.getvalue()


def new_figure(rows: int = 1, columns: int = 1, size=(10, 4), *, margins: dict | None = None, **kwargs):
    """A matplotlib (figure, axes) on the non-interactive backend. ``margins``
    (``Figure.subplots_adjust``'s keywords) fixes its layout, which :func:`figure_png`
    then keeps: half the time of ``tight_layout``, for a figure drawn in every report."""
    import matplotlib  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    fig, axes = plt.subplots(rows, columns, figsize=size, **kwargs)
    if margins is not None:
        fig.subplots_adjust(**margins)
        fig.has_fixed_margins = True
    return fig, axes


class Html(str):
    """A table cell that is HTML already (:meth:`HtmlReport.link`, :meth:`HtmlReport.code`)."""


class HtmlReport:
    """Collects a report's parts in order; :meth:`write` saves the page."""

    @staticmethod
    def link(href: str, label: str) -> Html:
        """A table cell linking to ``href`` (relative to the page)."""
        return Html(f'<a href="{html.escape(href)}">{html.escape(label)}</a>')

    @staticmethod
    def code(text: str) -> Html:
        """A table cell of code (a command to copy)."""
        return Html(f"<code>{html.escape(text)}</code>")

    def __init__(self, title: str):
        self.title = title
        self._parts: list[str] = [f"<h1>{html.escape(title)}</h1>"]
        self._sections: list[tuple[str, str, int]] = []  # (anchor, text, level) of each heading with an anchor

    def heading(self, text: str, anchor: str | None = None, level: int = 2) -> None:
        """A section heading (``level`` 2, or 3 for a part of a section); ``anchor`` gives it
        an id to link to, and a place in the :meth:`contents`."""
        attribute = f' id="{html.escape(anchor)}"' if anchor else ""
        self._parts.append(f"<h{level}{attribute}>{html.escape(text)}</h{level}>")
        if anchor:
            self._sections.append((anchor, text, level))

    def contents(self) -> None:
        """Here, a list of links to every heading with an anchor (those made before and
        after this call), a section's parts indented under it."""
        self._parts.append(_CONTENTS)

    def _contents_html(self) -> str:
        items: list[str] = []  # each section's link, and its parts' links under it
        parts: list[str] = []
        for anchor, text, level in self._sections + [("", "", 2)]:
            if level <= 2 and items:
                items[-1] += f"<ul>{''.join(parts)}</ul>" if parts else ""
                parts = []
            link = f'<a href="#{html.escape(anchor)}">{html.escape(text)}</a>'
            if not anchor:
                break
            if level <= 2 or not items:
                items.append(link)
            else:
                parts.append(f"<li>{link}</li>")
        body = "".join(f"<li>{item}</li>" for item in items)
        return f'<nav class="contents" id="contents"><b>Contents</b><ol>{body}</ol></nav>'

    def facts(self, rows: list, anchor: str | None = None) -> None:
        """A block of (label, value) lines, the values as text (or ``(text, css class)``)."""
        cells = []
        for label, value in rows:
            text, css = value if isinstance(value, tuple) else (value, None)
            attribute = f' class="{css}"' if css else ""
            cells.append(f"<tr><th>{html.escape(str(label))}</th><td{attribute}>{html.escape(str(text))}</td></tr>")
        attribute = f' id="{html.escape(anchor)}"' if anchor else ""
        self._parts.append(f'<table class="facts"{attribute}>{"".join(cells)}</table>')

    def links(self, links: list) -> None:
        """A line of links: (label, href relative to the page) each."""
        items = " &middot; ".join(f'<a href="{html.escape(href)}">{html.escape(label)}</a>' for label, href in links)
        self._parts.append(f'<p class="links">{items}</p>')

    def text(self, text: str, css_class: str | None = None) -> None:
        attribute = f' class="{css_class}"' if css_class else ""
        self._parts.append(f"<p{attribute}>{html.escape(text)}</p>")

    def table(self, header: list, rows: list) -> None:
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
        body = "".join("<tr>" + "".join(f"<td>{v if isinstance(v, Html) else html.escape(str(v))}</td>"
                                        for v in row) + "</tr>" for row in rows)
        self._parts.append(f"<table><tr>{head}</tr>{body}</table>")

    def figure(self, fig, caption: str = "") -> None:
        """Inline a matplotlib figure as PNG and close it."""
        self.image(figure_png(fig), caption)

    def image(self, png: bytes, caption: str = "") -> None:
        """Inline a PNG image (:func:`figure_png`)."""
        data = base64.b64encode(png).decode("ascii")
        caption_html = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
        self._parts.append(f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
                           f"{caption_html}</figure>")

    def body(self, title: bool = True) -> str:
        """The report's HTML body (without the title heading when ``title`` is false)."""
        parts = [self._contents_html() if part == _CONTENTS else part for part in self._parts]
        return "\n".join(parts if title else parts[1:])

    def write(self, path: str | Path) -> Path:
        return write_atomically(path, f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>"
                                f"{html.escape(self.title)}</title><style>{_STYLE}</style></head><body>\n"
                                f"{self.body()}\n</body></html>\n")
