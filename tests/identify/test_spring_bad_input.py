"""Bad or incomplete stiffness runs: the damping fit's clear errors (one line, the place, exit 2, nothing written)."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest


from .test_bad_input import refused, small_runs, spoilable  # noqa: F401 (small_runs: a fixture)
from refusals import assert_names

RUN = "stiffness_P09.5MPa_F0.955Hz"


@pytest.fixture(scope="session")
def small_stiffness(tmp_path_factory, cli):
    """Stiffness runs at 9.5 MPa, 0.955 and 1.952 Hz, the fade-in and one cycle, the bench's noise."""
    out = tmp_path_factory.mktemp("small_stiffness") / "stiffness"
    assert cli("rig", "simulate", "--program", "stiffness", "--out", out, "--precharge-main-mpa", "9.5",
               "--frequency-hz", "0.955", "--frequency-hz", "1.952", "--cycles", "3") == 0
    return out


@pytest.fixture
def stiffness(small_stiffness, tmp_path):
    return spoilable(small_stiffness, tmp_path, "stiffness")


def spoil(folder, change):
    path = folder / f"{RUN}.csv"
    df = change(pd.read_csv(path))
    if df is not None:
        df.to_csv(path, index=False)


def side(folder, change):
    path = folder / f"{RUN}.json"
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))


def _set(column, row, value):
    def change(df):
        df[column] = df[column].astype(object)
        df.loc[row, column] = value
        return df
    return change


def _scaled(column, factor):
    def change(df):
        df[column] = df[column] * factor
        return df
    return change


def _backwards(df):
    df.loc[300, "time_s"] = df.loc[299, "time_s"] - 0.01
    return df


def _still(df):
    df["stroke_mm"] = np.round(np.random.default_rng(0).normal(0.0, 0.02, len(df)), 2)
    return df


@pytest.mark.parametrize("change, messages", [
    (lambda df: df.drop(columns=["force_kN"]), (f"{RUN}.csv", "force_kN", "stiffness run", "--column force_kN=NAME")),
    (_set("force_kN", 99, np.nan), (f"{RUN}.csv", "line 101", "force_kN", "NaN")),
    (_set("stroke_mm", 99, np.inf), (f"{RUN}.csv", "line 101", "stroke_mm", "infinite")),
    (_backwards, (f"{RUN}.csv", "line 302", "time_s", "backwards")),
    (_scaled("stroke_mm", 1e-3), (f"{RUN}.csv", "column stroke_mm", "@m")),
    (_still, (f"{RUN}.csv", "column stroke_mm", "no motion")),
    (_scaled("force_kN", 1e3), (f"{RUN}.csv", "column force_kN", "--column 'force_kN=force_kN@N'")),
    (_scaled("p_main_MPa", 1e6), (f"{RUN}.csv", "column p_main_MPa", "0 to 200 MPa", "p_main_MPa=p_main_MPa@Pa")),
], ids=["missing column", "NaN", "inf", "time backwards", "stroke in metres", "no motion", "force in newtons",
        "pressure in pascals"])
def test_a_bad_stiffness_run_is_refused_naming_the_place(cli, capsys, stiffness, change, messages):
    folder, out = stiffness
    spoil(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, *messages)


def test_an_empty_stiffness_file(cli, capsys, stiffness):
    folder, out = stiffness
    (folder / f"{RUN}.csv").write_text("")
    assert_names(refused(cli, capsys, out, "identify", "fit", folder, "--out", out), f"{RUN}.csv", "empty")


def test_the_main_precharge_must_be_stated(cli, capsys, stiffness):
    folder, out = stiffness
    side(folder, lambda meta: meta.pop("precharge_main_MPa"))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "pre-charge", "--precharge-main-mpa")


@pytest.mark.parametrize("flags, change, message", [
    (("--precharge-main-mpa", "7.1"), None, ("--precharge-main-mpa", "7.1 MPa", "precharge_main_MPa = 9.5")),
    ((), lambda meta: meta.update(precharge_sub_MPa=9.0), ("9.5 MPa", "sidecar", "9 MPa")),
    (("--frequency-hz", "0.5"), None, ("--frequency-hz", "0.5 Hz", "frequency_Hz = 0.955")),
], ids=["pre-charge flag against sidecar", "main above sub", "frequency flag against sidecar"])
def test_conflicting_stiffness_conditions(cli, capsys, stiffness, flags, change, message):
    folder, out = stiffness
    if change:
        side(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out, *flags)
    assert_names(err, f"{RUN}.csv", *message)


def test_the_identified_spring_for_the_damper_needs_a_law(cli, capsys, stiffness, small_runs, tmp_path):
    folder, out = stiffness
    one = tmp_path / "one"
    one.mkdir()
    for suffix in (".csv", ".json"):
        shutil.copy(folder / f"{RUN}{suffix}", one / f"{RUN}{suffix}")
    err = refused(cli, capsys, out, "identify", "fit", small_runs, one, "--out", out, "--spring", "stiffness-runs")
    assert_names(err, "--spring stiffness-runs", "two frequencies", "give 1")
    err = refused(cli, capsys, out, "identify", "fit", small_runs, "--out", out, "--spring", "stiffness-runs")
    assert_names(err, "--spring stiffness-runs", "no stiffness runs")


def test_an_incomplete_stiffness_run_with_one_steady_cycle_is_refused_naming_it(cli, capsys, stiffness):
    folder, out = stiffness
    spoil(folder, lambda df: df.iloc[: len(df) * 3 // 4])  # cut short in its third cycle: the fade-in and one more
    side(folder, lambda meta: meta.update(complete=False))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, f"{RUN}.csv", "2 steady cycles", "--window-s")


def test_nothing_to_fit(cli, capsys, tmp_path):
    out = tmp_path / "out" / "fit.json"
    out.parent.mkdir()
    out.write_text("previous fit\n")
    empty = tmp_path / "empty"
    empty.mkdir()
    err = refused(cli, capsys, out, "identify", "fit", empty, "--out", out)
    assert_names(err, str(empty))
