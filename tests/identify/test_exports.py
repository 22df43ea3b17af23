"""Real exports as benches write them: a DAQ's raw volts with gains and pauses, imperial units, headerless
whitespace files, decimal commas with a units row, workbooks, and a lab archive read through a manifest or the
files' names. The files are simulated by tests/fixtures/exports.py from model families the tool does not fit.

Each reading is checked against the same data converted by hand (numpy on the file's own numbers), or against
the same run written in another format: the peak forces agree within 0.1 %.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dyno  # noqa: E402,F401  (tests/fixtures/dyno.py, which exports.py reads)
import exports  # noqa: E402  (tests/fixtures/exports.py)
from refusals import assert_names, refuses  # noqa: E402  (tests/fixtures/refusals.py)

from isu_bench.identify.errors import InputError  # noqa: E402
from isu_bench.identify.io.columns import ColumnMapping, unit_hint  # noqa: E402
from isu_bench.identify.io.fitfile import read_fit  # noqa: E402
from isu_bench.rig import quantities  # noqa: E402
from isu_bench.rig.errors import UnitSpellingError  # noqa: E402

LOGGER = ("--column", "time_s=Date/Time", "--gain", "force_kN=980.665 N/V", "--gain", "stroke_mm=10 mm/V")
SETTINGS = [a for c in exports.CURRENTS for a in ("--setting", f"{c:.2f} A")]


def peaks(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "peak_force.csv").set_index(["setting", "direction"]).sort_index()


def characterized(cli, capsys, out, *argv) -> pd.DataFrame:
    assert cli("identify", "characterize", *argv, "--out", out, "--quiet") == 0, capsys.readouterr().err
    return pd.read_csv(out / "peak_force.csv")


@pytest.fixture(scope="module")
def mr():
    return exports.mr_run()


def by_hand(logger: Path, folder: Path, *, swapped=False) -> list[Path]:
    """The logger's file converted the way an engineer does it in a script: skip the preamble, volts times the
    gains, cut at the pauses, one run-format CSV per segment."""
    df = pd.read_csv(logger, skiprows=7, skipinitialspace=True)
    stamps = pd.to_datetime(df["Date/Time"])
    t = (stamps - stamps.iloc[0]).dt.total_seconds().to_numpy()
    force_v, stroke_v = (df["CHANNEL1"], df["CHANNEL0"]) if swapped else (df["CHANNEL0"], df["CHANNEL1"])
    F_kN = force_v.to_numpy() * exports.FORCE_GAIN / 1e3
    x_mm = stroke_v.to_numpy() * exports.STROKE_GAIN
    cuts = [0, *(np.flatnonzero(np.diff(t) > 1.0) + 1), t.size]
    out = []
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        path = folder / f"segment{k}.csv"
        folder.mkdir(parents=True, exist_ok=True)
        pd.DataFrame({"time_s": t[a:b], "stroke_mm": x_mm[a:b], "force_kN": F_kN[a:b]}).to_csv(path, index=False)
        out.append(path)
    return out


def test_a_raw_loggers_file_with_volts_gains_and_five_settings_split_by_pauses_is_read_in_one_command(
        cli, capsys, tmp_path, mr):
    logger = exports.write_logger(mr, tmp_path / "mr" / "steps.csv")
    sheet = characterized(cli, capsys, tmp_path / "sheet", logger, *LOGGER, "--column", "force_kN=CHANNEL0@V",
                          "--column", "stroke_mm=CHANNEL1@V", "--allow-gaps", *SETTINGS)
    assert sorted(set(sheet["file"])) == [f"steps.csv[part {k}]" for k in range(1, 6)]
    assert sorted(set(sheet["setting"])) == sorted(mr.labels)
    # the same numbers converted by hand, one file per segment, each given its setting
    segments = by_hand(logger, tmp_path / "hand")
    reference = characterized(cli, capsys, tmp_path / "hand_sheet", *segments, *SETTINGS)
    ours = sheet.set_index(["setting", "direction"]).sort_index()
    theirs = reference.set_index(["setting", "direction"]).sort_index()
    assert len(ours) == len(theirs) == 10
    np.testing.assert_allclose(ours["peak_force_n"], theirs["peak_force_n"], rtol=1e-3)
    # and the force grows with the current, as the simulated damper's does (a setting per part, not one per file)
    compression = ours.xs("compression", level="direction")["peak_force_n"]
    assert np.all(np.diff(compression.loc[mr.labels].to_numpy()) > 0)


def test_a_swapped_logger_is_read_through_a_manifest_with_its_parts_and_the_notes_say_which_took_what(
        cli, capsys, tmp_path, mr):
    """The channel order swapped in the second test: the manifest maps its channels, its parts' settings and currents."""
    folder = tmp_path / "mr"
    plain = exports.write_logger(mr, folder / "steps.csv")
    swapped = exports.write_logger(mr, folder / "steps_b.csv", swapped=True)
    rows = ["file,part,column,setting,current-a",
            "steps.csv,,force_kN=CHANNEL0@V;stroke_mm=CHANNEL1@V,,",
            "steps_b.csv,,force_kN=CHANNEL1@V;stroke_mm=CHANNEL0@V,,"]
    rows += [f"{name},{k},,{label},{c}" for name in ("steps.csv", "steps_b.csv")
             for k, (label, c) in enumerate(zip(mr.labels, exports.CURRENTS), 1)]
    (folder / "manifest.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "fit.json"
    assert cli("identify", "fit", "--manifest", folder / "manifest.csv", *LOGGER, "--model", "piecewise",
               "--out", out, "--quiet") == 0, capsys.readouterr().err
    fit = read_fit(out)
    runs = fit["conditioning"]["runs"]
    assert [r["file"] for r in runs] == [f"{n}[part {k}]" for n in ("steps.csv", "steps_b.csv") for k in range(1, 6)]
    notes = fit["notes"]
    assert any(n.startswith("steps_b.csv[part 2]: given --setting 0.25 A, --current-a 0.25") for n in notes), notes
    assert any("lines 1-7 skipped: a preamble before the header (line 8)" in n for n in notes)
    (manifest,) = fit["reading"]["manifests"]
    assert manifest["kind"] == "manifest" and len(manifest["rows"]) == 12
    peak = pd.DataFrame(fit["characterisation"]["peak_force"])
    a = peak[peak.file.str.startswith("steps.csv")].set_index(["setting", "direction"]).sort_index()
    b = peak[peak.file.str.startswith("steps_b.csv")].set_index(["setting", "direction"]).sort_index()
    np.testing.assert_allclose(a["peak_force_n"], b["peak_force_n"], rtol=1e-9)
    provenance = [i["path"] for i in fit["provenance"]["inputs"]]
    assert provenance == [str(plain), str(swapped)]  # one entry per file, not per part
    # the report reads the parts again through the plan fit.json records, and shows the manifest
    assert cli("report", out, "--out", tmp_path / "report") == 0, capsys.readouterr().err
    md = (tmp_path / "report" / "report.md").read_text()
    assert "Files and their settings" in md and r"steps\_b.csv | 3 | setting 0.50 A; current-a 0.5" in md
    assert "not drawn from its file" not in md


@pytest.fixture(scope="module")
def passive():
    return exports.dyno_run(seed=7)


def test_the_same_run_in_imperial_metric_and_headerless_whitespace_gives_the_same_peak_forces(
        cli, capsys, tmp_path, passive):
    imperial = exports.write_table(passive, tmp_path / "us" / "run.csv", "imperial")
    metric = exports.write_table(passive, tmp_path / "si" / "run.csv", "metric")
    bare = exports.write_table(passive, tmp_path / "bare" / "run.txt", "headerless")
    a = characterized(cli, capsys, tmp_path / "a", imperial, "--column", "time_s=Time (s)", "--column",
                      "stroke_mm=Position (in)", "--column", "velocity_mm_s=Velocity (in/s)", "--column",
                      "force_kN=Load (kip)")
    b = characterized(cli, capsys, tmp_path / "b", metric)
    c = characterized(cli, capsys, tmp_path / "c", bare, "--names", "t,x,v,F", "--column", "time_s=t", "--column",
                      "stroke_mm=x@mm", "--column", "velocity_mm_s=v@mm/s", "--column", "force_kN=F@N")
    assert len(a) == len(b) == len(c) == 2
    for other in (a, c):
        np.testing.assert_allclose(other["peak_force_n"], b["peak_force_n"], rtol=1e-3)
        np.testing.assert_allclose(other["peak_velocity_m_s"], b["peak_velocity_m_s"], rtol=1e-3)
    # and the peaks are the simulated damper's: the table's force at the peak speed plus the gas force
    v = b.set_index("direction")["peak_velocity_m_s"]
    truth = dyno.truth_force(v.to_numpy()) + 60.0
    np.testing.assert_allclose(b.set_index("direction")["peak_force_n"], truth, rtol=0.02)


def test_a_decimal_comma_file_with_a_units_row_and_a_workbook_read_like_csv(cli, capsys, tmp_path, passive):
    comma = exports.write_table(passive, tmp_path / "de" / "lauf.csv", "decimal-comma")
    book = exports.write_table(passive, tmp_path / "xl" / "run.xlsx", "xlsx")
    a = characterized(cli, capsys, tmp_path / "a", comma, "--sep", ";", "--decimal", ",", "--column", "time_s=Zeit",
                      "--column", "stroke_mm=Weg", "--column", "force_kN=Kraft")  # units from the units row
    b = characterized(cli, capsys, tmp_path / "b", book, "--column", "time_s=Time [s]", "--column",
                      "stroke_mm=Stroke [mm]", "--column", "force_kN=Axial Force@N")
    assert len(a) == len(b) == 2
    np.testing.assert_allclose(a["peak_force_n"], b["peak_force_n"], rtol=1e-3)


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    folder = tmp_path_factory.mktemp("archive")
    files = exports.archive(folder / "dyno")
    rows = ["file,setting,setting-gas,flip,note"]
    rows += [f"dyno/{f.path.name},{f.clicks},{f.psi}psi,{'force' if f.reversed_force else ''},run {k}"
             for k, f in enumerate(files)]
    (folder / "archive.csv").write_text("\n".join(rows) + "\n")
    return folder, files


ARCHIVE = ("--column", "time_s=Time", "--column", "force_kN=Force (N)", "--column", "stroke_mm=Travel (mm)",
           "--flip", "stroke")  # the potentiometer reads extension positive in every file: one flag for all


def test_a_14_file_archive_characterizes_with_one_manifest_and_no_per_file_flags(cli, capsys, tmp_path, archive):
    folder, files = archive
    listed = characterized(cli, capsys, tmp_path / "listed", "--manifest", folder / "archive.csv", *ARCHIVE)
    assert len(listed) == 2 * len(files)
    by_file = listed.set_index(["file", "direction"]).sort_index()
    for f in files:  # every file's setting, and its sign: the table's force at the peak speed plus the gas force
        row = by_file.loc[(f.path.name, "compression")]
        assert row["setting"] == exports.setting_of(f)
        gas = f.psi * 6894.757 * exports.ROD_AREA_M2
        truth = exports.VALVINGS[f.clicks] * dyno.truth_force(row["peak_velocity_m_s"]) + gas
        assert row["peak_force_n"] == pytest.approx(truth, rel=0.02), f.path.name
    # without the manifest's flips the reversed files are refused, naming the flag that makes them dissipate
    out = tmp_path / "out" / "fit.json"
    out.parent.mkdir()
    out.write_text("previous fit\n")
    err = refused(cli, capsys, out, *[f.path for f in files], "--setting", "one", *ARCHIVE)
    assert_names(err, "returns", "--flip force")


def test_the_archives_flips_can_come_from_the_files_names_and_the_fit_takes_one_flag(cli, capsys, tmp_path, archive):
    folder, files = archive
    renamed = tmp_path / "renamed"
    renamed.mkdir()
    for f in files:  # a lab that writes the load cell's orientation into the name
        suffix = "_flip-force" if f.reversed_force else ""
        (renamed / f"{f.path.stem}{suffix}.csv").write_bytes(f.path.read_bytes())
    out = tmp_path / "fit.json"
    pattern = exports.FROM_NAME + r"(?:_flip-(?P<flip>\w+))?"
    assert cli("identify", "fit", renamed, "--from-name", pattern, *ARCHIVE, "--model", "piecewise", "--out", out,
               "--quiet") == 0, capsys.readouterr().err
    fit = read_fit(out)
    runs = {r["file"]: r for r in fit["conditioning"]["runs"]}
    assert len(runs) == 14
    for f in files:
        name = f"{f.path.stem}{'_flip-force' if f.reversed_force else ''}.csv"
        assert sorted(runs[name]["flips"]) == (["force", "stroke"] if f.reversed_force else ["stroke"]), name
    settings = {g["setting"] for g in fit["damper"]["groups"]}
    assert settings == {exports.setting_of(f) for f in files}
    (manifest,) = fit["reading"]["manifests"]
    assert manifest["kind"] == "from-name" and manifest["sha256"] is None
    sheet = characterized(cli, capsys, tmp_path / "sheet", "--manifest", folder / "archive.csv", *ARCHIVE)
    named = pd.DataFrame(fit["characterisation"]["peak_force"])
    named["file"] = named["file"].str.replace("_flip-force", "")
    a = named.set_index(["file", "direction"]).sort_index()["peak_force_n"]
    b = sheet.set_index(["file", "direction"]).sort_index()["peak_force_n"]
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy(), rtol=1e-5)  # the CSV holds 6 digits


# --- refusals: one line, exit 2, naming the place and what would be valid ---------------------------------------
def refused(cli, capsys, out, *argv) -> str:
    code = cli("identify", "fit", *argv, "--out", out)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("isu: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    assert out.read_text() == "previous fit\n"
    return err


def test_bad_calibrations_and_units_are_refused_naming_the_flag(cli, capsys, tmp_path, out, mr):
    logger = exports.write_logger(mr, tmp_path / "mr" / "steps.csv")
    volts = ("--column", "time_s=Date/Time", "--column", "force_kN=CHANNEL0@V", "--column", "stroke_mm=CHANNEL1@V")
    err = refused(cli, capsys, out, logger, *volts, "--gain", "stroke_mm=10 mm/V", "--allow-gaps")
    assert_names(err, "'CHANNEL0'", "force_kN", "V", "--gain 'force_kN=980.665 N/V'")
    err = refused(cli, capsys, out, logger, *volts, "--gain", "force_kN=abc N/V", "--gain", "stroke_mm=10 mm/V")
    assert_names(err, "--gain 'force_kN=abc N/V'", "number")
    err = refused(cli, capsys, out, logger, *volts, "--gain", "force_kN=980.665 mm/V", "--gain", "stroke_mm=10 mm/V")
    assert_names(err, "--gain force_kN=980.665 mm/V", "force")
    err = refused(cli, capsys, out, logger, "--column", "time_s=Date/Time", "--column", "force_kN=CHANNEL0@furlongz",
                  "--column", "stroke_mm=CHANNEL1@V")
    assert_names(err, "'furlongz'", "N, kN")
    err = refused(cli, capsys, out, logger, *volts, "--gain", "force_kN=980.665 N/V", "--gain", "stroke_mm=10 mm/V",
                  "--offset", "force_kN=-12")
    assert_names(err, "--offset 'force_kN=-12'", "unit")


def test_a_volts_column_declared_in_newtons_gets_a_hint_computed_from_its_size(cli, capsys, tmp_path, out, mr):
    """Declared @N, a 1.6 V peak is 1.6 N, too small: the hint names kN (which makes it plausible) and the volts'
    calibration (which a hint to kN alone would have got 2 % wrong)."""
    logger = exports.write_logger(exports.Logged(mr.t, mr.x, mr.v, mr.F * 0.5, mr.parts, mr.labels),
                                  tmp_path / "mr" / "steps.csv")
    err = refused(cli, capsys, out, logger, "--column", "time_s=Date/Time", "--column", "force_kN=CHANNEL0@N",
                  "--column", "stroke_mm=CHANNEL1@V", "--gain", "stroke_mm=10 mm/V", "--allow-gaps", *SETTINGS)
    assert_names(err, "--column 'force_kN=CHANNEL0@kN'", "@V", "--gain 'force_kN=GAIN N/V'")


def test_unit_hints_are_computed_from_the_measured_size():
    """The old hints were fixed: '@m/s' for a velocity already in m/s, '@um' for a stroke in mm declared @m."""
    velocity = ColumnMapping.parse(["velocity_mm_s=v (m/s)"]).sources(["v (m/s)"], "x.csv")["velocity_mm_s"]
    assert_names(unit_hint(velocity, 400.0, 1e-4, 100.0, what="stroke velocity", typical=0.5),
                 "--column 'velocity_mm_s=v (m/s)@mm/s'")
    stroke = ColumnMapping.parse(["stroke_mm=x@m"]).sources(["x"], "x.csv")["stroke_mm"]
    assert unit_hint(stroke, 37.0, 2.5e-4, 1.0, what="stroke", typical=0.05).startswith("in mm? declare it")
    hopeless = unit_hint(stroke, 1e12, 2.5e-4, 1.0, what="stroke", typical=0.05)
    assert hopeless.startswith("no unit of length makes it plausible")
    kelvin = ColumnMapping.parse(["temperature_C=T@C"]).sources(["T"], "x.csv")["temperature_C"]
    assert unit_hint(kelvin, 300.0, -40.0, 250.0, what="oil temperature", typical=40.0, linear=True).startswith("in K?")


def test_a_velocity_column_already_in_m_s_but_1000_times_too_large_gets_mm_s(cli, capsys, tmp_path, out, passive):
    path = tmp_path / "v" / "run.csv"
    path.parent.mkdir()
    pd.DataFrame({"t": passive.t, "x (mm)": passive.x * 1e3, "v (m/s)": passive.v * 1e3,
                  "F (N)": passive.F}).to_csv(path, index=False)
    err = refused(cli, capsys, out, path, "--column", "time_s=t", "--column", "stroke_mm=x (mm)", "--column",
                  "velocity_mm_s=v (m/s)", "--column", "force_kN=F (N)")
    assert_names(err, "run.csv", "--column 'velocity_mm_s=v (m/s)@mm/s'")


def test_manifest_and_name_mistakes_are_refused_naming_the_place(cli, capsys, tmp_path, out, archive, mr):
    folder, files = archive
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"file,setting\n{files[0].path},3 clicks\nnowhere.csv,5 clicks\n")
    err = refused(cli, capsys, out, "--manifest", manifest, *ARCHIVE)
    assert_names(err, "m.csv line 3", "'nowhere.csv'", "not found")
    manifest.write_text(f"file,settings\n{files[0].path},3 clicks\n")
    err = refused(cli, capsys, out, "--manifest", manifest, *ARCHIVE)
    assert_names(err, "m.csv", "'settings'", "file, part, setting")
    manifest.write_text(f"file,setting,current-a\n{files[0].path},3 clicks,lots\n")
    err = refused(cli, capsys, out, "--manifest", manifest, *ARCHIVE)
    assert_names(err, "m.csv line 2", "current-a", "'lots'")
    manifest.write_text(f"file,setting\n{files[0].path},3 clicks\n")
    err = refused(cli, capsys, out, "--manifest", manifest, *ARCHIVE, "--setting", "5 clicks")
    assert_names(err, "m.csv line 2", "'3 clicks'", "'5 clicks'")
    err = refused(cli, capsys, out, folder / "dyno", "--from-name", r"t(?P<test>\d+)_", *ARCHIVE)
    assert_names(err, "--from-name", "setting")
    err = refused(cli, capsys, out, folder / "dyno", "--from-name", r"t(?P<setting>\d+)_(?P<clicks>\d+)", *ARCHIVE)
    assert_names(err, "--from-name", "'clicks'")
    err = refused(cli, capsys, out, folder / "dyno", "--from-name", r"x(?P<setting>\d+)", *ARCHIVE)
    assert_names(err, "--from-name")
    logger = exports.write_logger(mr, tmp_path / "mr" / "steps.csv")
    manifest.write_text("file,part,setting\nmr/steps.csv,7,1 A\n")
    err = refused(cli, capsys, out, "--manifest", manifest, *LOGGER, "--column", "force_kN=CHANNEL0@V",
                  "--column", "stroke_mm=CHANNEL1@V")
    assert_names(err, str(logger), f"{manifest} line 2", "part 7", "5 part(s)")
    err = refused(cli, capsys, out, logger, *LOGGER, "--column", "force_kN=CHANNEL0@V", "--column",
                  "stroke_mm=CHANNEL1@V", "--allow-gaps", *SETTINGS[:6])
    assert_names(err, "3 part(s)", "5 part(s)")


def test_headers_are_matched_with_their_spaces_stripped_and_a_headerless_file_is_named(cli, capsys, tmp_path, out,
                                                                                       passive):
    path = tmp_path / "press" / "run.csv"
    path.parent.mkdir()
    pd.DataFrame({"Running Time ": passive.t, " Axial Displacement ": passive.x * 1e3,
                  "Axial Force ": passive.F}).to_csv(path, index=False)
    sheet = characterized(cli, capsys, tmp_path / "sheet", path, "--column", "time_s=Running Time", "--column",
                          "stroke_mm=Axial Displacement@mm", "--column", "force_kN=Axial Force@N")
    assert len(sheet) == 2
    bare = exports.write_table(passive, tmp_path / "bare" / "run.txt", "headerless")
    err = refused(cli, capsys, out, bare, "--column", "time_s=t")
    assert_names(err, "run.txt", "line 1", "--names 'c1,c2,c3,c4'")
    err = refused(cli, capsys, out, bare, "--names", "t,x,F", "--column", "time_s=t")
    assert_names(err, "--names", "3 name(s)", "4 field(s)")


def test_pint_converts_the_units_a_bench_spells_as_typed_in_references():
    """Each factor typed in from its definition (NIST SP 811): inch 25.4 mm, pound-force 4.4482216152605 N, ..."""
    cases = [("in", "length", 0.0254, 0.0), ("ft", "length", 0.3048, 0.0), ("um", "length", 1e-6, 0.0),
             ("lbf", "force", 4.4482216152605, 0.0), ("kip", "force", 4448.2216152605, 0.0),
             ("kgf", "force", 9.80665, 0.0), ("in/s", "speed", 0.0254, 0.0), ("psi", "pressure", 6894.757293168361, 0.0),
             ("bar", "pressure", 1e5, 0.0), ("min", "time", 60.0, 0.0), ("us", "time", 1e-6, 0.0),
             ("K", "temperature", 1.0, -273.15), ("degF", "temperature", 5 / 9, -32 * 5 / 9), ("C", "temperature", 1.0, 0.0)]
    for unit, dimension, factor, offset in cases:
        c = quantities.conversion(unit, dimension)
        assert c.factor == pytest.approx(factor, rel=1e-12), unit
        assert c.offset == pytest.approx(offset, abs=1e-9), unit
    assert quantities.to_si(212.0, "degF", "temperature") == pytest.approx(100.0, abs=1e-9)
    with refuses(UnitSpellingError, "'lb'", "lbf"):
        quantities.conversion("lb", "force")


def test_a_gain_and_an_offset_make_one_linear_map(tmp_path):
    m = ColumnMapping.parse(["force_kN=CH0@mV", "temperature_C=CH1@V"], gains=["force_kN=2 kN/V", "temperature_C=100 K/V"],
                            offsets=["force_kN=-12 N", "temperature_C=-0.1 V"])
    src = m.sources(["CH0", "CH1"], "x.csv")
    # 500 mV x 2 kN/V = 1000 N, less 12 N
    assert src["force_kN"].to_si(np.array([500.0]))[0] == pytest.approx(988.0)
    # (0.5 V - 0.1 V) x 100 K/V = 40 K above 0 C
    assert src["temperature_C"].to_si(np.array([0.5]))[0] == pytest.approx(40.0)
    assert src["force_kN"].from_si(988.0) == pytest.approx(500.0)
    with refuses(InputError, "stroke_mm", "x.csv"):
        ColumnMapping.parse(["force_kN=CH0@N"], gains=["stroke_mm=10 mm/V"]).sources(["CH0"], "x.csv")


def test_every_command_of_the_reading_page_is_one_the_command_line_takes():
    """docs/reading-your-files.md's commands are pasted by users: each parses (its flags exist, its values are valid)."""
    import re
    import shlex

    from isu_bench.cli import build_parser

    page = (Path(__file__).resolve().parents[2] / "docs" / "reading-your-files.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", page, re.S)
    commands = [c for b in blocks for c in b.replace("\\\n", " ").splitlines() if c.strip().startswith("isu ")]
    assert len(commands) >= 11
    for command in commands:
        words = shlex.split(command.split("...", 1)[0])
        args = build_parser().parse_args(words[1:])
        assert args.command == "identify", command
