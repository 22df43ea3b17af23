"""``isu report``: every section filled from the data, HTML escaped, nothing half-written, bad input exit 2."""

import base64
import json
import re
import shutil

import pytest

from isu_bench.cli import main
from isu_bench.reports.build import build_report


@pytest.fixture(scope="module")
def report(small_fit):
    out = small_fit["root"] / "report"
    assert main(["report", str(small_fit["fit"]), "--run", str(small_fit["runs"]), "--out", str(out), "--quiet"]) == 0
    return out


def test_html_is_self_contained_with_every_section(report):
    html = (report / "index.html").read_text()
    for section in ("summary", "tables", "cards", "curves", "residuals", "consistency", "quality", "provenance"):
        assert f'<section id="{section}">' in html
    for table in ("table3", "table4", "table9"):
        assert f'<table id="{table}">' in html
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(images) >= 7
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)
    assert not re.search(r'src="(?!data:)', html)  # nothing loaded from elsewhere
    for name in ("cards", "cards_model", "force_velocity", "valve", "parameters", "residuals", "correlation"):
        assert (report / "figures" / f"{name}.png").stat().st_size > 10_000


def test_numbers_in_the_report_come_from_fit_json(report, small_fit):
    html = (report / "index.html").read_text()
    fit = small_fit["data"]
    c_w = fit["parameters"]["c_w[30C]"]["value"]
    assert f"{c_w:.5g}" in html
    assert f"{fit['damper']['statistics']['nrmse_pct']:.2f} %" in html
    md = (report / "report.md").read_text()
    assert "# Table 9" in md or "## Table 9" in md
    assert "![" in md and "figures/cards.png" in md


def test_markup_in_file_names_renders_as_text(tmp_path, small_fit):
    runs = tmp_path / "runs"
    shutil.copytree(small_fit["runs"], runs)
    victim = next(runs.glob("damping_*.csv"))
    evil = runs / "<img src=x onerror=alert(1)>.csv"  # a file name cannot hold the / of </script>
    victim.rename(evil)
    victim.with_suffix(".json").rename(evil.with_suffix(".json"))
    camp = json.loads((runs / "campaign.json").read_text())
    for r in camp["runs"]:
        if r["csv"] == victim.name:
            r["csv"], r["sidecar"], r["stem"] = evil.name, evil.with_suffix(".json").name, evil.stem
    (runs / "campaign.json").write_text(json.dumps(camp))
    rep = build_report(small_fit["fit"], tmp_path / "rep", runs=[runs])
    html = rep.html.read_text()
    assert "<img src=x onerror=alert(1)>" not in html
    assert "&lt;img src=x onerror=alert(1)&gt;.csv" in html
    assert "<img src=x onerror=alert(1)>" not in rep.markdown.read_text()


@pytest.mark.parametrize("content, message", [
    (None, "no such file"),
    ("{not json", "not valid JSON"),
    ('{"schema": "something-else"}', "not an isu-bench fit file"),
    ('{"schema": "isu-bench-fit", "schema_version": 3}', 'missing key "created"'),
    ('{"schema": "isu-bench-fit", "schema_version": 2}', "schema_version 2; this version reads 3"),
])
def test_bad_fit_file_is_exit_2_and_writes_nothing(tmp_path, capsys, content, message):
    fit = tmp_path / "fit.json"
    if content is not None:
        fit.write_text(content)
    assert main(["report", str(fit), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_fit_of_a_benchs_own_csvs_is_reported_from_fit_json(tmp_path, small_fit):
    """Files fitted through --column are not in the run format: the report draws them from fit.json."""
    import pandas as pd

    files, currents = [], []
    for i in ("0.00", "0.80", "1.20"):
        df = pd.read_csv(small_fit["runs"] / f"damping_T080C_I{i}A_F0.955Hz.csv")
        path = tmp_path / f"export {i}.csv"
        pd.DataFrame({"Zeit [s]": df.time_s, "Force (N)": df.force_kN * 1e3, "stroke_mm": df.stroke_mm,
                      "temperature_C": df.temperature_C}).to_csv(path, index=False)
        files.append(str(path))
        currents += ["--current-a", i]
    fit = tmp_path / "fit.json"
    assert main(["identify", "fit", *files, "--unit", "yang2016", "--column", "time_s=Zeit [s]", "--column",
                 "force_kN=Force (N)", *currents, "--frequency-hz", "0.955", "--out", str(fit), "--quiet"]) == 0
    report = build_report(fit, tmp_path / "rep")
    html = report.html.read_text()
    assert '<table id="table9">' in html and (tmp_path / "rep" / "figures" / "cards_model.png").exists()
    assert sum("is not drawn from its file" in w for w in report.warnings) == 3
