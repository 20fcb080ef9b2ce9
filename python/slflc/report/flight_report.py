"""A report written twice from one outline: Markdown (DIR/report.md) and self-contained HTML
(DIR/report.html, every figure embedded)."""

from __future__ import annotations

import base64
import html
from pathlib import Path
from slflc.core.storage import write_text


class Report:
    """An outline of headings, paragraphs, bullets, tables and figures, written as Markdown and
    as self-contained HTML.

    Parameters
    ----------
    title : str
        The report's first heading and the HTML page's title.

    Notes
    -----
    Text may hold `code` spans in backquotes. Table cells: None prints as '-', floats with
    four decimals.
    """

    def __init__(self, title: str):
        self.title = title
        self.blocks: list[tuple] = []

    def heading(self, text: str, level: int = 2) -> None:
        """Add a heading.

        Parameters
        ----------
        text : str
        level : int
            1 is the title's; sections are 2.
        """
        self.blocks.append(("heading", level, text))

    def paragraph(self, text: str) -> None:
        """Add a paragraph.

        Parameters
        ----------
        text : str
        """
        self.blocks.append(("paragraph", text))

    def bullets(self, items: list[str]) -> None:
        """Add a bulleted list.

        Parameters
        ----------
        items : list of str
            One string an item.
        """
        self.blocks.append(("bullets", items))

    def table(self, header: list[str], rows: list[list]) -> None:
        """Add a table.

        Parameters
        ----------
        header : list of str
            The column names.
        rows : list of list
            The rows, as many cells each as ``header`` has names.
        """
        self.blocks.append(("table", header, rows))

    def figures(self, paths: list[Path], caption: str = "") -> None:
        """Add PNG figures side by side, with an optional caption.

        Parameters
        ----------
        paths : list of pathlib.Path
            The images; they are read when the HTML is written.
        caption : str
            Printed under them; none when empty.
        """
        self.blocks.append(("figures", [Path(p) for p in paths], caption))

    # ---- writers -----------------------------------------------------------------------------
    def markdown(self, base: Path) -> str:
        """The report as Markdown.

        Parameters
        ----------
        base : pathlib.Path
            The folder the Markdown file will be in; figures are linked relative to it.

        Returns
        -------
        str

        Raises
        ------
        ValueError
            When a figure is not under ``base``.
        """
        out = [f"# {self.title}", ""]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                out += ["#" * block[1] + " " + block[2], ""]
            elif kind == "paragraph":
                out += [block[1], ""]
            elif kind == "bullets":
                out += [f"- {item}" for item in block[1]] + [""]
            elif kind == "table":
                header, rows = block[1], block[2]
                out.append("| " + " | ".join(header) + " |")
                out.append("|" + "---|" * len(header))
                out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
                out.append("")
            elif kind == "figures":
                for p in block[1]:
                    out.append(f"![{p.stem}]({p.relative_to(base).as_posix()})")
                if block[2]:
                    out += ["", f"*{block[2]}*"]
                out.append("")
        return "\n".join(out)

    def html(self) -> str:
        """The report as one HTML page with every figure embedded (base64 PNG).

        Returns
        -------
        str

        Raises
        ------
        OSError
            When a figure cannot be read.
        """
        body = [f"<h1>{html.escape(self.title)}</h1>"]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                body.append(f"<h{block[1]}>{html.escape(block[2])}</h{block[1]}>")
            elif kind == "paragraph":
                body.append(f"<p>{_inline(block[1])}</p>")
            elif kind == "bullets":
                body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in block[1]) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{html.escape(str(h))}</th>" for h in block[1])
                rows = "".join(
                    "<tr>" + "".join(f"<td>{html.escape(_cell(c))}</td>" for c in row) + "</tr>"
                    for row in block[2]
                )
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif kind == "figures":
                imgs = "".join(
                    f'<img alt="{html.escape(p.stem)}" src="data:image/png;base64,'
                    f'{base64.b64encode(p.read_bytes()).decode()}">'
                    for p in block[1]
                )
                caption = f"<figcaption>{_inline(block[2])}</figcaption>" if block[2] else ""
                body.append(f"<figure>{imgs}{caption}</figure>")
        style = (
            "body{font-family:system-ui,sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;"
            "color:#222;line-height:1.45}table{border-collapse:collapse;margin:1em 0}"
            "td,th{border:1px solid #ccc;padding:.3em .6em;text-align:right}th{background:#f3f3f3}"
            "td:first-child,th:first-child{text-align:left}figure{margin:1em 0}"
            "figure img{max-width:49%;margin:.2em}figcaption{font-style:italic;color:#555}"
            "code{background:#f3f3f3;padding:0 .2em}"
        )
        return (
            "<!DOCTYPE html><html><head><meta charset='utf-8'>"
            f"<title>{html.escape(self.title)}</title><style>{style}</style></head><body>"
            + "\n".join(body)
            + "</body></html>"
        )

    def write(self, out_dir: Path) -> tuple[Path, Path]:
        """Write DIR/report.md and DIR/report.html.

        Parameters
        ----------
        out_dir : pathlib.Path
            An existing folder that holds the figures.

        Returns
        -------
        tuple of pathlib.Path
            The Markdown and the HTML file.

        Raises
        ------
        OSError, ValueError
            As :meth:`html` and :meth:`markdown`, or when a file cannot be written.
        """
        out_dir = Path(out_dir)
        md, page = out_dir / "report.md", out_dir / "report.html"
        write_text(md, self.markdown(out_dir))
        write_text(page, self.html())
        return md, page


def _cell(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4f}"
    return str(value)


def _inline(text: str) -> str:
    """Escape, then render `code` spans."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
