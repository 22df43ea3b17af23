"""Run files and inputs under hostile conditions: line ends, encodings, sizes, special files, paths, bytes.

Each case was a traceback, a hang, a file replaced or a file that other tools misread; each is
now read right or refused in one line that names the place.
"""

from __future__ import annotations

import codecs
import json
import math
import os
import re
import stat
import threading
import warnings

import numpy as np
import pandas as pd
import pytest
from refusals import assert_names, cli_refusal, refuses

from isu_bench.rig.campaign import read_campaign, run_campaign, run_paths
from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import MAX_INPUT_ENV, read_bytes, write_bytes, write_json
from isu_bench.rig.runfiles.reader import read_run, read_table
from isu_bench.rig.runfiles.writer import RunWriter, write_run
from isu_bench.rig.runspec import RunSpec

HEADER = "Time,Force (N),Travel (mm)"
DAMPING = RunSpec("damping", 30.0, current_A=0.0, amplitude_mm=80.0, frequency_Hz=0.955, cycles=2)
DYNO = ["--column", "time_s=Time", "--column", "force_kN=Force (N)", "--column", "stroke_mm=Travel (mm)"]


@pytest.fixture(scope="module")
def isu_twin():
    from isu_bench.rig.model import Isu
    from isu_bench.rig.unit import load_unit

    return Isu(load_unit())


def dyno_lines(n=1500, *, rate=300.0, time=None):
    """A 2 Hz, 40 mm stroke with a force that follows its speed: lines of the file, header first."""
    lines = [HEADER]
    for i in range(n):
        t = i / rate if time is None else time
        phase = 2 * math.pi * 2.0 * i / rate
        lines.append(f"{t:.6f},{800 * math.cos(phase):.3f},{40 * math.sin(phase):.3f}")
    return lines


def expected_frame(lines):
    rows = [list(map(float, line.split(","))) for line in lines[1:]]
    return pd.DataFrame(rows, columns=lines[0].split(","))


# --- line ends, encodings, long fields, quotes (reading a header) ------------------------------
def test_cr_only_line_ends_are_read_as_lines(tmp_path):
    lines = dyno_lines(50)
    path = tmp_path / "mac.csv"
    path.write_bytes(("\r".join(lines) + "\r").encode())
    df = read_table(path)
    pd.testing.assert_frame_equal(df.reset_index(drop=True), expected_frame(lines))
    assert df.index[0] == 2 and df.index[-1] == 51  # lines counted as the file's CR-ended lines


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be", "utf-32", "utf-32-le", "utf-8-sig"])
def test_wide_encodings_with_or_without_a_byte_order_mark_are_read(tmp_path, encoding):
    lines = dyno_lines(40)
    path = tmp_path / f"{encoding}.csv"
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode(encoding))
    assert (codecs.BOM_UTF16_LE in path.read_bytes()[:4]) == (encoding in ("utf-16", "utf-32"))  # "utf-16" writes a BOM
    df = read_table(path)
    pd.testing.assert_frame_equal(df.reset_index(drop=True), expected_frame(lines))


def test_a_header_field_over_the_csv_modules_limit_is_one_line_naming_it(tmp_path):
    path = tmp_path / "long.csv"
    lines = dyno_lines(20)
    path.write_text(lines[0] + "," + "x" * 140_000 + "\n" + "\n".join(line + ",1" for line in lines[1:]) + "\n")
    with refuses(RunFileError, path.name, "line 1", "field 4", "140,000 characters"):
        read_table(path)


def test_an_unterminated_quote_on_line_101_is_named(tmp_path):
    lines = dyno_lines(30_000)  # what follows the quote is longer than the csv module's field limit
    lines[100] = '"' + lines[100]
    path = tmp_path / "quote.csv"
    path.write_text("\n".join(lines) + "\n")
    with refuses(RunFileError, "quote.csv", "line 101", "double quote") as info:
        read_table(path)
    assert "\n" not in str(info.value)


def test_header_troubles_are_one_line_from_the_command_line(tmp_path, cli, capsys):
    lines = dyno_lines(30_000)
    lines[100] = '"' + lines[100]
    (tmp_path / "quote.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "long.csv").write_text(HEADER + "," + "y" * 200_000 + "\n1,2,3,4\n")
    (tmp_path / "mac.csv").write_bytes(("\r".join(dyno_lines(3000)) + "\r").encode())
    capsys.readouterr()
    for name, code, facts in (("quote.csv", 2, ("quote.csv", "line 101")), ("long.csv", 2, ("long.csv", "line 1", "field 4")),
                              ("mac.csv", 0, ())):
        result = cli("identify", "characterize", tmp_path / name, *DYNO, "--out", tmp_path / f"{name}.out")
        err = capsys.readouterr().err
        if code:
            cli_refusal(result, err, *facts)
        else:
            assert result == 0, err


# --- identical time stamps --------------------------------------------------------------------
def test_identical_time_stamps_name_the_repeated_time_without_a_warning(tmp_path, cli, capsys):
    path = tmp_path / "same.csv"
    path.write_text("\n".join(dyno_lines(3000, time=1.0)) + "\n")
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would be an error here
        for command in ("characterize", "fit"):
            out = tmp_path / f"{command}.out"
            assert cli("identify", command, path, *DYNO, "--out", out) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1
            assert_names(err[0], "line 3", "column Time", "1 then 1 s")
            assert "steady" not in err[0] and not out.exists()


# --- size, shape and special files ------------------------------------------------------------
def test_a_file_over_the_input_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = tmp_path / "big.csv"
    path.write_text("\n".join(dyno_lines(3000)) + "\n")  # about 80 kB
    monkeypatch.setenv(MAX_INPUT_ENV, "0.05")  # 50 kiB
    with refuses(RunFileError, path.name, "0.05 MiB", f"{MAX_INPUT_ENV}=1"):
        read_bytes(path)
    monkeypatch.setenv(MAX_INPUT_ENV, "1")
    assert len(read_table(path)) == 3000
    monkeypatch.setenv(MAX_INPUT_ENV, "lots")
    with refuses(RunFileError, MAX_INPUT_ENV, "'lots'"):
        read_bytes(path)


def test_a_file_whose_shape_needs_more_memory_than_there_is_is_refused_before_parsing(tmp_path, monkeypatch):
    import isu_bench.rig.fileio as fileio

    path = tmp_path / "wide.csv"
    path.write_text("\n".join(dyno_lines(3000)) + "\n")
    monkeypatch.setattr(fileio, "available_memory", lambda: 100_000)  # 3000 rows x 3 columns need about 250 kB
    with refuses(RunFileError, path.name, "3,001 lines", "3 columns", "MiB"):
        read_table(path)


def test_a_fifo_is_refused_at_once(tmp_path, cli, capsys):
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    with refuses(RunFileError, "fifo.csv", "FIFO"):
        read_bytes(fifo)
    capsys.readouterr()
    result = []
    worker = threading.Thread(target=lambda: result.append(cli("identify", "characterize", fifo, *DYNO, "--out",
                                                               tmp_path / "o")), daemon=True)
    worker.start()
    worker.join(30)
    if worker.is_alive():  # it opened the FIFO: let it go before failing
        with open(fifo, "wb"):
            pass
        pytest.fail("the command blocked on the FIFO")
    err = capsys.readouterr().err
    cli_refusal(result[0], err, "fifo.csv", "FIFO")


def test_a_write_never_replaces_a_special_file(tmp_path):
    fifo = tmp_path / "fit.json"
    os.mkfifo(fifo)
    with refuses(RunFileError, "fit.json", "FIFO"):
        write_json(fifo, {"a": 1})
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "target.json")  # a link is followed: the file it names is written, the link kept
    write_bytes(link, b"{}")
    assert link.is_symlink() and (tmp_path / "target.json").read_bytes() == b"{}"
    (tmp_path / "to-fifo").symlink_to(fifo)
    with refuses(RunFileError, "fit.json", "FIFO"):
        write_bytes(tmp_path / "to-fifo", b"x")
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []
    try:
        os.mknod(tmp_path / "full", stat.S_IFCHR | 0o600, os.makedev(1, 7))  # as /dev/full
    except PermissionError:
        return  # not root: no device node to try
    with refuses(RunFileError, "full", "character device"):
        write_bytes(tmp_path / "full", b"x")
    assert stat.S_ISCHR(os.lstat(tmp_path / "full").st_mode)


# --- campaign.json's paths ----------------------------------------------------------------------
def test_campaign_paths_outside_the_folder_are_refused_by_readers_and_resumes(tmp_path, isu_twin):
    spec = DAMPING
    run_campaign(isu_twin, [spec], tmp_path)
    camp = json.loads((tmp_path / "campaign.json").read_text())
    for evil in ("../../etc/hostname", "/etc/hostname", "sub/../../x.csv"):
        camp["runs"][0]["csv"] = evil
        (tmp_path / "campaign.json").write_text(json.dumps(camp))
        with refuses(RunFileError, "campaign.json", "runs[0].csv", evil, "outside"):
            run_paths([tmp_path])
        with refuses(RunFileError, evil, "outside"):
            run_campaign(isu_twin, [spec], tmp_path)  # a resume does not keep the entry
    sidecar = json.loads((tmp_path / f"{spec.stem}.json").read_text())
    sidecar["csv"] = "../../etc/hostname"
    (tmp_path / f"{spec.stem}.json").write_text(json.dumps(sidecar))
    camp["runs"][0]["csv"] = f"{spec.stem}.csv"
    (tmp_path / "campaign.json").write_text(json.dumps(camp))
    with refuses(RunFileError, "[csv]", "'../../etc/hostname'", "outside"):
        run_campaign(isu_twin, [spec], tmp_path)
    assert read_campaign(tmp_path)["runs"][0]["csv"] == f"{spec.stem}.csv"


# --- the bytes written ------------------------------------------------------------------------
def test_negative_zero_is_written_as_zero_with_a_decimal_point(tmp_path):
    cols = {"opening_mm": np.array([-0.0, 0.0, 1.0, 2.5]), "dp_MPa": np.array([1.0, -0.0, 1e-7, 12.0]),
            "flow_l_min": np.array([0.0, 3.25, -4.0, 1e21]), "temperature_C": np.array([30.0, 30.0, 30.0, 30.0])}
    write_run(tmp_path, "csv", cols, {"program": "valve"})
    write_run(tmp_path, "pq", cols, {"program": "valve"}, data_format="parquet")
    text = (tmp_path / "csv.csv").read_text()
    assert text == ("opening_mm,dp_MPa,flow_l_min,temperature_C\n0.0,1.0,0.0,30.0\n0.0,0.0,3.25,30.0\n"
                    "1.0,1.0e-7,-4.0,30.0\n2.5,12.0,1.0e+21,30.0\n")
    data = read_run(tmp_path / "pq.parquet").data
    assert not np.signbit(data["opening_mm"].to_numpy()).any() and not np.signbit(data["dp_MPa"].to_numpy()[1])


def test_every_float_cell_of_every_format_written_carries_a_decimal_point(tmp_path):
    t = np.arange(2000) / 1000.0
    cols = {"time_s": t, "stroke_mm": np.round(80 * np.sin(t), 2), "force_kN": np.zeros(2000),
            "temperature_C": np.full(2000, 30.0), "current_A": np.full(2000, 1.0)}
    write_run(tmp_path, "whole", cols, {"program": "damping"})
    with RunWriter(tmp_path, "streamed", list(cols), {"program": "damping"}) as writer:
        for a in range(0, 2000, 300):
            writer.append({k: v[a:a + 300] for k, v in cols.items()})
    whole = (tmp_path / "whole.csv").read_bytes()
    assert whole == (tmp_path / "streamed.csv").read_bytes()
    cells = [cell for line in whole.decode().splitlines()[1:] for cell in line.split(",")]
    assert len(cells) == 10_000 and all("." in cell for cell in cells)


@pytest.fixture(scope="module")
def written_runs(tmp_path_factory, isu_twin):
    """A damping, a stiffness and a valve run, in CSV, as the twin writes them."""
    out = tmp_path_factory.mktemp("written")
    plan = [DAMPING,
            RunSpec("stiffness", 30.0, amplitude_mm=90.0, frequency_Hz=0.955, cycles=2, precharge_main_MPa=7.1),
            RunSpec("valve", 30.0, openings_mm=(0.0, 1.0, 2.0), dp_MPa=(1.0, 2.0), hold_s=0.5)]
    run_campaign(isu_twin, plan, out, rate_hz=2000.0)
    return out


def test_polars_and_duckdb_read_every_run_file_with_their_defaults_as_pandas_does(written_runs):
    polars = pytest.importorskip("polars")
    duckdb = pytest.importorskip("duckdb")
    files = run_paths([written_runs])
    assert len(files) == 3
    for path in files:
        expected = pd.read_csv(path)
        by_polars = polars.read_csv(path)
        by_duckdb = duckdb.sql(f"SELECT * FROM read_csv_auto('{path}')").df()
        assert list(by_polars.columns) == list(by_duckdb.columns) == list(expected.columns)
        for name in expected.columns:
            want = expected[name].to_numpy(float)
            assert np.array_equal(by_polars[name].to_numpy(), want), (path.name, name)
            assert np.array_equal(by_duckdb[name].to_numpy(float), want), (path.name, name)
            assert by_polars.schema[name] == polars.Float64, (path.name, name)
    valve = next(p for p in files if p.name.startswith("valve"))
    assert set(pd.read_csv(valve)["opening_mm"]) == {0.0, 1.0, 2.0}


def test_a_cell_of_a_run_file_is_never_a_bare_integer(written_runs):
    for path in run_paths([written_runs]):
        body = path.read_text().split("\n", 1)[1]
        assert not re.search(r"(^|,)-?\d+(,|$)", body, re.M), path.name


@pytest.mark.parametrize("data_format", ["csv", "parquet"])
def test_a_session_writes_the_same_bytes_as_simulate(tmp_path, isu_twin, data_format):
    """The twin rounds to -0.0 where the CAN path's integers give 0.0: the files must still be equal, byte for byte."""
    from isu_bench.rig.can.client import RigClient
    from isu_bench.rig.can.node import RigNode
    from isu_bench.rig.can.session import run_session
    from isu_bench.rig.can.transport import in_process_rig
    from isu_bench.rig.programs import simulate

    plan = [RunSpec("damping", 30.0, current_A=0.0, amplitude_mm=80.0, frequency_Hz=2.0, cycles=3),
            RunSpec("valve", 30.0, openings_mm=(0.0, 1.0), dp_MPa=(1.0, 2.0), hold_s=0.2)]
    assert any(np.signbit(v).any() and (v == 0).any() for v in simulate(isu_twin, plan[0], seed=5).columns.values())
    with in_process_rig(RigNode(isu_twin, seed=5)) as bus:
        try:
            run_session(RigClient(bus, rig_timeout_s=0.5), isu_twin.unit, plan, tmp_path / "can", fast=True,
                        progress=False, data_format=data_format)
        finally:
            bus.shutdown()
    run_campaign(isu_twin, plan, tmp_path / "sim", seed=5, data_format=data_format)
    for spec in plan:
        name = f"{spec.stem}.{data_format}"
        assert (tmp_path / "can" / name).read_bytes() == (tmp_path / "sim" / name).read_bytes(), name
