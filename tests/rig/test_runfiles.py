"""The run file format: atomic writes, incomplete runs kept, and bad files named precisely."""

import csv as csv_module
import hashlib
import json

import numpy as np
import pytest
from refusals import refuses

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.runfiles.writer import RunWriter, write_run

COLUMNS = ("time_s", "stroke_mm", "force_kN", "temperature_C", "current_A")


def block(n, start=0):
    t = (start + np.arange(n)) / 1000
    return {"time_s": t, "stroke_mm": 80 * np.sin(6 * t), "force_kN": 20 + np.cos(6 * t), "temperature_C": np.full(n, 30.0),
            "current_A": np.full(n, 1.2)}


def sidecar():
    return {"program": "damping", "frequency_Hz": 0.955, "temperature_C": 30.0, "current_A": 1.2}


def test_round_trip_is_exact(tmp_path):
    data = block(1000)
    data["force_kN"] = data["force_kN"] + 1e-13 * np.arange(1000)  # full float precision survives
    write_run(tmp_path, "r", data, sidecar())
    run = read_run(tmp_path / "r.csv")
    for c in COLUMNS:
        assert np.array_equal(run.data[c].to_numpy(), data[c])
    assert run.meta["complete"] is True and run.meta["samples"] == 1000
    assert run.si("stroke_mm") == pytest.approx(data["stroke_mm"] / 1e3)
    # read back without our reader: the standard library's csv and float(), and the file's SHA-256 by hashlib
    with open(tmp_path / "r.csv", newline="") as f:
        rows = list(csv_module.DictReader(f))
    assert list(rows[0]) == list(COLUMNS) and len(rows) == 1000
    for c in COLUMNS:
        assert np.array_equal([float(r[c]) for r in rows], data[c]), c
    sidecar_meta = json.loads((tmp_path / "r.json").read_text())
    assert sidecar_meta["csv_sha256"] == hashlib.sha256((tmp_path / "r.csv").read_bytes()).hexdigest()


def test_a_run_cut_short_keeps_every_sample_and_is_marked_incomplete(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with RunWriter(tmp_path, "cut", COLUMNS, sidecar()) as w:
            w.append(block(300))
            w.append(block(200, start=300))
            raise KeyboardInterrupt
    meta = json.loads((tmp_path / "cut.json").read_text())
    assert meta["complete"] is False and meta["samples"] == 500
    assert len(read_run(tmp_path / "cut.csv").data) == 500
    assert not list(tmp_path.glob("*.part")) and not list(tmp_path.glob(".*tmp"))


def test_while_streaming_only_a_part_file_exists(tmp_path):
    w = RunWriter(tmp_path, "live", COLUMNS, sidecar())
    w.append(block(10))
    assert (tmp_path / "live.csv.part").exists() and not (tmp_path / "live.csv").exists()
    w.close(complete=True)
    w.close(complete=False)  # idempotent
    assert json.loads((tmp_path / "live.json").read_text())["complete"] is True


def csv(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, message",
    [
        ("", ("empty",)),
        ("time_s,stroke_mm,force_kN,temperature_C,current_A\n", ("no data rows",)),
        ("time_s,stroke_mm,force_kN,current_A\n0,1,2,3\n", ("temperature_C",)),
        ("time_s,stroke_mm,force_kN,temperature_C,current_A\n0,1,2,30,1\n0.001,x,2,30,1\n", ("line 3", "stroke_mm", "'x'")),
        ("time_s,stroke_mm,force_kN,temperature_C,current_A\n0,1,2,30,1\n0.001,1,,30,1\n", ("line 3", "force_kN", "NaN")),
        ("time_s,stroke_mm,force_kN,temperature_C,current_A\n0,1,inf,30,1\n", ("line 2", "force_kN", "infinite")),
        ("time_s,stroke_mm,force_kN,temperature_C,current_A\n0,1,2,30,1\n0.002,1,2,30,1\n0.001,1,2,30,1\n",
         ("line 4", "time_s", "backwards")),
        ("time_s,stroke_mm,force_kN,temperature_C,current_A\n0,1,2,30,1\n0,1,2,30,1\n", ("line 3", "time_s", "repeats")),
        ("a,b\n1,2,3\n", ("line 2", "CSV")),
    ],
)
def test_bad_csv_files_are_named_with_line_and_column(tmp_path, text, message):
    with refuses(RunFileError, "bad.csv", *message):
        read_run(csv(tmp_path, text))


def test_bad_sidecar_and_missing_paths(tmp_path):
    good = csv(tmp_path, "time_s,stroke_mm,force_kN,temperature_C,current_A\n0,1,2,30,1\n", "r.csv")
    (tmp_path / "r.json").write_text("{not json")
    with refuses(RunFileError, "r.json", "JSON"):
        read_run(good)
    with refuses(RunFileError, str(tmp_path / "nowhere"), "no such file"):
        run_paths([tmp_path / "nowhere"])


def test_line_numbers_count_blank_lines(tmp_path):
    header = "time_s,stroke_mm,force_kN,temperature_C,current_A\n"
    with refuses(RunFileError, "line 5", "stroke_mm", "'x'"):
        read_run(csv(tmp_path, header + "0,1,2,30,1\n\n\n0.001,x,2,30,1\n"))
    with refuses(RunFileError, "line 4", "time_s", "repeats"):
        read_run(csv(tmp_path, header + "0,1,2,30,1\n\n0,1,2,30,1\n"))
