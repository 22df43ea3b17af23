"""Run files in CSV or Parquet: the same numbers either way, units in Parquet's schema, errors that name the place."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from refusals import cli_refusal, refuses

from isu_bench.rig.campaign import set_aside
from isu_bench.rig.errors import RunFileError
from isu_bench.rig import quantities
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.runfiles.parquet import units as parquet_units
from isu_bench.rig.runfiles.reader import read_run, read_table
from isu_bench.rig.runfiles.schema import COLUMN_UNITS
from isu_bench.rig.runfiles.writer import RunWriter, write_run
from isu_bench.rig.sensors import CHANNELS

COLUMNS = ("time_s", "stroke_mm", "force_kN", "temperature_C", "current_A")
ARGS = ("rig", "simulate", "--program", "damping", "--temperature-c", "50", "--current-a", "0", "--current-a", "1.2", "--cycles", "3")


def block(n, start=0):
    t = (start + np.arange(n)) / 1000
    return {"time_s": t, "stroke_mm": 80 * np.sin(6 * t), "force_kN": 20 + np.cos(6 * t) + 1e-13 * t,
            "temperature_C": np.full(n, 30.0), "current_A": np.full(n, 1.2)}


def sidecar():
    return {"program": "damping", "frequency_Hz": 0.955, "temperature_C": 30.0, "current_A": 1.2}


def test_every_channel_spells_a_unit_whose_factor_is_the_channels():
    assert set(COLUMN_UNITS) == set(CHANNELS)
    for name, unit in COLUMN_UNITS.items():
        dimension = quantities.dimension_of(unit)
        factor = quantities.conversion(unit, dimension).factor  # SI per column unit, from rig.quantities (pint)
        assert factor * CHANNELS[name].si_factor == pytest.approx(1.0), name


def test_parquet_round_trip_is_exact_and_keeps_the_units(tmp_path):
    data = block(1000)
    write_run(tmp_path, "r", data, sidecar(), data_format="parquet")
    assert not (tmp_path / "r.csv").exists()
    run = read_run(tmp_path / "r.parquet")
    for c in COLUMNS:
        assert np.array_equal(run.data[c].to_numpy(), data[c])
        # and without our reader: pyarrow's own
        assert np.array_equal(pq.read_table(tmp_path / "r.parquet", columns=[c]).column(c).to_numpy(), data[c]), c
    assert run.meta["data_format"] == "parquet" and run.meta["parquet"] == "r.parquet" and run.meta["samples"] == 1000
    assert "csv" not in run.meta and len(run.meta["parquet_sha256"]) == 64
    assert parquet_units(tmp_path / "r.parquet") == {"time_s": "s", "stroke_mm": "mm", "force_kN": "kN",
                                                     "temperature_C": "C", "current_A": "A"}
    schema_meta = json.loads(pq.read_schema(tmp_path / "r.parquet").metadata[b"isu-bench"])
    assert schema_meta["units"]["force_kN"] == "kN" and schema_meta["format"] == "isu-bench-run"
    # a third-party reader sees plain float64 columns
    assert pq.read_table(tmp_path / "r.parquet").schema.field("force_kN").type == pa.float64()


def test_simulate_writes_the_same_numbers_in_both_formats(tmp_path, cli):
    assert cli(*ARGS, "--out", tmp_path / "c") == 0
    assert cli(*ARGS, "--format", "parquet", "--out", tmp_path / "p") == 0
    csvs, parquets = run_paths([tmp_path / "c"]), run_paths([tmp_path / "p"])
    assert [p.suffix for p in parquets] == [".parquet"] * 2 and [p.stem for p in csvs] == [p.stem for p in parquets]
    for a, b in zip(csvs, parquets):
        ra, rb = read_run(a), read_run(b)
        assert ra.data.columns.tolist() == rb.data.columns.tolist()
        assert np.array_equal(ra.data.to_numpy(), rb.data.to_numpy())
    camp = json.loads((tmp_path / "p" / "campaign.json").read_text())
    assert camp["data_format"] == "parquet" and all("parquet" in r and "csv" not in r for r in camp["runs"])


def test_a_campaign_holds_one_format(tmp_path, cli, capsys):
    assert cli(*ARGS, "--out", tmp_path) == 0
    capsys.readouterr()
    code = cli(*ARGS, "--format", "parquet", "--out", tmp_path)
    cli_refusal(code, capsys.readouterr().err, "campaign.json", "csv", "one data format")
    assert not list(tmp_path.glob("*.parquet"))


def test_a_folder_without_campaign_json_refuses_a_complete_run_of_another_format(tmp_path, cli, capsys):
    assert cli(*ARGS, "--out", tmp_path) == 0
    (tmp_path / "campaign.json").unlink()
    capsys.readouterr()
    code = cli(*ARGS, "--format", "parquet", "--out", tmp_path)
    cli_refusal(code, capsys.readouterr().err, "data_format = 'csv'", "'parquet'", "--overwrite")


def test_parquet_errors_name_the_row(tmp_path):
    data = block(10)
    data["force_kN"][6] = np.inf
    table = pa.table({c: data[c] for c in COLUMNS})
    pq.write_table(table, tmp_path / "r.parquet")
    with refuses(RunFileError, "r.parquet", "row 7", "force_kN", "infinite"):
        read_run(tmp_path / "r.parquet")
    data = block(10)
    data["time_s"][4] = data["time_s"][3]
    pq.write_table(pa.table({c: data[c] for c in COLUMNS}), tmp_path / "t.parquet")
    with refuses(RunFileError, "t.parquet", "row 5", "time_s", "repeats"):
        read_run(tmp_path / "t.parquet")


@pytest.mark.parametrize("make, message", [
    (lambda: pa.table({"time_s": [0.0, 1.0], "stroke_mm": ["a", "b"], "force_kN": [1.0, 2.0], "temperature_C": [30.0, 30.0],
                       "current_A": [1.0, 1.0]}), ("row 1", "stroke_mm", "'a'")),
    (lambda: pa.table({"time_s": [0.0], "stroke_mm": [[1.0]], "force_kN": [1.0], "temperature_C": [30.0],
                       "current_A": [1.0]}), ("stroke_mm", "list<element: double>")),
    (lambda: pa.Table.from_arrays([pa.array([0.0]), pa.array([1.0]), pa.array([2.0])], names=["time_s", "force_kN", "force_kN"]),
     ("force_kN", "2 times")),
    (lambda: pa.table({"time_s": pa.array([], pa.float64())}), ("no data rows",)),
    (lambda: pa.Table.from_arrays([pa.array([0.0, 1.0]), pa.array([1.0, 2.0]), pa.array([1.0, 2.0]), pa.array([30.0, 30.0]),
                                   pa.array([1.0, 1.0])],
                                  schema=pa.schema([pa.field("time_s", pa.float64()), pa.field("stroke_mm", pa.float64()),
                                                    pa.field("force_kN", pa.float64(), metadata={b"unit": b"N"}),
                                                    pa.field("temperature_C", pa.float64()), pa.field("current_A", pa.float64())])),
     ("force_kN", "'N'", "'kN'")),
])
def test_bad_parquet_files_are_one_line(tmp_path, make, message):
    pq.write_table(make(), tmp_path / "bad.parquet")
    with refuses(RunFileError, *message) as err:
        read_run(tmp_path / "bad.parquet")
    assert str(err.value).startswith(str(tmp_path / "bad.parquet"))


def test_a_file_that_is_not_parquet_is_named(tmp_path):
    (tmp_path / "x.parquet").write_bytes(b"PAR1 but not really")
    with refuses(RunFileError, "x.parquet", "Parquet"):
        read_table(tmp_path / "x.parquet")


def test_read_table_gives_the_same_frame_for_both_formats_and_names_lines_for_csv(tmp_path):
    data = block(5)
    write_run(tmp_path / "c", "r", data, sidecar())
    write_run(tmp_path / "p", "r", data, sidecar(), data_format="parquet")
    c, p = read_table(tmp_path / "c" / "r.csv"), read_table(tmp_path / "p" / "r.parquet")
    assert c.index.name == "line" and c.index.tolist() == [2, 3, 4, 5, 6]
    assert p.index.name == "row" and p.index.tolist() == [1, 2, 3, 4, 5]
    assert np.array_equal(c.to_numpy(), p.to_numpy())


def test_a_csv_header_naming_a_column_twice_is_refused(tmp_path):
    path = tmp_path / "dup.csv"
    path.write_text("time_s,force_kN,stroke_mm,force_kN,temperature_C,current_A\n0,1,2,3,30,1\n")
    with refuses(RunFileError, "dup.csv", "line 1", "force_kN", "2 times", "fields 2, 4"):
        read_run(path)


def test_a_killed_parquet_recording_keeps_every_whole_block(tmp_path):
    w = RunWriter(tmp_path, "live", COLUMNS, sidecar(), data_format="parquet")
    w.append(block(300))
    w.append(block(200, start=300))
    w.append(block(100, start=500))
    w.flush()
    part = tmp_path / "live.parquet.part"
    assert part.exists() and not (tmp_path / "live.parquet").exists()
    part.write_bytes(part.read_bytes()[:-50])  # the process died while writing its last block
    campaign = {"runs": []}
    new = set_aside(tmp_path, "live", campaign, sidecar=sidecar())
    assert new == "live.incomplete-1"
    run = read_run(tmp_path / f"{new}.parquet")
    assert not run.complete and run.meta["samples"] == 500 == len(run.data)
    assert np.array_equal(run.data["force_kN"].to_numpy(), np.r_[block(300)["force_kN"], block(200, 300)["force_kN"]])
    assert "killed" in run.meta["interrupted"] and not part.exists()


def test_a_parquet_run_cut_short_is_kept_and_marked_incomplete(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with RunWriter(tmp_path, "cut", COLUMNS, sidecar(), data_format="parquet") as w:
            w.append(block(300))
            raise KeyboardInterrupt
    run = read_run(tmp_path / "cut.parquet")
    assert not run.complete and run.meta["samples"] == 300 and not (tmp_path / "cut.parquet.part").exists()


def test_a_session_records_parquet_with_the_numbers_of_a_csv_session(tmp_path, cli):
    args = ("rig", "session", "--program", "damping", "--temperature-c", "30", "--current-a", "1.2", "--cycles", "2", "--fast")
    assert cli(*args, "--out", tmp_path / "c") == 0
    assert cli(*args, "--format", "parquet", "--out", tmp_path / "p") == 0
    stem = "damping_T030C_I1.20A_F0.955Hz"
    a, b = read_run(tmp_path / "c" / f"{stem}.csv"), read_run(tmp_path / "p" / f"{stem}.parquet")
    assert b.meta["data_format"] == "parquet" and b.meta["can"]["frames_lost"] == 0 and b.complete
    assert np.array_equal(a.data.to_numpy(), b.data.to_numpy())
