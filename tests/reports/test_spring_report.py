"""``isu report`` on a spring fit: the Fig. 22 loops against the model, m against frequency, the stiffness table."""

import base64
import json
import re

import pytest

from isu_bench.cli import main


@pytest.fixture(scope="module")
def spring_report(tmp_path_factory):
    """Stiffness runs at 7.1 and 9.5 MPa x the four frequencies (the fade-in and one cycle at 200 Hz), fitted, reported."""
    root = tmp_path_factory.mktemp("spring_report")
    runs, fit, out = root / "runs", root / "fit.json", root / "report"
    assert main(["rig", "simulate", "--program", "stiffness", "--out", str(runs), "--precharge-main-mpa", "7.1", "--precharge-main-mpa", "9.5",
                 "--cycles", "3", "--rate-hz", "200"]) == 0
    assert main(["identify", "fit", str(runs), "--out", str(fit), "--quiet"]) == 0
    assert main(["report", str(fit), "--run", str(runs), "--out", str(out), "--quiet"]) == 0
    return {"out": out, "fit": json.loads(fit.read_text())}


def test_the_spring_section_is_filled_from_fit_json(spring_report):
    html = (spring_report["out"] / "index.html").read_text()
    fit = spring_report["fit"]
    assert '<section id="spring">' in html and '<table id="stiffness">' in html and '<table id="spring_parameters">' in html
    for name in ("V_gas_main", "gamma", "tau"):
        assert f"{fit['parameters'][name]['value']:.6g}" in html
    rows = fit["spring"]["table"]
    assert len(rows) == 8 and all(f"{r['stiffness_static_N_mm']:.3f}" in html for r in rows)
    joins = [c for c in fit["spring"]["conditions"] if c["transition"]["identifiable"]]
    assert {c["precharge_main_MPa"] for c in joins} == {9.5}
    assert html.count("beyond the stroke</span>") == 4  # the 7.1 MPa rows: no transition is shown
    assert f"{fit['spring']['statistics']['nrmse_pct']:.2f} %" in html  # the summary tile


def test_the_spring_figures_are_drawn_and_embedded(spring_report):
    out = spring_report["out"]
    for name in ("stiffness", "polytropic", "spring_stiffness"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
    html = (out / "index.html").read_text()
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(images) == 3 and all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)
    assert not (out / "figures" / "valve.png").exists()  # a spring-only fit draws no valve characteristic


def test_the_markdown_report_holds_the_stiffness_table(spring_report):
    md = (spring_report["out"] / "report.md").read_text()
    assert "## Stiffness table" in md and "## The identified spring" in md
    assert "figures/polytropic.png" in md and "figures/stiffness.png" in md
