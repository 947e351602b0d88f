"""Rendering the report (its last part): blocks -> report.md, and report.md -> report.html.

A section of the report is a list of blocks: ``Text`` (Markdown), ``Table`` (a header and
rows of already formatted cells), ``Figure`` (its files and the caption printed under it) and
``Skipped`` (what is missing and the command that makes it). ``markdown`` joins them into one
Markdown document; ``html`` renders that same document with markdown-it-py (CommonMark with
tables), embedding each figure's PNG as a data URI so that report.html is self-contained.
"""

from __future__ import annotations

import base64
import html as _html
import math
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Text:
    md: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    align: str = ""  # one of l / r per column ("" : first left, the rest right)
    caption: str = ""


@dataclass
class Figure:
    number: str           # "3.6", "R.1"
    title: str
    paths: list[Path]
    caption: str          # what the figure shows, from the run (under the figure)
    thesis: str = ""      # the thesis' own caption

    @property
    def png(self) -> Path | None:
        return next((p for p in self.paths if p.suffix == ".png"), None)


@dataclass(frozen=True)
class Drawing:
    """A figure's drawing function, named by its module (``figures``, ``figures_gait``) and
    its name: the report's own process hands it to the figure processes (``Context.draw``)
    without importing matplotlib, about 0.4 s of CPU it would spend beside the streaming
    store; the process that draws imports the module."""

    module: str
    name: str

    def __call__(self, *args):
        from importlib import import_module

        return getattr(import_module(f"tslip.{self.module}"), self.name)(*args)


def copy_figure(source: Path, stem: Path) -> list[Path]:
    """A figure another command drew (``source``: its stem) copied to ``stem``: its PNG and
    PDF, those of them that exist; returns the copies' paths."""
    import shutil

    paths = []
    for suffix in (".png", ".pdf"):
        if Path(source).with_suffix(suffix).is_file():
            paths.append(Path(stem).with_suffix(suffix))
            shutil.copyfile(Path(source).with_suffix(suffix), paths[-1])
    return paths


@dataclass
class Skipped:
    title: str
    why: str


@dataclass
class Section:
    """One rendered section: a heading and its blocks."""

    title: str
    blocks: list = field(default_factory=list)


def num(v, fmt: str = ".2f", missing: str = "—") -> str:
    """A number for a table cell; NaN and None print as ``missing``."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return missing
    return format(v, fmt)


def signed(v, fmt: str = ".2f") -> str:
    """A difference with its sign always shown (U+2212 for minus)."""
    s = num(v, "+" + fmt)
    return s.replace("-", "−")


def count(v) -> str:
    return "—" if v is None else f"{int(v):,}"


def article(number) -> str:
    """"a" or "an" before a number read aloud ("an 80 kg body", "an 11 m drop", "a 70 kg")."""
    digits = f"{number:g}".lstrip("-").split(".")[0]
    group = len(digits) % 3 or 3  # the leading group is what is said first (11 in 11,000)
    return "an" if digits.startswith("8") or digits[:group] in ("11", "18") else "a"


def from_stride(first, what: str) -> str:
    """``<what> from stride <first>``, or ``never <what>`` where no stride was (None)."""
    return f"never {what}" if first is None else f"{what} from stride {first}"


def percent(part, whole, fmt: str = ".1f") -> str:
    return "—" if not whole else f"{100.0 * part / whole:{fmt}} %"


def table_md(t: Table) -> list[str]:
    align = t.align or ("l" + "r" * (len(t.header) - 1))
    rule = ["---:" if a == "r" else ":---:" if a == "c" else "---" for a in align]
    lines = ["| " + " | ".join(t.header) + " |", "|" + "|".join(rule) + "|"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |"
              for row in t.rows]
    if t.caption:
        lines += ["", t.caption]
    return lines


def block_md(b) -> list[str]:
    if isinstance(b, Text):
        return [b.md.strip()]
    if isinstance(b, Table):
        return table_md(b)
    if isinstance(b, Figure):
        png = b.png
        lines = [f"### Figure {b.number}: {b.title}", ""]
        if png is not None:
            lines += [f"![Figure {b.number}]({png.name})", ""]
        files = ", ".join(f"[{p.name}]({p.name})" for p in b.paths)
        lines += [f"*Figure {b.number}.* {b.caption} ({files})"]
        if b.thesis:
            lines += ["", f"*Thesis, Fig. {b.number}:* {b.thesis}"]
        return lines
    if isinstance(b, Skipped):
        return [f"**{b.title}**: skipped: {b.why}"]
    raise TypeError(type(b))


def markdown(title: str, preamble: list, sections: list[Section]) -> str:
    """The whole report as Markdown: a title, preamble blocks, a contents list, sections."""
    lines = [f"# {title}", ""]
    for b in preamble:
        lines += [*block_md(b), ""]
    lines += ["## Contents", ""]
    lines += [f"{k}. [{s.title}](#{anchor(s.title)})" for k, s in enumerate(sections, 1)]
    lines.append("")
    for s in sections:
        lines += [f"## {s.title}", ""]
        for b in s.blocks:
            lines += [*block_md(b), ""]
    return "\n".join(lines).rstrip() + "\n"


def anchor(title: str) -> str:
    """The id markdown renderers (and ``html`` below) give a heading."""
    keep = "".join(c for c in title.lower() if c.isalnum() or c in " -_")
    return "-".join(keep.split())


STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
         "padding:2px 8px}th{background:#f2f2f2}img{max-width:100%}"
         "em{color:#333}.banner{background:#fee;border:1px solid #c00;padding:0.5em}")


def html(md_text: str, image_dir: Path, title: str = "tslip report") -> str:
    """``md_text`` rendered by markdown-it-py, with images from ``image_dir`` embedded."""
    from markdown_it import MarkdownIt

    parser = MarkdownIt("commonmark", {"html": False}).enable("table")

    def image(self, tokens, idx, options, env):
        token = tokens[idx]
        src = token.attrGet("src") or ""
        path = Path(image_dir) / src
        alt = _html.escape(token.content or "", quote=True)
        if path.is_file() and path.suffix == ".png":
            data = base64.b64encode(path.read_bytes()).decode()
            return f'<img alt="{alt}" src="data:image/png;base64,{data}">'
        return f'<img alt="{alt}" src="{_html.escape(src, quote=True)}">'

    def heading_open(self, tokens, idx, options, env):
        inline = tokens[idx + 1]
        return f'<{tokens[idx].tag} id="{anchor(inline.content)}">'

    parser.add_render_rule("image", image)
    parser.add_render_rule("heading_open", heading_open)
    body = parser.render(md_text)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{_html.escape(title)}"
            f"</title><style>{STYLE}</style></head><body>\n{body}</body></html>\n")
