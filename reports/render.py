"""Render the report's context with jinja2: HTML (autoescaped, self-contained) and Markdown."""

from __future__ import annotations

import math

from jinja2 import Environment, PackageLoader, StrictUndefined


def _num(x, fmt="{:.4g}"):
    if x is None or (isinstance(x, float) and (math.isnan(x) or math.isinf(x))):
        return ""
    if isinstance(x, (int, float)):
        return fmt.format(x)
    return str(x)


def _md(text) -> str:
    """Text safe inside Markdown: HTML and table syntax are shown, not interpreted."""
    s = "" if text is None else str(text)
    for a, b in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ("|", "\\|"), ("`", "\\`")):
        s = s.replace(a, b)
    return s.replace("\n", " ")


def _environment(autoescape: bool) -> Environment:
    env = Environment(
        loader=PackageLoader("isu_bench.reports", "templates"),
        autoescape=autoescape,
        undefined=StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["num"] = _num
    env.filters["md"] = _md
    return env


def render_html(context: dict, template: str = "report") -> str:
    """``report`` (an ISU's identification) or ``damper`` (a generic damper model's) as HTML."""
    return _environment(True).get_template(f"{template}.html.j2").render(**context)


def render_markdown(context: dict, template: str = "report") -> str:
    return _environment(False).get_template(f"{template}.md.j2").render(**context)
