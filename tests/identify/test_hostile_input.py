"""Hostile but fair input to the fit: each defect once found is reproduced here, and a property keeps the class out.

Each case is one line on stderr naming the place, exit 2, and fit.json left as it was; or, where
the input is right after all (a 0 A current read as -0.0, a null current with a current column),
the fit goes through.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from isu_bench.identify.io.conditioning import condition_records
from isu_bench.identify.io.records import load_records
from isu_bench.rig.errors import IsuError
from isu_bench.rig.unit import load_unit
from refusals import assert_names

from .test_bad_input import RUN, refused, small_runs, spoil, spoilable  # noqa: F401 (small_runs: a fixture)

OTHER = "damping_T080C_I1.20A_F0.955Hz"


@pytest.fixture
def runs(small_runs, tmp_path):
    return spoilable(small_runs, tmp_path)


def side(folder, change, run=RUN):
    path = folder / f"{run}.json"
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))  # allow_nan: a sidecar may hold NaN, as Python's json writes it


def test_a_csv_without_sidecar_beside_a_folder_and_a_current_read_as_minus_zero(small_runs, tmp_path, cli):
    """A 0 A current column averaging -0.0 names the same parameter as a sidecar's 0 A (it was 'c_v[-0.00A]')."""
    folder, out = spoilable(small_runs, tmp_path)
    lone = tmp_path / "bench_0A.csv"
    df = pd.read_csv(folder / f"{RUN}.csv")
    df["current_A"] = -0.0004  # the valve driver's offset: 0 A within its resolution
    df.to_csv(lone, index=False)
    (folder / f"{RUN}.csv").unlink()
    (folder / f"{RUN}.json").unlink()
    camp = json.loads((folder / "campaign.json").read_text())
    camp["runs"] = [r for r in camp["runs"] if r["stem"] != RUN]
    (folder / "campaign.json").write_text(json.dumps(camp))
    # the lone file first, then the folder with the 1.2 A run: every part of the fit names the 0 A current alike
    assert cli("identify", "fit", lone, folder, "--frequency-hz", "0.955", "--out", out, "--quiet") == 0
    fit = json.loads(out.read_text())
    assert "c_v[0.00A]" in fit["parameters"] and "c_v[-0.00A]" not in fit["parameters"]


def test_a_null_current_in_the_sidecar_takes_the_current_column(cli, runs):
    folder, out = runs
    side(folder, lambda m: m.update(current_A=None))
    assert cli("identify", "fit", folder, "--out", out, "--quiet") == 0
    run = next(r for r in json.loads(out.read_text())["damper"]["runs"] if r["file"] == f"{RUN}.csv")
    assert run["current_A"] == 0.0 and run["conditions_from"]["current_A"] == "column"


@pytest.mark.parametrize("key, value, words", [
    ("frequency_Hz", float("nan"), ("[frequency_Hz]", "nan", "finite")),
    ("amplitude_mm", 1e308, ("[amplitude_mm]", "1e+308", "0 to 1000 mm")),
    ("amplitude_mm", -80.0, ("[amplitude_mm]", "-80.0", "0 to 1000 mm")),
    ("frequency_Hz", "fast", ("[frequency_Hz]", "'fast'", "Hz")),
    ("current_A", True, ("[current_A]", "True", "A")),
])
def test_a_sidecar_condition_that_is_no_number_of_its_range_is_one_line(cli, capsys, runs, key, value, words):
    folder, out = runs
    side(folder, lambda m: m.update({key: value}))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.json", *words)


def test_a_sidecar_frequency_the_stroke_contradicts_in_3_cycle_runs_is_refused(cli, capsys, runs):
    folder, out = runs
    side(folder, lambda m: m.update(frequency_Hz=2.0))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, "sidecar", "2 Hz", "0.955")


def test_3_cycle_runs_without_a_stated_frequency_are_fitted(cli, runs):
    folder, out = runs
    for run in (RUN, OTHER):
        side(folder, lambda m: m.pop("frequency_Hz"), run)
    assert cli("identify", "fit", folder, "--out", out, "--quiet") == 0
    run = json.loads(out.read_text())["damper"]["runs"][0]
    assert run["conditions_from"]["frequency_Hz"] == "estimated" and run["frequency_Hz"] == pytest.approx(0.955, rel=1e-3)


@pytest.mark.parametrize("value", [1e30, 1e200, 1e308])
def test_a_velocity_column_beyond_any_bench_is_one_line(cli, capsys, runs, value):
    folder, out = runs

    def change(df):
        df.loc[100, "velocity_mm_s"] = value
        return df

    spoil(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "line 102", "velocity_mm_s", "+-100 m/s")


def test_a_last_time_stamp_of_1e308_is_one_line(cli, capsys, runs):
    folder, out = runs

    def change(df):
        df.loc[len(df) - 1, "time_s"] = 1e308
        return df

    spoil(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "column time_s", "at most")


def test_a_duplicated_force_column_is_one_line(cli, capsys, runs):
    folder, out = runs
    path = folder / f"{RUN}.csv"
    lines = path.read_text().splitlines()
    lines = [lines[0] + ",force_kN"] + [line + ",0.0" for line in lines[1:]]
    path.write_text("\n".join(lines) + "\n")
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "force_kN", "2 times")


def test_a_valve_run_with_no_flow_is_one_line(cli, capsys, tmp_path):
    assert cli("rig", "simulate", "--program", "valve", "--temperature-c", "30", "--out", tmp_path / "valve") == 0
    folder, out = spoilable(tmp_path / "valve", tmp_path, "spoiled")
    path = next(folder.glob("valve_*.csv"))
    df = pd.read_csv(path)
    df["flow_l_min"] = 0.0
    df.to_csv(path, index=False)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, path.name, "column flow_l_min", "zero")


def test_a_semicolon_csv_is_named_as_such_and_read_with_sep(cli, capsys, runs, tmp_path):
    folder, out = runs
    for run in (RUN, OTHER):  # a German-locale spreadsheet's export: ';' between fields, ',' for decimals
        df = pd.read_csv(folder / f"{run}.csv")
        df.to_csv(folder / f"{run}.csv", index=False, sep=";", decimal=",")
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, "line 1", "--sep ';'", "--decimal ','")
    assert cli("identify", "fit", folder, "--sep", ";", "--decimal", ",", "--out", out, "--quiet") == 0
    assert json.loads(out.read_text())["reading"]["sep"] == ";"


# --- the property: any corruption of a valid run is read, or refused in one line, never anything else ------------
CORRUPTIONS = ("cut", "cell", "shuffle", "repeat", "duplicate", "sidecar", "no sidecar")
BAD_CELLS = (float("nan"), math.inf, -math.inf, 1e308, -1e308, 1e30, "abc", "", "1,5", "0x1F")
BAD_META = (None, "text", [1, 2], {"a": 1}, True, float("nan"), -1.0, 1e308, 0)


@st.composite
def corruption(draw):
    kind = draw(st.sampled_from(CORRUPTIONS))
    return {
        "kind": kind,
        "column": draw(st.sampled_from(("time_s", "stroke_mm", "force_kN", "temperature_C", "current_A",
                                        "velocity_mm_s"))),
        "row": draw(st.integers(0, 3000)),
        "length": draw(st.integers(1, 400)),
        "cell": draw(st.sampled_from(BAD_CELLS)),
        "key": draw(st.sampled_from(("frequency_Hz", "amplitude_mm", "current_A", "temperature_C", "program",
                                     "precharge_main_MPa", "complete"))),
        "meta": draw(st.sampled_from(BAD_META)),
    }


def corrupt(folder, c):
    """Apply one corruption to RUN (the sidecars have no recorded hash: the content is what is tested)."""
    path = folder / f"{RUN}.csv"
    df = pd.read_csv(path, dtype=str)
    n = len(df)
    row = c["row"] % n
    if c["kind"] == "cut":
        df = df.iloc[: max(c["length"], 1) * 7]
    elif c["kind"] == "cell":
        df.loc[row, c["column"]] = str(c["cell"])
    elif c["kind"] == "shuffle":
        block = df["time_s"].iloc[row : row + c["length"]].to_numpy()[::-1].copy()
        df.loc[df.index[row : row + len(block)], "time_s"] = block
    elif c["kind"] == "repeat":
        df.loc[min(row + 1, n - 1), "time_s"] = df.loc[row, "time_s"]
    elif c["kind"] == "duplicate":
        df.insert(0, f"{c['column']}_copy", df[c["column"]])
        df.columns = [c["column"] if x == f"{c['column']}_copy" else x for x in df.columns]
    elif c["kind"] == "sidecar":
        side(folder, lambda m: m.update({c["key"]: c["meta"]}))
    elif c["kind"] == "no sidecar":
        (folder / f"{RUN}.json").unlink()
    if c["kind"] not in ("sidecar", "no sidecar"):
        df.to_csv(path, index=False)


@pytest.fixture(scope="module")
def pristine(small_runs, tmp_path_factory):
    return spoilable(small_runs, tmp_path_factory.mktemp("pristine"))[0]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(c=corruption())
def test_any_corruption_is_read_or_refused_in_one_line(pristine, tmp_path_factory, c):
    folder = tmp_path_factory.mktemp("corrupt") / "runs"
    shutil.copytree(pristine, folder)
    corrupt(folder, c)
    unit = load_unit()
    try:
        records = load_records([folder], unit=unit)
        conditioned, _ = condition_records(records, smoothing_speed=unit.friction.smoothing_speed)
    except IsuError as exc:
        text = str(exc)
        assert "\n" not in text and text.strip(), c
        assert "Traceback" not in text, c
        assert str(folder) in text or RUN in text or "campaign" in text or "--" in text, (c, text)
    else:  # a corruption the reader accepts must have left finite data, stamps that never run back, a uniform grid
        for r in records:
            for name, values in r.data.items():
                assert np.all(np.isfinite(values)), (c, name)
            assert np.all(np.diff(r.data["time"]) >= 0), c
        for r in conditioned:
            assert np.all(np.diff(r.data["time"]) > 0), c


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(c=corruption())
def test_the_command_never_tracebacks_and_never_writes_fit_json_on_refusal(pristine, tmp_path_factory, cli, capsys, c):
    root = tmp_path_factory.mktemp("cli")
    folder = root / "runs"
    shutil.copytree(pristine, folder)
    corrupt(folder, c)
    out = root / "fit.json"
    out.write_text("previous fit\n")
    code = cli("identify", "fit", folder, "--out", out, "--quiet")
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if code == 2:
        assert err.startswith("isu: error: ") and err.count("\n") == 1, (c, err)
        assert out.read_text() == "previous fit\n"
    else:
        assert code == 0, (c, err)
        json.loads(out.read_text())
