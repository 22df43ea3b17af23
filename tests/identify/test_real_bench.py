"""A conventional damper dyno's own CSVs, made by a model family isu-bench does not fit (tests/fixtures/dyno.py).

The files carry what a real bench's export carries: 300 Hz millisecond date-time stamps, force in
newtons, an absolute potentiometer 12.7-50 mm recorded extension positive, the force's sign other
in folder ``b`` than in ``a``, a motor ramp-up and coast-down, a noisy IR thermometer with spikes,
one file heated from 27 to 70 C, a gas force, and a production damper's asymmetric digressive
table behind a series compliance with a parallel stiffness. From the raw files, with --column,
--flip and --setting only, the tool must find the truth or refuse clearly.
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from isu_bench.identify.io.fitfile import read_fit
from isu_bench.identify.models import registry

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dyno  # noqa: E402  (tests/fixtures/dyno.py: the fixture's own model family)
from refusals import cli_refusal  # noqa: E402  (tests/fixtures/refusals.py)

TABLE_SPEEDS = [v for v in dyno.TABLE_V if abs(v) >= 0.04]


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """Two folders of one bench (see tests/fixtures/dyno.py)."""
    root = tmp_path_factory.mktemp("dyno")
    return root, dyno.campaign(root)


def flips(root):
    """What the bench needs: its stroke is extension positive, and folder b's force tension positive."""
    return ("--flip", "stroke", "--flip", f"force={root / 'b'}")


@pytest.fixture(scope="module")
def auto_fit(bench, cli):
    root, files = bench
    assert cli("identify", "fit", root / "a", root / "b", *dyno.COLUMNS, *flips(root), "--name", "front damper", "--out",
               root / "fit.json", "--quiet") == 0
    return read_fit(root / "fit.json")


def _law_force(fit, model: str, group_label: str, v: float) -> float:
    """The fitted model's force-velocity curve (its law and its friction) at one velocity [N]."""
    module = sys.modules[registry.MODULES[model][1]]
    params = fit["parameters"]
    suffix = f"[{group_label}]" if group_label else ""
    direction = "c" if v > 0 else "r"
    p = {s.symbol: params[f"{s.symbol}_{direction}{suffix}"]["value"] for s in module.LAW.parameters}
    u = abs(v)
    law = module.LAW.force(u, p)
    friction = params[f"F_c{suffix}"]["value"] * math.tanh(v / fit["damper"]["friction"]["smoothing_speed_m_s"])
    return (law if v > 0 else -law) + friction


def test_auto_keeps_a_generic_model_whose_curve_is_the_truth_within_3_percent(auto_fit, bench):
    _, files = bench
    assert auto_fit["context"] == {"kind": "damper", "paper": False, "name": "front damper"}
    assert auto_fit["unit"] is None and auto_fit["method"]["spring_source"] == "none"
    names = {m["name"]: m for m in auto_fit["models"]}
    assert set(names) == {"piecewise", "digressive"}
    kept = auto_fit["damper"]["model"]
    assert names[kept]["chosen"] and names[kept]["bic"] == min(m["bic"] for m in names.values())
    # the group of the five files held near 27 C (with the heated file's first cycles) spans every table speed
    # from 0.04 to 0.41 m/s
    group = max(auto_fit["damper"]["groups"], key=lambda g: len(g["runs"]))
    assert {f.path.name for f in files if f.run.heated_to_c is None} <= set(group["runs"])
    top = max(min(f.peak_velocity.values()) for f in files if f.run.heated_to_c is None)  # the fastest file's
    inside = [v for v in TABLE_SPEEDS if abs(v) <= top]
    assert len(inside) == 8  # 0.04, 0.104, 0.208 and 0.312 m/s both ways; 0.416 lies beyond the 0.41 reached
    for v in inside:
        truth = float(dyno.truth_force(v))
        assert _law_force(auto_fit, kept, group["label"], v) == pytest.approx(truth, rel=0.03), v


def test_the_engineering_quantities_are_the_fitted_curves_and_near_the_truth(auto_fit):
    """Per group: c_eq and the forces at 0.1, 0.3, 0.5 m/s from the fitted law, by an independent quadrature, and
    against the production damper's table where the runs reached the speed."""
    from scipy.integrate import quad

    kept = auto_fit["damper"]["model"]
    rows = {g["label"]: g for g in auto_fit["damper"]["engineering"]["groups"]}
    assert set(rows) == {g["label"] for g in auto_fit["damper"]["groups"]}
    group = max(auto_fit["damper"]["groups"], key=lambda g: len(g["runs"]))
    row = rows[group["label"]]
    V = row["peak_speed_m_s"]
    c_eq = quad(lambda t: _law_force(auto_fit, kept, group["label"], V * math.cos(t)) * math.cos(t), 0, 2 * math.pi,
                points=[math.pi / 2, 3 * math.pi / 2], limit=200)[0] / (math.pi * V)
    assert row["equivalent_damping"]["value"] == pytest.approx(c_eq, rel=1e-4)
    assert row["equivalent_damping"]["unit"] == "N s/m"
    for f in row["forces"]:
        v = f["speed_m_s"] if f["direction"] == "compression" else -f["speed_m_s"]
        assert f["value"] == pytest.approx(_law_force(auto_fit, kept, group["label"], v), rel=1e-5), f
        if f["within_data"] and f["speed_m_s"] in (0.1, 0.3):
            assert f["value"] == pytest.approx(float(dyno.truth_force(v)), rel=0.03), f
        assert f["relative_stderr"] is not None and f["relative_stderr"] < 0.05  # dozens of cycles pin the curve
    assert [f["within_data"] for f in row["forces"] if f["speed_m_s"] == 0.5] == [False, False]  # 0.41 m/s reached


def test_the_fit_json_of_a_dyno_validates_against_the_shipped_schema(auto_fit):
    import jsonschema

    from isu_bench.rig.layout import load_schema

    errors = [f"{list(e.path)}: {e.message}" for e in jsonschema.Draft202012Validator(load_schema("fit")).iter_errors(auto_fit)]
    assert errors == []


def test_the_gas_force_and_the_stiffness_are_found(auto_fit):
    params = auto_fit["parameters"]
    group = max(auto_fit["damper"]["groups"], key=lambda g: len(g["runs"]))
    F_0 = params[f"F_0[{group['label']}]"]
    assert F_0["value"] == pytest.approx(30.0, abs=10.0)  # the mono-tube's gas force, compression positive
    k = params[f"k[{group['label']}]"]["value"]
    assert 2e3 < k < 8e3  # a few kN/m: the parallel 3 kN/m and what the compliance's lag adds


def test_conditioning_found_the_steady_cycles_signs_zero_and_temperatures(auto_fit, bench):
    _, files = bench
    runs = {c["file"]: c for c in auto_fit["conditioning"]["runs"]}
    for f in files:
        c = runs[f.path.name]
        start, end = f.steady
        period = 1.0 / f.run.frequency_hz
        w = c["window"]
        # the ramp-up and coast-down are left out, and nothing of the steady part beyond a cycle at each end
        assert start - 1.01 * period <= w["start_s"] <= start + 1.01 * period, f.path.name
        assert end - 1.01 * period <= w["end_s"] <= end + 1e-6, f.path.name
        assert w["cycles"] >= f.run.steady_cycles - 2
        assert c["frequency_Hz"]["value"] == pytest.approx(f.run.frequency_hz, rel=1e-3)
        assert c["amplitude_mm"]["value"] == pytest.approx(f.run.amplitude_mm, rel=5e-3)
        assert c["stroke_zero"]["offset_mm"] == pytest.approx(-f.run.centre_mm, abs=0.05)  # flipped, then centred
        assert c["flips"] == (["force", "stroke"] if f.run.tension_positive else ["stroke"])
        assert c["energy_J_per_cycle"] > 0
        assert c["time"]["rate_hz"] == pytest.approx(300.0, rel=1e-6)
        assert "1 ms resolution lie on a uniform 300 Hz grid" in c["time"]["note"]  # the 3 and 4 ms steps
        T = c["temperature"]
        if f.run.heated_to_c is None:  # one temperature per cycle, spikes and noise do not reach it
            assert T["range_C"][1] - T["range_C"][0] < 0.5 and T["spikes"] >= 1
        else:
            assert T["range_C"][0] < 32 and T["range_C"][1] > 64
    heated = next(f for f in files if f.run.heated_to_c)
    bins = [g for g in auto_fit["damper"]["groups"] if heated.path.name in g["runs"]]
    assert len(bins) >= 7  # cut into 5 K bins by its cycles' temperatures


def test_peak_forces_of_the_dyno_sheet_are_the_truth_within_half_a_percent(bench, cli):
    root, files = bench
    assert cli("identify", "characterize", root / "a", root / "b", *dyno.COLUMNS, *flips(root), "--out",
               root / "sheet") == 0
    table = pd.read_csv(root / "sheet" / "peak_force.csv")
    assert list(table.columns) == ["file", "setting", "temperature_C", "frequency_hz", "direction", "peak_velocity_m_s",
                                   "peak_force_n", "peak_force_std_n", "cycles"]
    assert len(table) == 2 * len(files)
    for f in files:
        for direction, sign in (("compression", 1), ("rebound", -1)):
            row = table[(table.file == f.path.name) & (table.direction == direction)].iloc[0]
            v = sign * f.peak_velocity[direction]
            assert row.peak_velocity_m_s == pytest.approx(v, rel=0.002)
            # at peak velocity the stroke is at its centre: the damper's force and the gas force
            truth = float(dyno.truth_force(v)) + f.run.gas_force_n
            assert row.peak_force_n == pytest.approx(truth, rel=0.005), (f.path.name, direction)
    for name in ("force_velocity", "loop_energy"):
        assert (root / "sheet" / f"{name}.csv").stat().st_size and (root / "sheet" / f"{name}.md").exists()
    energy = pd.read_csv(root / "sheet" / "loop_energy.csv")
    assert (energy.energy_j > 0).all()
    # a cycle's energy is the work of the force over it: the damper's own over one period, by the truth
    slow = energy[energy.file == "dyno_0.25Hz.csv"]
    t = np.linspace(0, 4.0, 40001)
    v = 2 * np.pi * 0.25 * 0.01865 * np.cos(2 * np.pi * 0.25 * t)
    work = float(np.trapezoid(dyno.truth_force(v) * v, t))
    assert slow.energy_j.median() == pytest.approx(work, rel=0.03)
    conditioning = json.loads((root / "sheet" / "conditioning.json").read_text())
    assert {r["file"] for r in conditioning["runs"]} == {f.path.name for f in files}


def test_a_wrong_sign_exits_2_naming_the_flip(bench, cli, capsys):
    root, _ = bench
    code = cli("identify", "fit", root / "a", root / "b", *dyno.COLUMNS, "--out", root / "never.json")
    cli_refusal(code, capsys.readouterr().err, "returns", "--flip stroke")
    assert not (root / "never.json").exists()
    # folder b with only the stroke flipped: the force is the one to flip there, and said so
    code = cli("identify", "fit", root / "b", *dyno.COLUMNS, "--flip", "stroke", "--out", root / "never.json")
    cli_refusal(code, capsys.readouterr().err, "--flip force=")
    assert not (root / "never.json").exists()


def test_an_isu_model_with_invented_currents_on_a_dyno_is_worse_than_a_constant_and_refused(bench, cli, capsys):
    """The ISU's 24 kN gas spring taken out of a dyno's 1 kN forces: R^2 below 0, exit 2, nothing written."""
    root, files = bench
    paths = sorted(f.path for f in files)  # named one by one: values per file go with the files as listed
    currents = [a for k in range(len(paths)) for a in ("--current-a", "0" if k % 2 else "1.2")]
    code = cli("identify", "fit", *paths, *dyno.COLUMNS, *flips(root), "--unit", "yang2016", "--model",
               "isu-vane", *currents, "--temperature-c", "30", "--temperature-bin-k", "100", "--out",
               root / "never.json")
    cli_refusal(code, capsys.readouterr().err, "constant", "R^2 = -", "--spring", "--flip")
    assert not (root / "never.json").exists()


def test_a_poor_model_is_flagged_naming_the_better_one(bench, cli, capsys):
    root, _ = bench
    assert cli("identify", "fit", root / "a", root / "b", *dyno.COLUMNS, *flips(root), "--model", "digressive", "--out",
               root / "digressive.json", "--quiet") == 0
    err = capsys.readouterr().err
    fit = read_fit(root / "digressive.json")
    poor = fit["damper"]["adequacy"]["warnings"]
    assert len(poor) == 2 and "NRMSE" in poor[0] and "--model piecewise" in poor[0]
    assert f"isu: warning: {poor[0]}" in err and poor[0] in fit["warnings"]
    # and the dyno sheet's number: the digressive curve misses some files' peak force by more than 5 %,
    # checked against an independent reading of the table the files were made from
    assert "misses the peak force" in poor[1]
    far = [p for p in fit["damper"]["adequacy"]["peaks"] if abs(p["deviation_pct"]) > 5]
    assert far and all(f"{p['file']} {p['direction']}" in poor[1] for p in far[:6])


def test_the_chosen_model_meets_every_files_peak_force(auto_fit, bench):
    """At each file's peak velocity the piecewise fit's force is within 5 % of the load cell's, and the load cell's
    reading there is the production table's force plus the gas force (the fixture's truth)."""
    _, files = bench
    peaks = auto_fit["damper"]["adequacy"]["peaks"]
    assert len(peaks) == 2 * len(files)
    assert all(abs(p["deviation_pct"]) <= 5 for p in peaks)
    assert not any("misses the peak force" in w for w in auto_fit["warnings"])
    for p in peaks:
        if p["file"].startswith("dyno_1Hz"):
            continue  # heated: its force falls as it warms
        truth = float(dyno.truth_force(p["velocity_m_s"])) + dyno.DynoRun("x", 1.0).gas_force_n
        assert p["measured_N"] == pytest.approx(truth, rel=0.05), p


def test_settings_are_the_condition_axis_and_swapping_labels_swaps_nothing_else(bench, cli):
    """Two settings by flag, one per file; swapped labels give the same numbers under the other label."""
    root, files = bench
    a = sorted((root / "a").glob("*.csv"))
    fits = []
    for labels in (("soft", "soft", "hard"), ("hard", "hard", "soft")):
        settings = [x for label in labels for x in ("--setting", label)]
        out = f"fit_{labels[0]}.json"
        assert cli("identify", "fit", *a, *dyno.COLUMNS, "--flip", "stroke", *settings, "--model", "piecewise",
                   "--temperature-c", "27", "--temperature-bin-k", "100", "--out", root / out, "--quiet") == 0
        fits.append(read_fit(root / out))
    first, second = fits
    assert {g["setting"] for g in first["damper"]["groups"]} == {"soft", "hard"}
    for name, p in first["parameters"].items():
        swapped = name.replace("[soft", "[x").replace("[hard", "[soft").replace("[x", "[hard")
        assert second["parameters"][swapped]["value"] == pytest.approx(p["value"], rel=1e-9), name


def test_the_report_is_about_the_damper_tested(auto_fit, bench, cli):
    root, _ = bench
    assert cli("report", root / "fit.json", "--out", root / "report", "--quiet") == 0
    html = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", (root / "report" / "index.html").read_text())
    md = (root / "report" / "report.md").read_text()
    assert "Identification report: front damper" in html and "# Identification report: front damper" in md
    for absent in ("Table 9", "Paper consistency", "Yang", "ISU"):
        assert absent not in html, absent
    for section in ('id="models"', 'id="peak-force"', 'id="conditioning-table"', 'id="model-parameters"'):
        assert section in html
    figures = sorted(p.name for p in (root / "report" / "figures").glob("*.png"))
    assert figures == ["cards.png", "conditioning.png", "force_velocity.png", "peak_forces.png", "residuals.png"]


def test_the_tables_of_a_generic_fit_are_its_own(auto_fit, bench, cli, capsys):
    root, _ = bench
    assert cli("identify", "tables", root / "fit.json", "--out", root / "tables") == 0
    said = capsys.readouterr().out
    written = sorted(p.name for p in (root / "tables").iterdir())
    # the campaign's 1 Hz file is heated from 27 to 70 C: its peak forces per temperature too
    assert written == sorted(f"{n}.{e}" for n in ("model", "peak_force", "force_velocity", "loop_energy",
                                                  "peak_force_temperature") for e in ("csv", "md"))
    swept = pd.read_csv(root / "tables" / "peak_force_temperature.csv")
    assert set(swept.file) == {"dyno_1Hz.csv"} and swept.temperature_C.max() - swept.temperature_C.min() > 30
    assert "table9: not written (the damper was fitted with the" in said
    model = pd.read_csv(root / "tables" / "model.csv")
    assert len(model) == len(auto_fit["damper"]["groups"]) and "F_0" in model.columns and "F_0_stderr" in model.columns


def test_every_reader_takes_parquet_runs_as_it_takes_csv(cli, tmp_path):
    """The twin's runs in Parquet through fit, characterize, report and readoff give what CSV runs give."""
    fits = {}
    for fmt in ("csv", "parquet"):
        runs = tmp_path / fmt
        assert cli("rig", "simulate", "--program", "damping", "--temperature-c", "50", "--current-a", "0", "--current-a",
                   "1.2", "--cycles", "3", "--rate-hz", "500", "--format", fmt, "--out", runs) == 0
        assert cli("identify", "fit", runs, "--out", tmp_path / f"{fmt}.json", "--quiet") == 0
        assert cli("identify", "characterize", runs, "--out", tmp_path / f"{fmt}-sheet") == 0
        assert cli("report", tmp_path / f"{fmt}.json", "--run", runs, "--out", tmp_path / f"{fmt}-report", "--quiet") == 0
        assert cli("rig", "readoff", runs, "--out", tmp_path / f"{fmt}-readoff.csv") == 0
        fits[fmt] = read_fit(tmp_path / f"{fmt}.json")
    for name, p in fits["csv"]["parameters"].items():
        assert fits["parquet"]["parameters"][name]["value"] == pytest.approx(p["value"], rel=1e-9), name
    for table in ("peak_force", "loop_energy"):
        a, b = (pd.read_csv(tmp_path / f"{fmt}-sheet" / f"{table}.csv") for fmt in ("csv", "parquet"))
        pd.testing.assert_frame_equal(a.drop(columns="file"), b.drop(columns="file"))
    a, b = (pd.read_csv(tmp_path / f"{fmt}-readoff.csv") for fmt in ("csv", "parquet"))
    assert np.allclose(a.force_kN, b.force_kN)
