"""The report as a suspension engineer reads it: no markup, engineering units, labelled errors, words for headings.

Checked on an ISU's report (vane layout) and a road damper's (generic layout, its setting given
as markup), in HTML and in Markdown.
"""

from __future__ import annotations

import json
import re

import pytest

from isu_bench.cli import main
from isu_bench.identify.tables.writer import markdown_text, natural_key
from isu_bench.reports.quantities import shorten, unit_text

MARKUP_LEAKS = (":meth:", ":class:", ":func:", ":mod:", "``", "**")


@pytest.fixture(scope="module")
def reports(tiny_fits, tmp_path_factory):
    out = {}
    for layout, fit in tiny_fits.items():
        folder = tmp_path_factory.mktemp(f"report_{layout}")
        assert main(["report", str(fit), "--out", str(folder), "--quiet"]) == 0
        html = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", (folder / "index.html").read_text())
        out[layout] = {"html": html, "md": (folder / "report.md").read_text(), "fit": json.loads(fit.read_text())}
    return out


@pytest.mark.parametrize("layout", ["vane", "generic"])
@pytest.mark.parametrize("kind", ["html", "md"])
def test_no_markup_leaks_into_the_report(reports, layout, kind):
    """Nothing of a docstring's reStructuredText or of Markdown emphasis in our own text (the user's setting aside)."""
    import html as html_lib

    text = reports[layout][kind]
    if layout == "generic":  # the setting is the user's markup, shown as text: it is not ours
        setting = reports[layout]["fit"]["damper"]["groups"][0]["setting"]
        text = text.replace(html_lib.escape(setting, quote=False), "").replace(html_lib.escape(setting), "")
        text = text.replace(markdown_text(setting), "")
    for leak in MARKUP_LEAKS:
        assert leak not in text, leak


@pytest.mark.parametrize("layout", ["vane", "generic"])
def test_the_equivalent_damping_of_every_group_is_shown_in_n_s_per_m_with_its_relative_standard_error(reports, layout):
    r = reports[layout]
    for kind in ("html", "md"):
        assert "[N s/m]" in r[kind] and "relative standard error of c_eq [%]" in r["md"]
    for g in r["fit"]["damper"]["engineering"]["groups"]:
        c = g["equivalent_damping"]
        assert f"{c['value']:,.0f}" in r["html"] and f"{c['value']:,.0f}" in r["md"]
        assert f"{100 * c['relative_stderr']:.2g}" in r["html"]


def test_forces_are_in_kn_for_an_isu_and_in_n_for_a_road_damper_at_the_stated_speeds(reports):
    vane, generic = reports["vane"], reports["generic"]
    assert "force at 0.1 m/s [kN]" in vane["html"] and "force at 0.3 m/s [N]" in generic["html"]
    f = next(f for f in vane["fit"]["damper"]["engineering"]["groups"][0]["forces"] if f["speed_m_s"] == 0.1)
    assert f"{f['value'] / 1e3:+.3f}" in vane["html"]  # 0.1 m/s compression, kN with three decimals
    g = next(f for f in generic["fit"]["damper"]["engineering"]["groups"][0]["forces"] if f["speed_m_s"] == 0.3)
    assert f"{g['value']:+,.0f}" in generic["html"]


def test_raw_si_parameters_sit_beside_with_their_relative_standard_error_and_mu_p_is_dimensionless(reports):
    html = reports["vane"]["html"]
    table = html[html.index('id="damper-parameters"'):]
    table = table[: table.index("</table>")]
    assert "relative standard error [%]" in table and "value (SI)" in table
    mu_p = reports["vane"]["fit"]["parameters"]["mu_p"]
    row = next(r for r in table.split("<tr>") if "<td class=\"text\">mu_p</td>" in r)
    assert "dimensionless" in row and f"{100 * mu_p['relative_stderr']:.2g}" in row
    assert ">1</td>" not in row


def test_headings_are_words_and_groups_name_their_setting_and_temperature(reports):
    html, md = reports["generic"]["html"], reports["generic"]["md"]
    for key in ("temperature_measured_C", "C_LS_c_stderr", ">r2<", "| r2 |"):
        assert key not in html and key not in md
    groups = html[html.index("<h3>Groups</h3>"):]
    row = groups[groups.index("<tr><td"):groups.index("</tr>", groups.index("<tr><td"))]
    cells = re.findall(r"<td[^>]*>(.*?)</td>", row)
    assert cells[1] and cells[2]  # setting and temperature bin filled in


def test_the_setting_given_as_markup_is_text_in_both_formats(reports):
    markup = reports["generic"]["fit"]["damper"]["groups"][0]["setting"]
    assert "<script>" in markup and "|" in markup and "**" in markup
    html, md = reports["generic"]["html"], reports["generic"]["md"]
    assert "<script>" not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<script>" not in md and "&lt;script&gt;alert(1)&lt;/script&gt;" in md
    assert "[link](http://" not in md and "\\[link\\]" in md  # neither a link nor a bare URL
    escaped = markdown_text(markup)
    assert escaped in md
    assert re.search(r"(?<!\\)\|", escaped) is None  # no pipe left to split a table cell


def test_markdown_text_escapes_what_viewers_render():
    assert markdown_text("<b>x</b>") == "&lt;b&gt;x&lt;/b&gt;"
    assert markdown_text("a | b") == "a \\| b"
    assert markdown_text("**x** _y_ `z`") == "\\*\\*x\\*\\* \\_y\\_ \\`z\\`"
    assert markdown_text("[a](b) ![c](d)") == "\\[a\\](b) \\!\\[c\\](d)"
    assert markdown_text("# h\nnext") == "\\# h next"
    assert markdown_text("see https://x.org or www.x.org") == "see https&#58;//x.org or www&#46;x.org"


def test_settings_sort_as_numbers_and_a_shortened_list_says_how_many_more():
    labels = ["1A", "10A", "0.75A", "0A", "2A", "soft", "hard"]
    assert sorted(labels, key=natural_key) == ["0A", "0.75A", "1A", "2A", "10A", "hard", "soft"]
    assert shorten(["0A", "0.75A", "1A", "2A", "10A", "20A"]) == "0A, 0.75A, 1A, 2A and 2 more"
    assert shorten(["a", "b"]) == "a, b"


def test_units_read_as_units():
    assert unit_text("1") == "dimensionless" and unit_text("m^3/(s Pa)") == "m³/(s Pa)" and unit_text("N s/m") == "N s/m"


def test_the_warnings_box_is_neutral_when_there_are_none(tiny_fits, tmp_path, monkeypatch):
    from isu_bench.reports import figures

    monkeypatch.setattr(figures, "save", lambda fig, path: b"")  # the box is the point here, not the figures
    doc = json.loads(tiny_fits["generic"].read_text())
    classes = {}
    for name, warnings in (("none", []), ("one", ["the solver stopped early"])):
        fit = tiny_fits["generic"].parent / f"fit.{name}.json"
        fit.write_text(json.dumps({**doc, "warnings": warnings}))
        assert main(["report", str(fit), "--out", str(tmp_path / name), "--quiet"]) == 0
        html = (tmp_path / name / "index.html").read_text()
        classes[name] = re.search(r'<div class="(warnings[^"]*)">\s*<strong>Warnings</strong>', html).group(1)
    assert classes == {"none": "warnings clear", "one": "warnings"}
