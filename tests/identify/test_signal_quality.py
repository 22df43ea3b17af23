"""Motion and force quality checked before any number is published, each in a file a real bench could write.

Every file is made here, from model families the tool does not fit (tests/fixtures/dyno.py: a
production damper's table behind a series compliance; tests/fixtures/hysteretic.py: a Bouc-Wen
MR damper and a LuGre friction damper integrated with scipy's solve_ivp), with the bench's
defects; each case is read right, with what was done said in the notes, or warned of in one line
with a right answer, or refused in one line naming the file and the fix, exit 2.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from isu_bench.identify.io.fitfile import read_fit

from .test_bad_input import refused, small_runs  # noqa: F401 (small_runs: a fixture)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dyno  # noqa: E402  (tests/fixtures/dyno.py)
import hysteretic  # noqa: E402
from refusals import assert_names  # noqa: E402  (tests/fixtures/refusals.py)

READ = (*dyno.COLUMNS, "--flip", "stroke")  # the dyno's columns, its stroke recorded extension positive


def dyno_file(folder: Path, name="run", **changes) -> dyno.DynoFile:
    settings = {"frequency_hz": 2.0, "steady_cycles": 8, "seed": 3} | changes
    return dyno.make_file(dyno.DynoRun(name=name, **settings), folder)


def characterized(cli, capsys, folder: Path, *argv):
    """``isu identify characterize``: (peak_force table, conditioning's runs, stderr)."""
    code = cli("identify", "characterize", *argv, "--out", folder, "--quiet")
    err = capsys.readouterr().err
    assert code == 0, err
    return pd.read_csv(folder / "peak_force.csv"), json.loads((folder / "conditioning.json").read_text())["runs"], err


def truth_at_peaks(f: dyno.DynoFile) -> dict:
    """Per direction the true peak speed (signed) and the damper's force there (the stroke at its centre: no k x)."""
    out = {}
    for direction, sign in (("compression", 1.0), ("rebound", -1.0)):
        v = sign * f.peak_velocity[direction]
        out[direction] = (v, float(dyno.truth_force(v)) + f.run.gas_force_n)
    return out


def assert_peaks(table: pd.DataFrame, truth: dict, *, speed: float, force: float) -> None:
    for direction, (v, F) in truth.items():
        row = table[table.direction == direction].iloc[0]
        assert row.peak_velocity_m_s == pytest.approx(v, rel=speed), direction
        assert row.peak_force_n == pytest.approx(F, rel=force), direction


# --- clocks and upper bounds -------------------------------------------------------------------------------------
def test_a_clock_in_excel_serial_days_is_read_as_days(cli, capsys, tmp_path, out):
    """A spreadsheet's time column, 45426.0 + n/300/86400: characterize said 224,641 Hz and 26,314 m/s, exit 0."""
    f = dyno_file(tmp_path / "bench", frequency_hz=2.6)
    f.frame["Time"] = 45426.0 + np.arange(len(f.frame)) / f.run.rate_hz / 86400.0
    f.frame.to_csv(f.path, index=False)
    table, (run,), _ = characterized(cli, capsys, tmp_path / "sheet", f.path, *READ)
    assert run["time"]["rate_hz"] == pytest.approx(300.0, rel=1e-6)
    assert run["frequency_Hz"]["value"] == pytest.approx(2.6, rel=1e-3)
    assert_peaks(table, truth_at_peaks(f), speed=0.01, force=0.01)
    assert any("Excel serial days" in n and "2024-05-14" in n for n in run["notes"]), run["notes"]
    # declared seconds, the same stamps are a sample rate no bench logs at: refused, naming the clock
    columns = [a if a != "time_s=Time" else "time_s=Time@s" for a in READ]
    err = refused(cli, capsys, out, "identify", "fit", f.path, *columns, "--out", out)
    assert_names(err, "run.csv", "column Time", "2.592e+07 Hz", "Excel serial days", "@s")


def test_a_frequency_beyond_any_damper_test_is_refused_naming_the_time_unit(cli, capsys, tmp_path, out):
    """Millisecond numbers declared microseconds: 300 kHz is a possible logger, 2.6 kHz no damper test."""
    f = dyno_file(tmp_path / "bench", frequency_hz=2.6)
    f.frame["Time"] = np.arange(len(f.frame)) / f.run.rate_hz * 1e3
    f.frame.to_csv(f.path, index=False)
    columns = [a if a != "time_s=Time" else "time_s=Time@us" for a in READ]
    err = refused(cli, capsys, out, "identify", "characterize", f.path, *columns, "--out", tmp_path / "sheet")
    assert_names(err, "run.csv", "2600 Hz", "1000 Hz", "--column 'time_s=Time@ms'")


def test_a_speed_beyond_any_bench_is_refused(cli, capsys, tmp_path, out):
    """40 mm at 500 Hz, well sampled at 20 kHz, is 126 m/s: no bench strokes a damper so fast."""
    run = dyno.DynoRun(name="run", frequency_hz=500.0, amplitude_mm=40.0, rate_hz=20e3, steady_cycles=20, coast_s=0.01)
    t = np.arange(int((run.ramp_cycles + run.steady_cycles) / run.frequency_hz * run.rate_hz + 200)) / run.rate_hz
    x, v = dyno.motion(run, t)
    f = dyno.export(run, t, x, v, 30.0 + 2000.0 * v, tmp_path / "bench")  # a linear damper: 250 kN at 126 m/s
    f.frame["Time"] = t
    f.frame.to_csv(f.path, index=False)
    err = refused(cli, capsys, out, "identify", "characterize", f.path, *READ, "--out", tmp_path / "sheet")
    assert_names(err, "run.csv", "up to 12", "100 m/s", "40 mm at 500 Hz")


# --- the stroke's shape and sampling -----------------------------------------------------------------------------
def test_a_flat_topped_stroke_has_its_peaks_read_at_its_top_speed_with_a_warning(cli, capsys, tmp_path):
    """A sine clipped at 40 % of its amplitude: the peaks read 0.256 m/s and 1,216 N, +10 % and +13 %, no word."""
    f = dyno_file(tmp_path / "bench", shape=dyno.clipped(0.4), amplitude_mm=0.4 * 18.65, steady_cycles=10)
    table, (run,), err = characterized(cli, capsys, tmp_path / "sheet", f.path, *READ)
    assert_peaks(table, truth_at_peaks(f), speed=0.01, force=0.02)
    assert run["quality"]["sine_residual_pct"] > 15
    assert_names(err, "isu: warning: run.csv", "19", "sinusoid")


def test_an_under_sampled_square_stroke_is_refused_and_read_right_when_sampled_enough(cli, capsys, tmp_path, out):
    """Transitions of 2-3 samples at 300 Hz gave 0.855 m/s and 3,633 N where the truth there is 1,815 N, no word."""
    shape = dict(shape=dyno.squareish(30.0), amplitude_mm=5.0, frequency_hz=1.0, steady_cycles=6, coast_s=1.0)
    f = dyno_file(tmp_path / "slow", **shape)
    err = refused(cli, capsys, out, "identify", "characterize", f.path, *READ, "--out", tmp_path / "sheet")
    assert_names(err, str(f.path), "under-sampled", "Travel (mm)", "10 to 90 %", "at least 12", "record at")
    in_samples = re.search(r"10 to 90 % of its range in ([\d.]+)", err)  # the samples per transition, measured
    assert in_samples and float(in_samples.group(1)) < 4, err
    fast = dyno_file(tmp_path / "fast", rate_hz=3000.0, **shape)
    fast.frame["Time"] = np.arange(len(fast.frame)) / fast.run.rate_hz  # a 3 kHz logger's seconds
    fast.frame.to_csv(fast.path, index=False)
    table, (run,), err = characterized(cli, capsys, tmp_path / "sheet", fast.path, *READ)
    assert run["quality"]["samples_per_transition"] > 30
    assert_peaks(table, truth_at_peaks(fast), speed=0.02, force=0.02)
    assert "isu: warning: run.csv: the stroke is" in err


def test_a_fast_small_stroke_is_named_under_sampled_not_motionless(cli, capsys, tmp_path, out):
    """2 mm at 50 Hz sampled at 300 Hz was refused as 'no motion (... sensor noise only)'."""
    f = dyno_file(tmp_path / "bench", frequency_hz=50.0, amplitude_mm=1.0, steady_cycles=100, coast_s=0.5)
    err = refused(cli, capsys, out, "identify", "fit", f.path, *READ, "--out", out)
    assert_names(err, "run.csv", "Travel (mm)", "under-sampled", "about 50.", "300 Hz", "5.9", "record at 125")
    assert "no motion" not in err


def test_an_aliased_stroke_is_named_so_once_its_frequency_is_stated(cli, capsys, tmp_path, out):
    """A 290 Hz stroke at 300 Hz reads as a 10 Hz one run backwards: it got a --flip hint and nothing else."""
    f = dyno_file(tmp_path / "bench", frequency_hz=290.0, amplitude_mm=1.0, steady_cycles=600, coast_s=0.01)
    err = refused(cli, capsys, out, "identify", "characterize", f.path, *READ, "--out", tmp_path / "sheet")
    assert_names(err, "run.csv", "dissipating", "aliased", "--frequency-hz")
    err = refused(cli, capsys, out, "identify", "characterize", f.path, *READ, "--frequency-hz", "290",
                  "--out", tmp_path / "sheet")
    assert_names(err, str(f.path), "under-sampled", "290 Hz", "300 Hz", "1.03 samples per cycle", "10 Hz", "7250 Hz")


# --- spikes --------------------------------------------------------------------------------------------------------
def test_force_spikes_are_replaced_counted_and_warned_of(cli, capsys, tmp_path, out):
    """5 kN in every 50th sample: the peaks were +6.7 % and -11 % with exit 0 and no word, the fit only 'poor R^2'."""
    f = dyno_file(tmp_path / "bench", frequency_hz=2.6, steady_cycles=12)
    force = f.frame["Force (N)"].to_numpy().copy()
    force[::50] = 5000.0
    f.frame["Force (N)"] = force
    f.frame.to_csv(f.path, index=False)
    table, (run,), err = characterized(cli, capsys, tmp_path / "sheet", f.path, *READ)
    assert_peaks(table, truth_at_peaks(f), speed=0.01, force=0.01)
    assert run["quality"]["spikes"]["force"] == pytest.approx(run["window"]["samples"] / 50, abs=1)
    assert_names(err, "isu: warning: run.csv", "Force (N)", "spike(s)", "(1 in ")
    assert cli("identify", "fit", f.path, *READ, "--model", "piecewise", "--out", out, "--quiet") == 0
    fit = read_fit(out)
    assert any("spike(s)" in w for w in fit["warnings"])
    assert not any("describes these data poorly" in w or "misses the peak force" in w for w in fit["warnings"])
    assert fit["damper"]["adequacy"]["r2"] > 0.99


def test_a_few_spikes_are_a_note_and_clean_files_have_none(cli, capsys, tmp_path, small_runs):
    f = dyno_file(tmp_path / "bench", frequency_hz=2.6, steady_cycles=12)
    clean, (run,), err = characterized(cli, capsys, tmp_path / "clean", f.path, *READ)
    assert run["quality"]["spikes"] == {} and "spike" not in err
    first, last = (int(t * f.run.rate_hz) for t in f.steady)
    at = np.linspace(first + 100, last - 100, 4).astype(int)  # in the steady window
    f.frame.loc[at[:3], "Force (N)"] += [-900.0, 1500.0, 800.0]
    f.frame.loc[at[3], "Travel (mm)"] += 6.0
    f.frame.to_csv(f.path, index=False)
    table, (run,), err = characterized(cli, capsys, tmp_path / "spiked", f.path, *READ)
    assert run["quality"]["spikes"] == {"force": 3, "stroke": 1} and "spike" not in err
    assert any(n.startswith("column Force (N): 3 spike(s)") for n in run["notes"])
    assert np.allclose(table.peak_force_n, clean.peak_force_n, rtol=2e-3)
    # the twin's runs (noise, rounding, a friction's step at every turn) have none either
    _, runs, _ = characterized(cli, capsys, tmp_path / "twin", small_runs)
    assert all(r["quality"]["spikes"] == {} for r in runs)


# --- heated runs ---------------------------------------------------------------------------------------------------
# 2 Hz, the oil from 27 to 57 C, the damper 0.5 %/K weaker as it warms, a stiff loop (25 N/mm) and the fixture's
# series compliance (the force lags the speed by about 4 ms at low speed)
HEATED = dict(frequency_hz=2.0, steady_cycles=16, temperature_c=27.0, heated_to_c=57.0, temperature_coefficient=-0.005,
              stiffness_n_m=25e3, temperature_noise_k=0.3, seed=7)


def test_a_heated_runs_force_velocity_table_is_the_true_curve_per_temperature(cli, capsys, tmp_path):
    """Oil warming from 27 to 57 C: bins of 3-10 samples from parts of single cycles, biased by up to 25 %."""
    f = dyno_file(tmp_path / "bench", **HEATED)
    characterized(cli, capsys, tmp_path / "sheet", f.path, *READ)
    table = pd.read_csv(tmp_path / "sheet" / "force_velocity.csv")
    assert table.temperature_C.nunique() >= 4 and (table.cycles >= 1).all()
    truth = dyno.truth_force(table.velocity_m_s) * dyno.force_scale(f.run, table.temperature_C) + f.run.gas_force_n
    error = np.abs(table.force_n - truth)
    # 5 % of the truth; near the force's zero, 0.5 % of the curve's largest force (a load cell's full-scale accuracy)
    full_scale = table.groupby(["temperature_C", "direction"]).force_n.transform(lambda F: F.abs().max())
    within = error <= np.maximum(0.05 * np.abs(truth), 0.005 * full_scale)
    assert within.all(), table[~within]
    # the rows the loop's lag reaches (the slowest) are left out, the rest shown
    assert table.groupby(["temperature_C", "direction"]).size().min() >= 18
    # what the rows leave out: the loop's half-width, at least the stiffness's k x where the stroke turns
    assert (table.groupby(["temperature_C", "direction"]).loop_n.max() > 0.8 * 25e3 * 18.65e-3).all()


def test_a_heated_runs_peak_force_per_temperature_has_the_true_slope(cli, capsys, tmp_path):
    f = dyno_file(tmp_path / "bench", **HEATED)
    characterized(cli, capsys, tmp_path / "sheet", f.path, *READ)
    swept = pd.read_csv(tmp_path / "sheet" / "peak_force_temperature.csv")
    for direction, (v, F) in truth_at_peaks(f).items():
        rows = swept[swept.direction == direction]
        assert len(rows) >= 12 and rows.temperature_C.max() - rows.temperature_C.min() > 15
        slope, stderr = rows.slope_n_per_k.iloc[0], rows.slope_stderr_n_per_k.iloc[0]
        true_slope = (F - f.run.gas_force_n) * f.run.temperature_coefficient  # dF/dT at the peak speed
        assert abs(slope - true_slope) < max(3 * stderr, 0.05 * abs(true_slope)), (direction, slope, stderr, true_slope)
        assert stderr < 0.1 * abs(true_slope)
    assert r"force change per kelvin \[N/K\]" in (tmp_path / "sheet" / "peak_force_temperature.md").read_text()
    held = dyno_file(tmp_path / "held", frequency_hz=4.0, steady_cycles=24)
    characterized(cli, capsys, tmp_path / "held-sheet", held.path, *READ)
    assert not (tmp_path / "held-sheet" / "peak_force_temperature.csv").exists()


# --- the force where the stroke turns --------------------------------------------------------------------------------
@pytest.mark.parametrize("damper", [hysteretic.BoucWen(), hysteretic.LuGre()], ids=["bouc-wen", "lugre"])
def test_a_hysteretic_dampers_normal_loop_is_not_taken_for_reversed_signs(cli, capsys, tmp_path, damper):
    """The 'both reversed?' warning fired on 6 of 30 MR runs and 13 of 31 friction-damper runs."""
    run = dyno.DynoRun(name="run", frequency_hz=2.0, steady_cycles=8, seed=5, gas_force_n=0.0, stiffness_n_m=0.0)
    f = hysteretic.make_file(run, damper, tmp_path / "bench")
    table, (conditioned,), err = characterized(cli, capsys, tmp_path / "sheet", f.path, *READ)
    assert "warning" not in err, err
    turns = conditioned["quality"]["turns"]
    # the force at the turns is the yield force or friction of the stroke just ended, compression's and rebound's
    top = damper.yield_compression_n if isinstance(damper, hysteretic.BoucWen) else damper.coulomb_compression_n
    assert turns["top_N"] > 0.8 * top and turns["bottom_N"] < -0.8 * top
    assert conditioned["turning_force_N"] < -0.03 * table.peak_force_n.abs().max()  # what set the warning off
    assert any("the force of the stroke just ended (a hysteretic damper's friction or yield force" in n
               and "not both in tension" in n for n in conditioned["notes"]), conditioned["notes"]
