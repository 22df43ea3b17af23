"""Bad or incomplete stiffness runs: the damping fit's clear errors (one line, the place, exit 2, nothing written)."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest


from .test_bad_input import refused, small_runs, spoilable  # noqa: F401 (small_runs: a fixture)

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
    (lambda df: df.drop(columns=["force_kN"]), (f"{RUN}.csv: missing column(s) force_kN for a stiffness run",
                                                "--column force_kN=NAME")),
    (_set("force_kN", 99, np.nan), (f"{RUN}.csv: line 101, column force_kN", "empty or NaN")),
    (_set("stroke_mm", 99, np.inf), (f"{RUN}.csv: line 101, column stroke_mm", "infinite")),
    (_backwards, ("line 302, column time_s: time runs backwards",)),
    (_scaled("stroke_mm", 1e-3), ("column stroke_mm", "a stiffness run sweeps tens of millimetres", "@m")),
    (_still, ("column stroke_mm: the run has no motion", "a stiffness run must move the wheel")),
    (_scaled("force_kN", 1e3), ("column force_kN", "in N? declare it: --column 'force_kN=force_kN@N'")),
    (_scaled("p_main_MPa", 1e6), ("column p_main_MPa", "is outside 0 to 200 MPa", "in Pa? declare it",
                                  "p_main_MPa=p_main_MPa@Pa")),
], ids=["missing column", "NaN", "inf", "time backwards", "stroke in metres", "no motion", "force in newtons",
        "pressure in pascals"])
def test_a_bad_stiffness_run_is_refused_naming_the_place(cli, capsys, stiffness, change, messages):
    folder, out = stiffness
    spoil(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    for message in messages:
        assert message in err


def test_an_empty_stiffness_file(cli, capsys, stiffness):
    folder, out = stiffness
    (folder / f"{RUN}.csv").write_text("")
    assert f"{RUN}.csv: the file is empty" in refused(cli, capsys, out, "identify", "fit", folder, "--out", out)


def test_the_main_precharge_must_be_stated(cli, capsys, stiffness):
    folder, out = stiffness
    side(folder, lambda meta: meta.pop("precharge_main_MPa"))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert f"{RUN}.csv: no main chamber pre-charge for this stiffness run" in err and "--precharge-main-mpa" in err


@pytest.mark.parametrize("flags, change, message", [
    (("--precharge-main-mpa", "7.1"), None, "conflicting conditions: --precharge-main-mpa gives 7.1 MPa but the sidecar "
                                            "says precharge_main_MPa = 9.5"),
    ((), lambda meta: meta.update(precharge_sub_MPa=9.0), "main pre-charge 9.5 MPa (from the sidecar) must be below the "
                                                          "sub chamber's 9 MPa"),
    (("--frequency-hz", "0.5"), None, "conflicting conditions: --frequency-hz gives 0.5 Hz but the sidecar says "
                                      "frequency_Hz = 0.955"),
], ids=["pre-charge flag against sidecar", "main above sub", "frequency flag against sidecar"])
def test_conflicting_stiffness_conditions(cli, capsys, stiffness, flags, change, message):
    folder, out = stiffness
    if change:
        side(folder, change)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out, *flags)
    assert message in err


def test_the_identified_spring_for_the_damper_needs_a_law(cli, capsys, stiffness, small_runs, tmp_path):
    folder, out = stiffness
    one = tmp_path / "one"
    one.mkdir()
    for suffix in (".csv", ".json"):
        shutil.copy(folder / f"{RUN}{suffix}", one / f"{RUN}{suffix}")
    err = refused(cli, capsys, out, "identify", "fit", small_runs, one, "--out", out, "--spring", "stiffness-runs")
    assert "--spring stiffness-runs: the law needs m at two frequencies or more; the runs give 1" in err
    err = refused(cli, capsys, out, "identify", "fit", small_runs, "--out", out, "--spring", "stiffness-runs")
    assert "no stiffness runs among the inputs" in err


def test_an_incomplete_stiffness_run_with_one_steady_cycle_is_refused_naming_it(cli, capsys, stiffness):
    folder, out = stiffness
    spoil(folder, lambda df: df.iloc[: len(df) * 3 // 4])  # cut short in its third cycle: the fade-in and one more
    side(folder, lambda meta: meta.update(complete=False))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert f"{RUN}.csv: no 2 steady cycles in a row" in err and "at least 2 whole cycles" in err and "--window-s" in err


def test_nothing_to_fit(cli, capsys, tmp_path):
    out = tmp_path / "out" / "fit.json"
    out.parent.mkdir()
    out.write_text("previous fit\n")
    empty = tmp_path / "empty"
    empty.mkdir()
    err = refused(cli, capsys, out, "identify", "fit", empty, "--out", out)
    assert "no run files" in err or "nothing to fit" in err
