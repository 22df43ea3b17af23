"""Bad input of every kind: one line on stderr naming the place and what is valid, exit 2, nothing written."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from refusals import assert_names

RUN = "damping_T080C_I0.00A_F0.955Hz"


@pytest.fixture(scope="session")
def small_runs(tmp_path_factory, cli):
    """Two damping runs at 80 C (0 and 1.2 A), 3 cycles each, the bench's noise."""
    out = tmp_path_factory.mktemp("small") / "damping"
    assert cli("rig", "simulate", "--program", "damping", "--out", out, "--temperature-c", "80", "--current-a", "0", "--current-a", "1.2",
               "--cycles", "3") == 0
    return out


def spoilable(campaign, tmp_path, name="runs", *, keep_record=False):
    """A fresh copy of a campaign to spoil, and a fit.json already there that must survive.

    The sidecars lose the recording's check (sample count and hash; a bench's own sidecar states
    conditions only), so that a spoiled CSV reaches the checks of its content; ``keep_record``
    keeps it, for the check that a run is what its sidecar recorded.
    """
    folder = tmp_path / name
    shutil.copytree(campaign, folder)
    if not keep_record:
        for side in folder.glob("*.json"):
            meta = json.loads(side.read_text())
            if isinstance(meta, dict) and "runs" not in meta:
                for key in ("samples", "csv_sha256"):
                    meta.pop(key, None)
                side.write_text(json.dumps(meta))
    out = tmp_path / "out" / "fit.json"
    out.parent.mkdir()
    out.write_text("previous fit\n")
    return folder, out


@pytest.fixture
def runs(small_runs, tmp_path):
    return spoilable(small_runs, tmp_path)


def refused(cli, capsys, out, *argv):
    """Run ``isu`` and return its one-line error, checking exit 2 and that nothing was written."""
    before = sorted(p.name for p in out.parent.iterdir())
    code = cli(*argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("isu: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert out.read_text() == "previous fit\n"
    assert sorted(p.name for p in out.parent.iterdir()) == before  # no temporary file left either
    return err


def spoil(folder, change):
    path = folder / f"{RUN}.csv"
    df = pd.read_csv(path)
    df = change(df)
    if df is not None:
        df.to_csv(path, index=False)
    return path


def test_a_run_cut_after_it_was_recorded_is_an_error_in_a_fit(cli, capsys, small_runs, tmp_path):
    folder, out = spoilable(small_runs, tmp_path, keep_record=True)
    spoil(folder, lambda df: df.iloc[: len(df) // 2])  # complete by its sidecar, half of it left
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "cut or changed")


def test_empty_file(cli, capsys, runs):
    folder, out = runs
    (folder / f"{RUN}.csv").write_text("")
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "empty")


def test_missing_column(cli, capsys, runs):
    folder, out = runs
    spoil(folder, lambda df: df.drop(columns=["force_kN"]))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, "force_kN", "--column force_kN=NAME")


@pytest.mark.parametrize("value, what", [(np.nan, "NaN"), (np.inf, "infinite"), ("abc", "'abc'")])
def test_bad_value_names_line_and_column(cli, capsys, runs, value, what):
    folder, out = runs

    def change(df):
        df["force_kN"] = df["force_kN"].astype(object)
        df.loc[99, "force_kN"] = value
        return df

    spoil(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "line 101", "force_kN", what)


@pytest.mark.parametrize("kind, what", [("backwards", "backwards"), ("repeat", "repeats")])
def test_time_must_increase(cli, capsys, runs, kind, what):
    folder, out = runs

    def change(df):
        df["time_s"] = df["time_s"] + 3.7e-6  # stamps to the microsecond: a repeat is no rounding of them
        df.loc[500, "time_s"] = df.loc[499, "time_s"] - (0.01 if kind == "backwards" else 0.0)
        return df

    spoil(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "line 502", "time_s", what)


def test_a_stamp_repeated_by_millisecond_rounding_is_put_on_the_grid(cli, capsys, runs):
    """A 1 kHz logger's millisecond stamps may repeat where its clock rounds; the samples are still uniform."""
    folder, out = runs

    def change(df):
        df.loc[500, "time_s"] = df.loc[499, "time_s"]  # 0.499, 0.499, 0.501: rounded, not lost
        return df

    spoil(folder, change)
    assert cli("identify", "fit", folder, "--out", out) == 0, capsys.readouterr().err
    fit = json.loads(out.read_text())
    run = next(r for r in fit["conditioning"]["runs"] if r["file"] == f"{RUN}.csv")
    assert run["time"]["rate_hz"] == pytest.approx(1000.0, rel=1e-4)
    assert "uniform 1000" in run["time"]["note"]


def with_blank_lines(path, after=(1, 50, 50)):
    """Blank lines inserted after the given file lines (1 = the header); a reader skips them."""
    lines = path.read_text().splitlines(keepends=True)
    for number in sorted(after, reverse=True):
        lines.insert(number, "\n")
    path.write_text("".join(lines))


def _datetime_stamps(df):
    start = pd.Timestamp("2024-05-01 10:00:00")
    df["time_s"] = (start + pd.to_timedelta(df.time_s, unit="s")).dt.strftime("%Y-%m-%d %H:%M:%S.%f")
    df.loc[400, "time_s"] = "soon"
    return df


@pytest.mark.parametrize("change, expected", [
    (lambda df: df.assign(time_s=df.time_s.where(df.index != 500, df.time_s[499] - 0.01)),
     ("line 505", "time_s", "backwards")),
    (lambda df: df.assign(stroke_mm=df.stroke_mm.where(df.index != 300, 250.0)),
     ("line 305", "stroke_mm", "250 mm", "330 mm")),
    (lambda df: df.assign(current_A=df.current_A.where(df.index != 200, 1e3)),
     ("line 205", "current_A", "1000 A")),
    (lambda df: df.assign(force_kN=df.force_kN.astype(object).where(df.index != 99, "abc")),
     ("line 104", "force_kN", "'abc'")),
    (_datetime_stamps, ("line 405", "time_s", "'soon'")),
], ids=["time backwards", "stroke beyond travel", "current out of range", "not a number", "bad date-time stamp"])
def test_errors_name_the_files_line_when_it_has_blank_lines(cli, capsys, runs, change, expected):
    """Three blank lines above the bad row (after the header and line 50): the message names the line in the file."""
    folder, out = runs
    with_blank_lines(spoil(folder, change))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", *expected)


def _scaled(column, factor, offset=0.0):
    def change(df):
        df[column] = df[column] * factor + offset
        return df
    return change


def _set(column, row, value):
    def change(df):
        df.loc[row, column] = value
        return df
    return change


def _no_motion(df):
    df["stroke_mm"] = np.round(np.random.default_rng(0).normal(0.0, 0.02, len(df)), 2)
    return df


@pytest.mark.parametrize("change, messages", [
    (_scaled("stroke_mm", 1e-3), ("column stroke_mm", "--column 'stroke_mm=stroke_mm@m'")),
    (_set("stroke_mm", 300, 250.0), ("line 302", "stroke_mm", "250 mm", "200 mm", "-100 to 100 mm")),
    (_scaled("force_kN", 1e3), ("column force_kN", "--column 'force_kN=force_kN@N'")),
    (_no_motion, ("column stroke_mm", "no motion")),
    (_scaled("temperature_C", 1.0, -50.0), ("80 C", "column temperature_C")),
    (_scaled("current_A", 1.0, 0.8), ("sidecar", "0 A", "column current_A", "0.8")),
    (_scaled("current_A", 1e3), ("column current_A", "0 to 1.5 A", "--column 'current_A=current_A@mA'")),
], ids=["stroke in metres", "stroke beyond travel", "force in newtons", "no motion", "temperature conflict",
        "current conflict", "current in mA"])
def test_values_out_of_range_or_contradicting_the_sidecar(cli, capsys, runs, change, messages):
    folder, out = runs
    spoil(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", *messages)


def test_conflicting_current_flag_and_sidecar(cli, capsys, runs):
    folder, out = runs
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out, "--current-a", "0.5")
    assert_names(err, "--current-a", "0.5 A", "current_A = 0")


def test_a_temperature_with_one_current_is_refused(cli, capsys, runs):
    folder, out = runs
    err = refused(cli, capsys, out, "identify", "fit", folder / f"{RUN}.csv", "--out", out)
    assert_names(err, "80 C", "1 control current(s)", "two currents")


def test_nothing_pins_the_scale(cli, capsys, runs):
    folder, out = runs
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out, "--cv-source", "none")
    assert_names(err, "--cv-source unit")
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out, "--cv-source", "valve-runs")
    assert_names(err, "no valve runs")


@pytest.mark.parametrize("mapping, renamed, what", [
    ("force=Force (N)", None, ("'force'", "time_s")),
    ("force_kN=Kraft", None, ("'Kraft'", "force_kN", "--column")),
    ("force_kN", None, ("--column", "TARGET=SOURCE")),
    ("stroke_mm=stroke_mm@bogus", None, ("'bogus'", "m, mm, um")),
    ("stroke_mm=Travel (in)", "Travel (in)",  # millimetres under a header in inches: read in inches, too long
     ("+-1000 mm", "--column 'stroke_mm=Travel (in)@mm'")),
    ("force_kN=Force [mm]", "Force [mm]", ("'Force [mm]'", "force_kN", "'mm'", "N, kN")),
], ids=["not a target", "missing source", "no =", "unknown @unit", "header unit too long", "unit of another kind"])
def test_bad_column_mapping(cli, capsys, runs, mapping, renamed, what):
    folder, out = runs
    if renamed is not None:  # the mapped column, under a header that spells its unit
        target = mapping.split("=", 1)[0]
        spoil(folder, lambda df: df.rename(columns={target: renamed}))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out, "--column", mapping)
    assert_names(err, *what)


def test_tables_refuse_a_bad_fit_file(cli, capsys, tmp_path):
    out = tmp_path / "tables" / "fit.json"  # stands in for "nothing written" in the tables folder
    out.parent.mkdir()
    out.write_text("previous fit\n")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    err = refused(cli, capsys, out, "identify", "tables", bad, "--out", out.parent)
    assert_names(err, "bad.json", "line 1, column 3", "JSON")
    bad.write_text(json.dumps({"schema": "something else"}))
    err = refused(cli, capsys, out, "identify", "tables", bad, "--out", out.parent)
    assert_names(err, "bad.json", "fit file")
    err = refused(cli, capsys, out, "identify", "tables", tmp_path / "none.json", "--out", out.parent)
    assert_names(err, "none.json", "no such file")


def test_the_installed_command_prints_one_line_and_exits_2(runs):
    folder, out = runs
    (folder / f"{RUN}.csv").write_text("")
    result = subprocess.run([sys.executable, "-m", "isu_bench", "identify", "fit", str(folder), "--out", str(out)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("isu: error: ")
    assert_names(result.stderr, f"{RUN}.csv", "empty")
    assert out.read_text() == "previous fit\n"
