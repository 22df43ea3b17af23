"""Render the report's context with jinja2: HTML (autoescaped, self-contained) and Markdown (every value escaped).

In the Markdown template every value an expression prints is escaped for Markdown viewers
(:func:`isu_bench.identify.tables.writer.markdown_text`: HTML, emphasis, code, links, table
pipes), as autoescaping does for HTML; what is already Markdown (the tables' own Markdown, a
macro's table) is marked with the ``raw`` filter.
"""

from __future__ import annotations

import functools
import math

from jinja2 import Environment, PackageLoader, StrictUndefined
from markupsafe import Markup

from isu_bench.identify.tables.writer import markdown_text
from isu_bench.reports.quantities import unit_text


def _num(x, fmt="{:.4g}"):
    if x is None or isinstance(x, bool) or (isinstance(x, float) and (math.isnan(x) or math.isinf(x))):
        return ""
    if isinstance(x, (int, float)):
        try:
            return fmt.format(x)
        except (ValueError, OverflowError):  # a format for floats given an integer too large for one
            return f"{x:.4g}" if abs(x) < 1e300 else str(x)
    return str(x)


def _md(text) -> Markup:
    """Text shown, not rendered, by a Markdown viewer."""
    return Markup(markdown_text(text))


def _md_finalize(value):
    return value if isinstance(value, Markup) else markdown_text(value)


@functools.lru_cache(maxsize=2)  # templates are compiled once per process, not once per report
def _environment(autoescape: bool) -> Environment:
    env = Environment(
        loader=PackageLoader("isu_bench.reports", "templates"),
        autoescape=autoescape,
        undefined=StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        **({} if autoescape else {"finalize": _md_finalize}),
    )
    env.filters["num"] = _num
    env.filters["md"] = _md
    env.filters["raw"] = Markup
    env.filters["unit"] = unit_text
    return env


def render_html(context: dict, template: str = "report") -> str:
    """``report`` (an ISU's identification) or ``damper`` (a generic damper model's) as HTML."""
    return _environment(True).get_template(f"{template}.html.j2").render(**context)


def render_markdown(context: dict, template: str = "report") -> str:
    return _environment(False).get_template(f"{template}.md.j2").render(**context)
