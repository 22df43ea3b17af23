"""Defects of a real bench's files that a twin's file never has, each in a file made the way such a bench writes it.

The dyno files come from tests/fixtures/dyno.py (a production damper's table behind a series
compliance: no model of the tool's); the ISU files are the twin's, spoiled as a bench spoils them.
Each case is read right, with what was done said in fit.json, or refused in one line naming the
fix, exit 2, nothing written.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from isu_bench.identify.io.fitfile import read_fit

from .test_bad_input import RUN, refused, small_runs, spoil, spoilable  # noqa: F401 (small_runs: a fixture)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dyno  # noqa: E402  (tests/fixtures/dyno.py)
from refusals import assert_names  # noqa: E402  (tests/fixtures/refusals.py)

OTHER = "damping_T080C_I1.20A_F0.955Hz"
READ = (*dyno.COLUMNS, "--flip", "stroke")  # the dyno's columns, its stroke recorded extension positive


def dyno_file(folder: Path, name="run", **changes) -> dyno.DynoFile:
    settings = {"frequency_hz": 2.0, "steady_cycles": 8, "seed": 3} | changes
    return dyno.make_file(dyno.DynoRun(name=name, **settings), folder)


def seconds(frame: pd.DataFrame) -> np.ndarray:
    stamps = pd.to_datetime(frame["Time"])
    return (stamps - stamps.iloc[0]).dt.total_seconds().to_numpy()


def fitted(cli, capsys, out, *argv) -> dict:
    assert cli("identify", "fit", *argv, "--out", out, "--quiet") == 0, capsys.readouterr().err
    return read_fit(out)


# --- time ----------------------------------------------------------------------------------------------------------
def test_millisecond_numbers_in_a_seconds_column_are_refused_naming_the_unit(cli, capsys, tmp_path, out):
    f = dyno_file(tmp_path / "bench")
    frame = f.frame.copy()
    frame["Time"] = np.round(seconds(frame) * 1e3).astype(int)  # a logger's counter of milliseconds
    frame.to_csv(f.path, index=False)
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, "--out", out)
    assert_names(err, "run.csv", "column Time", "3 s", "0.333 Hz", "10 Hz", "--column 'time_s=Time@ms'")
    columns = [a if a != "time_s=Time" else "time_s=Time@ms" for a in READ]
    fit = fitted(cli, capsys, out, f.path, *columns)
    (run,) = fit["conditioning"]["runs"]
    assert run["frequency_Hz"]["value"] == pytest.approx(2.0, rel=1e-3)
    assert run["time"]["rate_hz"] == pytest.approx(300.0, rel=1e-3)


def test_a_unit_given_to_a_date_time_column_is_refused(cli, capsys, tmp_path, out):
    f = dyno_file(tmp_path / "bench")
    columns = [a if a != "time_s=Time" else "time_s=Time@s" for a in READ]
    err = refused(cli, capsys, out, "identify", "fit", f.path, *columns, "--out", out)
    assert_names(err, "column Time", "dates", "@s")


def test_parts_between_gaps_are_fitted_apart_a_fragment_without_cycles_left_out_and_a_flip_by_file_reaches_them(
        cli, capsys, tmp_path, out):
    f = dyno_file(tmp_path / "bench", steady_cycles=16)
    t = seconds(f.frame)
    # 0-3.5 s (the ramp-up and 4.5 steady cycles), a 1 s gap, 0.33 s (less than a cycle), a 1 s gap, the rest
    keep = (t < 3.5) | ((t >= 4.5) & (t < 4.83)) | (t >= 5.83)
    f.frame[keep].to_csv(f.path, index=False)
    err = refused(cli, capsys, out, "identify", "fit", f.path, *dyno.COLUMNS, "--flip", "stroke", "--model", "piecewise",
                  "--out", out)
    assert_names(err, "run.csv", "1.0", "--allow-gaps")
    fit = fitted(cli, capsys, out, f.path, *dyno.COLUMNS, "--flip", f"stroke={f.path}", "--allow-gaps",
                 "--model", "piecewise")
    runs = fit["conditioning"]["runs"]
    assert [r["file"] for r in runs] == ["run.csv[part 1]", "run.csv[part 3]"]
    assert all(r["flips"] == ["stroke"] for r in runs)
    assert all(r["frequency_Hz"]["value"] == pytest.approx(2.0, rel=2e-3) for r in runs)
    # part 3 starts 5.83 s after the file's first sample: the window is in the file's time
    assert runs[1]["window"]["start_s"] >= 5.83
    assert any("parts without steady cycles left out: run.csv[part 2]" in n for n in fit["notes"])


# --- signs ---------------------------------------------------------------------------------------------------------
@pytest.fixture
def twin(small_runs, tmp_path):
    return spoilable(small_runs, tmp_path)


def both(folder, change):
    for stem in (RUN, OTHER):
        path = folder / f"{stem}.csv"
        df = pd.read_csv(path)
        change(df)
        df.to_csv(path, index=False)


def test_a_velocity_column_of_the_other_sign_is_refused_and_flipped_on_its_own(cli, capsys, twin):
    folder, out = twin
    both(folder, lambda df: df.__setitem__("velocity_mm_s", -df["velocity_mm_s"]))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, "column velocity_mm_s", "correlation -", "--flip velocity")
    fit = fitted(cli, capsys, out, folder, "--flip", "velocity")
    assert all(r["flips"] == ["velocity"] for r in fit["conditioning"]["runs"])


@pytest.mark.parametrize("kind, said", [
    ("metres", ("column velocity_mm_s", "mm/s", "0.000997", "@m/s")),
    ("acceleration", ("column velocity_mm_s", "the stroke is differentiated")),
])
def test_a_velocity_column_in_another_unit_or_of_another_quantity_is_refused(cli, capsys, twin, kind, said):
    """Only the sign was checked: m/s read as mm/s (or an acceleration mapped as velocity) fitted with R^2 0.9998."""
    folder, out = twin

    def spoil_velocity(df):
        if kind == "metres":
            df["velocity_mm_s"] = df["velocity_mm_s"] / 1e3
        else:  # the wheel's acceleration, in mm/s^2, under the velocity's header
            df["velocity_mm_s"] = np.gradient(df["velocity_mm_s"].to_numpy(), df["time_s"].to_numpy())

    both(folder, spoil_velocity)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, *said)


def test_a_stroke_recorded_the_other_way_turns_its_velocity_column_with_it(cli, capsys, twin):
    folder, out = twin

    def reverse(df):
        df["stroke_mm"], df["velocity_mm_s"] = -df["stroke_mm"], -df["velocity_mm_s"]

    both(folder, reverse)
    err = refused(cli, capsys, out, "identify", "fit", folder, "--out", out)
    assert_names(err, "returns", "--flip stroke")
    fit = fitted(cli, capsys, out, folder, "--flip", "stroke")
    assert fit["damper"]["adequacy"]["r2"] > 0.99


def test_stroke_and_force_both_reversed_dissipate_but_the_force_at_rest_is_flagged(cli, capsys, twin, tmp_path):
    folder, _ = twin

    def reverse(df):
        for c in ("stroke_mm", "velocity_mm_s", "force_kN"):
            df[c] = -df[c]

    both(folder, reverse)
    sheet = tmp_path / "sheet"
    assert cli("identify", "characterize", folder, "--out", sheet) == 0
    err = capsys.readouterr().err
    # the ISU's gas force (some 23 kN) pushes the rod out: read the other way it is in tension at both turns
    assert_names(err, f"isu: warning: {RUN}.csv", "(-2", "--flip stroke --flip force")
    runs = json.loads((sheet / "conditioning.json").read_text())["runs"]
    assert all(r["turning_force_N"] < -20e3 and r["warnings"] for r in runs)
    assert all(max(r["quality"]["turns"]["top_N"], r["quality"]["turns"]["bottom_N"]) < -15e3 for r in runs)


# --- a force that does not follow the motion -------------------------------------------------------------------------
@pytest.mark.parametrize("kind, what", [
    ("noise", ("run.csv", "dissipation")),
    ("constant", ("column Force (N)", "12 N", "every sample")),
    ("kilonewtons", ("column Force (N)", "1.", "--column 'force_kN=Force (N)@kN'")),
])
def test_a_force_that_is_no_damper_s_is_refused(cli, capsys, tmp_path, out, kind, what):
    f = dyno_file(tmp_path / "bench")
    frame = f.frame.copy()
    if kind == "noise":  # a load cell unplugged: its amplifier's noise
        frame["Force (N)"] = np.round(np.random.default_rng(1).normal(scale=50.0, size=len(frame)), 2)
    elif kind == "constant":
        frame["Force (N)"] = 12.0
    else:  # kilonewtons under a header that says newtons
        frame["Force (N)"] = np.round(frame["Force (N)"] / 1e3, 5)
    frame.to_csv(f.path, index=False)
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, "--out", out)
    assert_names(err, *what)


# --- steady stretches ----------------------------------------------------------------------------------------------
def test_a_program_of_two_speeds_in_one_file_is_fitted_as_two_steady_stretches(cli, capsys, tmp_path, out):
    slow = dyno_file(tmp_path / "parts", name="slow", frequency_hz=1.0, steady_cycles=8, seed=4)
    fast = dyno_file(tmp_path / "parts", name="fast", frequency_hz=2.6, steady_cycles=12, seed=5)
    t_fast = pd.to_datetime(fast.frame["Time"])
    shift = pd.to_datetime(slow.frame["Time"]).iloc[-1] + pd.Timedelta(milliseconds=3) - t_fast.iloc[0]
    second = fast.frame.assign(Time=(t_fast + shift).dt.strftime("%Y-%m-%d %H:%M:%S.%f").str[:-3])
    path = tmp_path / "bench" / "program.csv"
    path.parent.mkdir()
    pd.concat([slow.frame, second]).to_csv(path, index=False)
    fit = fitted(cli, capsys, out, path, *READ, "--model", "piecewise")
    runs = fit["conditioning"]["runs"]
    assert [r["file"] for r in runs] == ["program.csv[steady 1]", "program.csv[steady 2]"]
    assert [r["window"]["cycles"] for r in runs] == [8, 12]
    assert [r["frequency_Hz"]["value"] for r in runs] == pytest.approx([1.0, 2.6], rel=2e-3)
    assert any("2 steady stretches in one file" in n for n in fit["notes"])
    # each stretch's peak force is the production table's at its own peak velocity
    for p in fit["damper"]["adequacy"]["peaks"]:
        truth = float(dyno.truth_force(p["velocity_m_s"])) + slow.run.gas_force_n
        assert p["measured_N"] == pytest.approx(truth, rel=0.02), p


def test_a_stroke_whose_centre_steps_makes_two_stretches(cli, capsys, tmp_path, out):
    """The same amplitude about a centre 1 mm (5 % of it) higher: the tops and bottoms say it, the amplitude does not."""
    f = dyno_file(tmp_path / "bench", steady_cycles=12)
    t = seconds(f.frame)
    middle = f.steady[0] + 6 / 2.0 + 0.125  # the stroke's top, half-way through the steady cycles
    f.frame.loc[t >= middle, "Travel (mm)"] += 1.0
    f.frame.to_csv(f.path, index=False)
    fit = fitted(cli, capsys, out, f.path, *READ, "--model", "piecewise")
    runs = fit["conditioning"]["runs"]
    assert len(runs) == 2 and all(r["window"]["cycles"] >= 5 for r in runs)
    offsets = [r["stroke_zero"]["offset_mm"] for r in runs]
    assert offsets[1] - offsets[0] == pytest.approx(-1.0, abs=0.05)  # extension positive, flipped: 1 mm lower


def test_a_stroke_of_a_millimetre_is_a_run_and_one_in_metres_is_refused(cli, capsys, tmp_path, out):
    f = dyno_file(tmp_path / "bench", amplitude_mm=0.5, frequency_hz=10.0, steady_cycles=20, stroke_noise_mm=0.002)
    sheet = tmp_path / "sheet"
    assert cli("identify", "characterize", f.path, *READ, "--out", sheet) == 0, capsys.readouterr().err
    (run,) = json.loads((sheet / "conditioning.json").read_text())["runs"]
    assert run["amplitude_mm"]["value"] == pytest.approx(0.5, rel=0.02)
    frame = f.frame.copy()
    frame["Travel (mm)"] = frame["Travel (mm)"] / 1e3
    frame.to_csv(f.path, index=False)
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, "--out", out)
    assert_names(err, "Travel (mm)", "--column 'stroke_mm=Travel (mm)@m'")


@pytest.mark.parametrize("changes", [
    {"frequency_hz": 10.0, "amplitude_mm": 2.0, "rate_hz": 1000.0, "steady_cycles": 30, "stroke_noise_mm": 0.0},
    {"frequency_hz": 10.0, "amplitude_mm": 1.0, "rate_hz": 1000.0, "steady_cycles": 30, "stroke_noise_mm": 0.01},
], ids=["encoder-resolution", "noisy-small-stroke"])
def test_peaks_of_fast_small_strokes_are_read_right_in_both_directions(cli, capsys, tmp_path, changes):
    """Peaks read in half-cycles: the one at the cycles' boundary was misread by 10 %, noise lifted another by 22 %."""
    f = dyno_file(tmp_path / "bench", **changes)
    if changes["stroke_noise_mm"] == 0.0:  # an encoder's 0.01 mm steps
        f.frame["Travel (mm)"] = np.round(f.frame["Travel (mm)"], 2)
        f.frame.to_csv(f.path, index=False)
    sheet = tmp_path / "sheet"
    assert cli("identify", "characterize", f.path, *READ, "--out", sheet) == 0, capsys.readouterr().err
    table = pd.read_csv(sheet / "peak_force.csv")
    for direction, sign in (("compression", 1), ("rebound", -1)):
        row = table[table.direction == direction].iloc[0]
        v = sign * f.peak_velocity[direction]
        assert row.peak_velocity_m_s == pytest.approx(v, rel=0.02), direction
        assert row.peak_force_n == pytest.approx(float(dyno.truth_force(v)) + f.run.gas_force_n, rel=0.02), direction


# --- temperature -----------------------------------------------------------------------------------------------------
def test_a_file_held_at_27_5_C_is_one_temperature_bin(cli, capsys, tmp_path, out):
    """27.5 C lies on the edge between bins centred on multiples of 5: no stated temperature, so the bins are the data's."""
    f = dyno_file(tmp_path / "bench", temperature_c=27.5, temperature_noise_k=0.8, steady_cycles=16)
    fit = fitted(cli, capsys, out, f.path, *READ, "--model", "piecewise")
    (group,) = fit["damper"]["groups"]
    assert group["temperature_C"] == pytest.approx(27.5, abs=0.1)
    assert not any("temperature bins" in n for n in fit["notes"])


@pytest.fixture(scope="module")
def five_cycles(tmp_path_factory):
    """The twin's two 80 C runs (0 and 1.2 A), five cycles each."""
    from isu_bench.cli import main

    folder = tmp_path_factory.mktemp("five") / "runs"
    assert main(["rig", "simulate", "--program", "damping", "--out", str(folder), "--temperature-c", "80",
                 "--current-a", "0", "--current-a", "1.2", "--cycles", "5"]) == 0
    return folder


def test_a_temperature_bin_of_one_cycle_is_left_out_with_a_note(cli, capsys, five_cycles, tmp_path):
    folder, out = spoilable(five_cycles, tmp_path)

    def last_cycle_hot(df):
        df.loc[df.time_s > df.time_s.iloc[-1] - 1 / 0.955, "temperature_C"] += 15.0

    spoil(folder, lambda df: last_cycle_hot(df) or df)
    fit = fitted(cli, capsys, out, folder)
    assert [b["temperature_C"] for b in fit["damper"]["temperatures"]] == [80.0]
    assert any(f"{RUN}.csv:" in n and "near 95 C dropped (1 whole cycle(s), fewer than 2 in the bin)" in n
               for n in fit["notes"])


def test_characterize_gives_a_file_without_a_temperature_column_its_stated_temperature(cli, capsys, tmp_path):
    f = dyno_file(tmp_path / "bench")
    f.frame.drop(columns=["Temp IR (degC)"]).to_csv(f.path, index=False)
    sheet = tmp_path / "sheet"
    columns = ("--column", "time_s=Time", "--column", "force_kN=Force (N)", "--column", "stroke_mm=Travel (mm)",
               "--flip", "stroke")
    assert cli("identify", "characterize", f.path, *columns, "--temperature-c", "40", "--out", sheet) == 0, \
        capsys.readouterr().err
    table = pd.read_csv(sheet / "peak_force.csv")
    assert (table.temperature_C == 40.0).all()


# --- choices that need a unit, a unit's spring left in ---------------------------------------------------------------
@pytest.mark.parametrize("flag, value, what", [
    ("--friction", "unit", ("--friction unit", "no unit")),
    ("--cv-source", "unit", ("--cv-source unit", "no unit")),
])
def test_choices_that_name_a_units_part_are_refused_without_a_unit(cli, capsys, tmp_path, out, flag, value, what):
    f = dyno_file(tmp_path / "bench")
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, flag, value, "--out", out)
    assert_names(err, *what)


def test_a_generic_model_on_an_isu_cannot_stand_in_for_the_spring_left_in(cli, capsys, twin):
    """With --spring none the gas force (some 23 kN) stays in the force: F_0 may not take it (5 % of the largest force),
    so the fit is flagged as poor instead of passing the spring off as a load cell's zero."""
    folder, out = twin
    fit = fitted(cli, capsys, out, folder, "--model", "piecewise", "--spring", "none")
    largest = max(abs(p["measured_N"]) for p in fit["damper"]["adequacy"]["peaks"])
    F_0 = next(p for p in fit["parameters"].values() if p["symbol"] == "F_0")
    assert abs(F_0["value"]) <= 0.05 * largest * 1.001 and F_0["at_bound"]
    poor = fit["damper"]["adequacy"]["warnings"]
    assert "the piecewise model describes these data poorly" in poor[0] and "misses the peak force" in poor[1]


# --- messages ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, what", [
    (("--window-s", "inf:5"), ("--window-s inf:5", "finite")),
    (("--window-s", "2.1:3.1"), ("--window-s 2.1:3.1", "1 whole cycle(s)", "Travel (mm)", "least 2")),
    (("--flip", "force=elsewhere"), ("--flip force=elsewhere", "input files")),
])
def test_flags_that_reach_nothing_are_refused(cli, capsys, tmp_path, out, argv, what):
    f = dyno_file(tmp_path / "bench")
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, *argv, "--out", out)
    assert_names(err, *what)


# --- the report finds its runs in a folder moved whole ------------------------------------------------------------------
def test_a_report_finds_the_runs_of_a_folder_moved_whole(cli, capsys, tmp_path):
    root = tmp_path / "campaign"
    f = dyno_file(root / "runs")
    fit = root / "fit.json"
    assert cli("identify", "fit", f.path.resolve(), *READ, "--model", "piecewise", "--out", fit, "--quiet") == 0
    moved = tmp_path / "elsewhere"
    shutil.move(root, moved)
    assert not f.path.exists()
    entry = json.loads((moved / "fit.json").read_text())["provenance"]["inputs"][0]
    assert entry["from_fit"] == "runs/run.csv"
    assert cli("report", moved / "fit.json", "--out", moved / "report") == 0, capsys.readouterr().err
    html = (moved / "report" / "index.html").read_text()
    assert "not where the fit read it" not in html and (moved / "report" / "figures" / "conditioning.png").exists()


def test_a_flag_given_neither_once_nor_once_per_file_names_the_files_in_order(cli, capsys, tmp_path, out):
    folder = tmp_path / "bench"
    for k, f in enumerate((1.0, 2.0, 3.0)):
        dyno_file(folder, name=f"r{k}", frequency_hz=f)
    err = refused(cli, capsys, out, "identify", "fit", folder, *READ, "--setting", "soft", "--setting", "hard",
                  "--out", out)
    assert_names(err, "--setting", "2 times", "3 run file(s)", "r0.csv, r1.csv, r2.csv")


def test_a_window_past_the_files_end_is_one_line(cli, capsys, tmp_path, out):
    f = dyno_file(tmp_path / "bench")
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, "--window-s", "100:200", "--out", out)
    assert_names(err, "run.csv", "--window-s 100:200", "no samples", "spans 0 to")


def test_date_time_stamps_across_a_change_of_utc_offset_are_one_clock(cli, capsys, tmp_path, out):
    """ISO stamps with their offset, the clock going back an hour mid-run (a DST change): one uniform time line."""
    f = dyno_file(tmp_path / "bench")
    start = pd.Timestamp("2024-10-27 00:59:58", tz="UTC")  # 02:59:58 summer time, a second before the change
    stamps = (start + pd.to_timedelta(np.round(seconds(f.frame) * 1e3), unit="ms")).tz_convert("Europe/Berlin")
    f.frame["Time"] = [s.isoformat(timespec="milliseconds") for s in stamps]
    f.frame.to_csv(f.path, index=False)
    assert f.frame["Time"].str.endswith("+02:00").any() and f.frame["Time"].str.endswith("+01:00").any()
    fit = fitted(cli, capsys, out, f.path, *READ, "--model", "piecewise")
    assert fit["conditioning"]["runs"][0]["time"]["rate_hz"] == pytest.approx(300.0, rel=1e-3)


@pytest.mark.parametrize("rate, resolution", [(5000.0, 1e-3), (300.0, 1e-2)])
def test_stamps_rounded_coarser_than_the_sample_period_are_put_on_the_grid(cli, capsys, tmp_path, out, rate, resolution):
    """5 kHz in milliseconds (or 300 Hz in 10 ms): most steps are 0; it was refused as 'a gap of 0.001 s (inf periods)'."""
    f = dyno_file(tmp_path / "bench", rate_hz=rate, steady_cycles=6)
    f.frame["Time"] = np.round(seconds(f.frame) / resolution) * resolution
    f.frame.to_csv(f.path, index=False)
    fit = fitted(cli, capsys, out, f.path, *READ, "--model", "piecewise")
    run = fit["conditioning"]["runs"][0]
    assert run["time"]["rate_hz"] == pytest.approx(rate, rel=2e-3)
    assert run["frequency_Hz"]["value"] == pytest.approx(2.0, rel=2e-3)


def test_a_saturated_load_cell_is_flagged(cli, capsys, tmp_path, out):
    """Clipped at 1 kN, the compression peak read 1000.000 N against 1163 N, with R^2 0.99997 and no word."""
    f = dyno_file(tmp_path / "bench", frequency_hz=2.6, steady_cycles=12)
    f.frame["Force (N)"] = np.minimum(f.frame["Force (N)"], 1000.0)
    f.frame.to_csv(f.path, index=False)
    assert cli("identify", "fit", f.path, *READ, "--model", "piecewise", "--out", out) == 0
    err = capsys.readouterr().err
    assert_names(err, "isu: warning: run.csv", "column Force (N)", "1000 N")
    assert any("saturated load cell" in w for w in read_fit(out)["warnings"])
    f2 = dyno_file(tmp_path / "clean", frequency_hz=2.6, steady_cycles=12)  # the same run unclipped: no such word
    assert cli("identify", "fit", f2.path, *READ, "--model", "piecewise", "--out", out) == 0
    assert not any("saturated" in w for w in read_fit(out)["warnings"])


def test_an_isus_absolute_potentiometer_is_zeroed_before_its_travel_is_checked(cli, capsys, twin):
    """An ISU bench's stroke read 250 mm off its static position was refused as 'another unit? declare @um'."""
    folder, out = twin
    both(folder, lambda df: df.__setitem__("stroke_mm", df["stroke_mm"] + 250.0))
    err = refused(cli, capsys, out, "identify", "fit", folder, "--stroke-zero", "none", "--out", out)
    assert_names(err, "--stroke-zero mean", "offset 0 mm", "-100 to 100 mm")
    fit = fitted(cli, capsys, out, folder)
    assert all(r["stroke_zero"]["offset_mm"] == pytest.approx(250.0, abs=0.5) for r in fit["conditioning"]["runs"])


def test_a_wrong_pre_charge_is_named_by_the_pressure_column(cli, capsys, twin):
    """The sidecar says 6 MPa, the runs were made at 7.1: the warning named a better model instead of the spring."""
    folder, out = twin
    for stem in (RUN, OTHER):
        path = folder / f"{stem}.json"
        meta = json.loads(path.read_text())
        meta["precharge_main_MPa"] = 6.0
        path.write_text(json.dumps(meta))
    fit = fitted(cli, capsys, out, folder)
    said = [w for w in fit["warnings"] if "p_main column is more than 2 % from the spring model's pressure" in w]
    assert said and "the pre-charge (--precharge-main-mpa, the sidecar's)" in said[0]


def test_values_per_file_with_a_folder_are_refused_and_with_files_said_file_by_file(cli, capsys, tmp_path, out):
    """A folder's files come sorted (click_10 before click_2): '2 clicks' went to click_10.csv without a word."""
    folder = tmp_path / "bench"
    for clicks, f in ((1, 1.0), (2, 2.0), (10, 3.0)):
        dyno_file(folder, name=f"click_{clicks}", frequency_hz=f)
    settings = ("--setting", "1 click", "--setting", "2 clicks", "--setting", "10 clicks")
    err = refused(cli, capsys, out, "identify", "fit", folder, *READ, *settings, "--out", out)
    assert_names(err, "--setting", "(click_1.csv, click_10.csv, click_2.csv)")
    files = [folder / f"click_{k}.csv" for k in (1, 2, 10)]
    fit = fitted(cli, capsys, out, *files, *READ, *settings, "--model", "piecewise")
    assert "click_10.csv: given --setting 10 clicks" in fit["notes"]
    assert {g["setting"]: g["runs"] for g in fit["damper"]["groups"]}["10 clicks"] == ["click_10.csv"]


def test_the_force_velocity_table_keeps_a_warm_file_and_a_cold_one_apart(cli, capsys, tmp_path):
    """One setting at 25 and at 70 C: the curve blended them (943 N where the files hold 1112 and 748 N)."""
    folder = tmp_path / "bench"
    dyno_file(folder, name="cold", temperature_c=25.0, steady_cycles=10)
    dyno_file(folder, name="warm", temperature_c=70.0, steady_cycles=10, seed=5)
    sheet = tmp_path / "sheet"
    assert cli("identify", "characterize", folder, *READ, "--out", sheet) == 0, capsys.readouterr().err
    table = pd.read_csv(sheet / "force_velocity.csv")
    assert list(table.columns) == ["setting", "temperature_C", "direction", "velocity_m_s", "force_n", "force_std_n",
                                   "force_stderr_n", "loop_n", "samples", "cycles"]
    assert sorted(table.temperature_C.round().unique()) == [25.0, 70.0]
    for _, curve in table.groupby("temperature_C"):
        assert (curve.samples > 0).all() and set(curve.direction) == {"compression", "rebound"}


def test_a_report_does_not_draw_a_file_changed_since_the_fit(cli, capsys, tmp_path):
    root = tmp_path / "campaign"
    f = dyno_file(root / "runs")
    fit = root / "fit.json"
    assert cli("identify", "fit", f.path, *READ, "--model", "piecewise", "--out", fit, "--quiet") == 0
    f.frame.iloc[: len(f.frame) // 2].to_csv(f.path, index=False)  # another run under the same name
    assert cli("report", fit, "--out", root / "report") == 0
    html = (root / "report" / "index.html").read_text()
    assert "run.csv: not drawn from its file (it has changed since the fit read it" in html
    assert not (root / "report" / "figures" / "conditioning.png").exists()


@pytest.mark.parametrize("kind, said", [
    ("tabs", "fields separated by tabs, not ',': read so"),
    ("preamble", "lines 1-3 skipped: a preamble before the header (line 4); --skip-rows 3 says so"),
    ("units row", "line 2 read as the units row (N, mm, degC)"),
])
def test_a_loggers_export_is_read_saying_how(cli, capsys, tmp_path, out, kind, said):
    """Tabs, a preamble and a units row were refused with "delete them": each is read now, and the fit's notes say how."""
    f = dyno_file(tmp_path / "bench")
    frame = f.frame.copy()
    if kind == "tabs":
        frame.to_csv(f.path, index=False, sep="\t")
    elif kind == "preamble":
        f.path.write_text("Bench 3 export\nOperator: A. N. Other\n\n" + frame.to_csv(index=False))
    else:
        units = pd.DataFrame([{"Time": "", "Force (N)": "N", "Travel (mm)": "mm", "Temp IR (degC)": "degC"}])
        pd.concat([units, frame.astype(str)]).to_csv(f.path, index=False)
    fit = fitted(cli, capsys, out, f.path, *READ, "--model", "piecewise")
    assert any(said in n for n in fit["notes"]), fit["notes"]
    (run,) = fit["conditioning"]["runs"]
    assert run["frequency_Hz"]["value"] == pytest.approx(2.0, rel=2e-3)


def test_a_loggers_low_rate_channel_gets_the_fix_named(cli, capsys, tmp_path, out):
    f = dyno_file(tmp_path / "bench")
    frame = f.frame.copy()
    frame["Temp IR (degC)"] = frame["Temp IR (degC)"].where(frame.index % 10 == 0)
    frame.to_csv(f.path, index=False)
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, "--out", out)
    assert_names(err, "run.csv", "Temp IR (degC)", "NaN", "90%")


def test_a_windows_1252_header_is_read(cli, capsys, tmp_path, out):
    """'Temp (°C)' saved by a European spreadsheet in Windows-1252 was 'not a text CSV file'."""
    f = dyno_file(tmp_path / "bench")
    f.frame.rename(columns={"Temp IR (degC)": "Temp (°C)"}).to_csv(f.path, index=False, encoding="cp1252")
    columns = [a if a != "temperature_C=Temp IR (degC)" else "temperature_C=Temp (°C)" for a in READ]
    fit = fitted(cli, capsys, out, f.path, *columns, "--model", "piecewise")
    assert fit["damper"]["groups"][0]["temperature_C"] == pytest.approx(27.0, abs=0.5)


def test_duplicated_rows_are_named_as_such(cli, capsys, tmp_path, out):
    f = dyno_file(tmp_path / "bench")
    frame = pd.concat([f.frame.iloc[:700], f.frame.iloc[699:700], f.frame.iloc[700:]])
    frame.to_csv(f.path, index=False)
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, "--out", out)
    assert_names(err, "run.csv", "line 702", "repeats", "1 such row(s)")


def test_friction_unit_with_a_generic_model_on_an_isu_says_what_was_fitted(cli, capsys, twin):
    """--friction unit was silently turned into a fit for a generic model, and the record said 'the unit's F_c'."""
    folder, out = twin
    fit = fitted(cli, capsys, out, folder, "--model", "piecewise", "--friction", "unit")
    assert fit["method"]["damper"]["separation"]["friction"].startswith("fitted with the model: F_c tanh(v/v_s)")
    assert "--friction unit is not a mode of the piecewise model (it takes fit, none): it fits its own friction (fit)" \
        in fit["notes"]
