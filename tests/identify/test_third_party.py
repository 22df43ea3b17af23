"""A bench's own CSV files: other column names and units, date-time stamps, no sidecar; drifting oil."""

import numpy as np
import pandas as pd
import pytest
from refusals import refuses

from isu_bench.identify.io.columns import CANONICAL, ColumnMapping, Source, header_unit
from isu_bench.identify.errors import InputError
from isu_bench.identify.io.fitfile import read_fit
from isu_bench.rig import quantities
from isu_bench.rig.unit import damper_coefficients

CURRENTS = ("0.00", "0.50", "0.80", "1.00", "1.20", "1.50")
MAPPING = ["--column", "time_s=Timestamp", "--column", "force_kN=Force (N)", "--column", "stroke_mm=Travel [m]",
           "--column", "temperature_C=Oil temp (degC)"]


def third_party(df: pd.DataFrame) -> pd.DataFrame:
    """A run as another bench's software writes it: its own names and units, and a channel we do not use."""
    start = pd.Timestamp("2024-05-01 10:00:00")
    return pd.DataFrame({
        "Timestamp": (start + pd.to_timedelta(df.time_s, unit="s")).dt.strftime("%Y-%m-%d %H:%M:%S.%f"),
        "Force (N)": df.force_kN * 1e3,
        "Travel [m]": df.stroke_mm / 1e3,
        "Oil temp (degC)": df.temperature_C,
        "Channel 7": np.linspace(0.0, 1.0, len(df)),
    })


def coefficients(fit, T):
    return {p["symbol"]: p for p in fit["parameters"].values() if p["labels"].get("temperature_C") == T}


@pytest.mark.calibration_regression
def test_a_third_party_csv_fits_through_columns(bench_runs, tmp_path, cli, unit):
    damping, _ = bench_runs
    files = []
    for i in CURRENTS:
        df = pd.read_csv(damping / f"damping_T050C_I{i}A_F0.955Hz.csv")
        path = tmp_path / f"bench export {i}.csv"
        third_party(df).to_csv(path, index=False)
        files.append(path)
    out = tmp_path / "fit.json"
    currents = [a for i in CURRENTS for a in ("--current-a", i)]
    # an ISU bench's own export: the unit says it is an ISU (without it the files are a generic damper's)
    assert cli("identify", "fit", *files, "--out", out, "--unit", "yang2016", *MAPPING, *currents, "--quiet") == 0
    fit = read_fit(out)
    (b,) = fit["damper"]["temperatures"]
    # no file states its temperature: the bin is named by the mean of its cycles' temperatures (the twin's 50 C
    # set point, the oil a little warmer by the run's own heat)
    assert b["temperature_C"] == pytest.approx(50.0, abs=0.5) and b["currents_A"] == [float(i) for i in CURRENTS]
    assert b["temperature_C"] == pytest.approx(b["temperature_measured_C"], abs=0.05)
    truth = dict(zip(("c_w", "K_w", "c_h"), damper_coefficients(unit, b["temperature_measured_C"])))
    found = coefficients(fit, b["temperature_C"])
    assert set(found) == {"c_w", "K_w", "c_h"}
    for symbol, p in found.items():
        assert p["value"] == pytest.approx(float(truth[symbol]), rel=0.02), symbol
    run = fit["damper"]["runs"][0]
    assert run["columns"]["force_kN"] == "'Force (N)' in N"
    assert run["columns"]["stroke_mm"] == "'Travel [m]' in m"
    assert run["conditions_from"]["current_A"] == "flag" and run["conditions_from"]["frequency_Hz"] == "estimated"
    assert run["frequency_Hz"] == pytest.approx(0.955, rel=1e-3)
    assert run["velocity"].startswith("stroke differentiated")


@pytest.mark.calibration_regression
def test_a_run_whose_oil_drifts_is_cut_into_temperature_bins(bench_runs, tmp_path, cli, unit):
    """Each file: a run at 50 C going on at 80 C, no sidecar; the fit bins by the temperature column.

    The 80 C run joins after its fade-in cycle, where its stroke and speed continue the 50 C
    run's end (at the static position at full speed), so the motion is one smooth sinusoid.
    """
    damping, _ = bench_runs
    files = []
    for i in CURRENTS:
        a = pd.read_csv(damping / f"damping_T050C_I{i}A_F0.955Hz.csv")
        b = pd.read_csv(damping / f"damping_T080C_I{i}A_F0.955Hz.csv")
        b = b[b.time_s >= 1 / 0.955].copy()
        b["time_s"] = b["time_s"] - b["time_s"].iloc[0] + a["time_s"].iloc[-1] + 0.001
        path = tmp_path / f"drift_{i}.csv"
        pd.concat([a, b]).drop(columns=["velocity_mm_s"]).to_csv(path, index=False)
        files.append(path)
    out = tmp_path / "fit.json"
    assert cli("identify", "fit", *files, "--out", out, "--unit", "yang2016", "--quiet") == 0
    fit = read_fit(out)
    assert [b["temperature_C"] for b in fit["damper"]["temperatures"]] == pytest.approx([50.0, 80.0], abs=0.5)
    assert any("cut into 2 temperature bins" in n for n in fit["notes"])
    for b in fit["damper"]["temperatures"]:
        truth = dict(zip(("c_w", "K_w", "c_h"), damper_coefficients(unit, b["temperature_measured_C"])))
        found = coefficients(fit, b["temperature_C"])
        assert set(found) == {"c_w", "K_w", "c_h"}
        for symbol, p in found.items():
            assert p["value"] == pytest.approx(float(truth[symbol]), rel=0.02), (b["temperature_C"], symbol)
    # a run cut in two has no single card to read
    assert all(c["force_N_measured"] is None for c in fit["damper"]["cells"])


@pytest.mark.parametrize("header, dimension, unit", [
    ("Force (N)", "force", "N"), ("Stroke [m]", "length", "m"), ("stroke_mm", "length", "mm"),
    ("velocity_mm_s", "speed", "mm/s"), ("flow_l_min", "flow", "l/min"), ("Oil T (K)", "temperature", "K"),
    ("Timestamp", "time", None), ("Force (furlong)", "force", None), ("Travel (in)", "length", "in"),
    ("Force (mm)", "force", None), ("flow_L_min", "flow", "l/min"), ("Oil temp (°C)", "temperature", "C"),
    ("Force_lbf", "force", "lbf"), ("Disp_in", "length", "in"), ("Oil_Temp_F", "temperature", "degF"),
    ("Velocity_in_s", "speed", "in/s"), ("Pressure (psi)", "pressure", "psi"), ("Oil temp", "temperature", None),
])
def test_units_read_from_headers(header, dimension, unit):
    found = header_unit(header, dimension)
    assert (found is None) == (unit is None)
    if unit is not None:  # an alias (mm_s for mm/s) is the same unit
        a, b = quantities.conversion(found, dimension), quantities.conversion(unit, dimension)
        assert (a.factor, a.offset) == (b.factor, b.offset)


def test_conversions_to_si():
    assert Source("temperature_C", "T (K)", "K", "header").to_si(np.array([373.15]))[0] == pytest.approx(100.0)
    assert Source("time_s", "t (ms)", "ms", "header").to_si(np.array([1500.0]))[0] == pytest.approx(1.5)
    assert Source("current_A", "I (mA)", "mA", "header").to_si(np.array([800.0]))[0] == pytest.approx(0.8)
    assert Source("force_kN", "force_kN", "kN", "canonical").to_si(np.array([2.5]))[0] == pytest.approx(2500.0)


def test_the_columns_read_through_the_projects_one_unit_table():
    """isu_bench.rig.quantities converts for the unit file and the columns alike (kelvin with its offset)."""
    for target, (dimension, unit, _) in CANONICAL.items():
        if dimension is None:  # a label column (the setting) has no unit
            continue
        assert quantities.is_unit(unit, dimension), target
    assert quantities.to_si(np.array([373.15]), "K", "temperature")[0] == pytest.approx(100.0)
    assert quantities.from_si(100.0, "K", "temperature") == pytest.approx(373.15)
    assert quantities.to_si(90.0, "lpm", "flow") == pytest.approx(1.5e-3)
    read = Source("velocity_mm_s", "v (cm/s)", "cm/s", "header")
    assert read.to_si(np.array([2.0]))[0] == pytest.approx(0.02) and read.from_si(0.02) == pytest.approx(2.0)


def test_a_bracketed_unit_that_is_no_spelling_of_the_column_is_refused():
    """Not read as the canonical unit: 'Travel (in)' would otherwise be taken as millimetres."""
    with refuses(InputError, "x.csv", "'Travel (kN)'", "stroke_mm", "'kN'", "m, mm, um, cm, in, ft",
                 "'stroke_mm=Travel (kN)@UNIT'"):
        ColumnMapping.parse(["stroke_mm=Travel (kN)"]).sources(["Travel (kN)"], "x.csv")
    # brackets that do not hold the unit: stated after @, which the header does not override
    source = ColumnMapping.parse(["force_kN=Force (filtered)@N"]).sources(["Force (filtered)"], "x.csv")["force_kN"]
    assert (source.unit, source.unit_from) == ("N", "explicit")


def test_mapping_errors_name_the_flag():
    with refuses(InputError, "--column", "force_kN", "twice"):
        ColumnMapping.parse(["force_kN=a", "force_kN=b"])
    with refuses(InputError, "--column", "'a'", "force_kN", "stroke_mm"):
        ColumnMapping.parse(["force_kN=a", "stroke_mm=a"]).sources(["a"], "x.csv")


@pytest.mark.parametrize("header, target, said", [
    ("Load", "force_kN", ("force unit", "--column 'force_kN=Load@kN'")),
    ("Force_lb", "force_kN", ("force unit", "'lb'", "--column 'force_kN=Force_lb@kN'")),
    ("Disp_inch_x", "stroke_mm", ("length unit", "'x'", "--column 'stroke_mm=Disp_inch_x@mm'")),
    ("Oil_Temp_Q", "temperature_C", ("temperature unit", "'Q'", "--column 'temperature_C=Oil_Temp_Q@C'")),
])
def test_a_mapped_column_whose_header_names_no_unit_is_refused_not_read_in_the_targets_unit(header, target, said):
    """Read silently in the target's unit, a 700 N damper became 630 kN: the unit is asked for instead."""
    with refuses(InputError, "x.csv", f"'{header}'", target, *said):
        ColumnMapping.parse([f"{target}={header}"]).sources([header], "x.csv")
    source = ColumnMapping.parse([f"{target}={header}@{CANONICAL[target][1]}"]).sources([header], "x.csv")[target]
    assert source.unit_from == "explicit"
    # time alone defaults to seconds: the sample-rate check refuses milliseconds read as seconds
    assert ColumnMapping.parse(["time_s=Timestamp"]).sources(["Timestamp"], "x.csv")["time_s"].unit == "s"
