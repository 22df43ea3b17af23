"""``isu rig session|serve|node``: bad input of every kind is exit 2 with one line naming it."""

import json
import socket

import pytest
from refusals import assert_names

from isu_bench.cli import main


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(capsys, *args) -> str:
    code, _, err = run(capsys, *args)
    assert code == 2, err
    assert err.startswith("isu: error: ") and err.count("\n") == 1, err
    return err


def argparse_error(capsys, *args) -> str:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("isu: error: ") and err.count("\n") == 1, err  # one line, no usage block
    return err


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # nobody listens once it is closed


SESSION = ("rig", "session", "--program", "damping", "--temperature-c", "50", "--current-a", "1", "--frequency-hz", "2",
           "--cycles", "2", "--fast")


def test_session_writes_a_campaign_and_prints_its_summary(capsys, tmp_path):
    code, out, err = run(capsys, *SESSION, "--out", str(tmp_path), "--seed", "4")
    assert code == 0, err
    assert "1 run(s) recorded" in out and "0 lost, 0 duplicated, 0 failing their CRC" in out
    meta = json.loads((tmp_path / "damping_T050C_I1.00A_F2.000Hz.json").read_text())
    assert meta["complete"] and meta["seed"] == 4 and meta["command"].startswith("isu ")
    code, out, _ = run(capsys, *SESSION, "--out", str(tmp_path), "--seed", "4")
    assert code == 0 and "0 run(s) recorded, 1 complete run(s) kept" in out


@pytest.mark.parametrize("args, words", [
    (("--program", "paper", "--temperature-c", "30"), ("paper", "oil temperatures")),
    (("--program", "damping", "--host", "127.0.0.1"), ("--host", "--interface virtual")),
    (("--program", "damping", "--amplitude-mm", "150"), ("150 mm", "0 to 100 mm")),
    (("--program", "damping", "--current-a", "2"), ("2 A", "0 to 1.5 A")),
    (("--program", "damping", "--frequency-hz", "0.9555"), ("0.9555 Hz", "CAN")),
    (("--program", "damping", "--cycles", "300"), ("cycles = 300", "HostSetupA_Cycles", "0 to 255")),
    (("--program", "damping", "--noise", "0.0005"), ("noise 0.0005", "0 to 65.535", "0.001")),
    (("--program", "damping", "--rate-hz", "999.5"), ("999.5 Hz", "whole number")),
    (("--program", "stiffness", "--temperature-c", "20", "--temperature-c", "30"), ("stiffness", "one oil temperature")),
    (("--program", "damping", "--temperature-c", "50", "--temperature-c", "50.04"), ("damping_T050C_",)),
])
def test_bad_session_input_is_one_line(capsys, tmp_path, args, words):
    err = one_line_error(capsys, "rig", "session", "--out", str(tmp_path / "out"), *args)
    assert_names(err, *words)
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_no_server_is_one_line_and_quick(capsys, tmp_path):
    port = closed_port()
    err = one_line_error(capsys, "rig", "session", "--program", "damping", "--out", str(tmp_path),
                         "--interface", "socketcand", "--port", str(port))
    assert_names(err, f"127.0.0.1:{port}", "socketcand", "isu rig serve")


def test_out_must_be_a_folder(capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    err = one_line_error(capsys, *SESSION, "--out", str(tmp_path / "f"))
    assert_names(err, f"--out {tmp_path / 'f'}", "folder")
    err = one_line_error(capsys, *SESSION, "--out", str(tmp_path / "f" / "runs"))  # as --out /etc/passwd/runs
    assert_names(err, str(tmp_path / "f" / "runs"), "folder")


def test_a_raw_log_that_cannot_be_written_is_one_line(capsys, tmp_path, monkeypatch):
    import can

    def refuse(path, *args, **kwargs):
        raise PermissionError(13, "Permission denied", path)

    monkeypatch.setattr(can, "Logger", refuse)
    err = one_line_error(capsys, *SESSION, "--out", str(tmp_path))
    assert_names(err, "damping_T050C_I1.00A_F2.000Hz.blf", "Permission denied")


def test_mf4_without_asammdf_is_one_line_before_anything_is_written(capsys, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "asammdf", None)  # as if not installed: importing it raises ImportError
    err = one_line_error(capsys, *SESSION, "--out", str(tmp_path / "out"), "--log-format", "mf4")
    assert_names(err, "--log-format mf4", "asammdf", "pip install 'isu-bench[mdf]'")
    assert not (tmp_path / "out").exists()


STEM = "damping_T050C_I1.00A_F2.000Hz"


def sidecar(folder, stem=STEM) -> dict:
    return json.loads((folder / f"{stem}.json").read_text())


@pytest.mark.parametrize("other, recorded", [(("--seed", "5"), "seed = 4"), (("--cycles", "3"), "cycles = 2")])
def test_a_complete_run_recorded_otherwise_is_refused_and_overwrite_records_it_again(capsys, tmp_path, other, recorded):
    assert run(capsys, *SESSION, "--out", str(tmp_path), "--seed", "4")[0] == 0
    first = sidecar(tmp_path)
    err = one_line_error(capsys, *SESSION, "--out", str(tmp_path), "--seed", "4", *other)
    assert_names(err, f"{tmp_path / STEM}.json", recorded, "--overwrite")
    assert sidecar(tmp_path) == first and not list(tmp_path.glob("*.replaced-*"))  # refused before anything changed
    code, out, err = run(capsys, *SESSION, "--out", str(tmp_path), "--seed", "4", *other, "--overwrite")
    assert code == 0, err
    assert "1 run(s) recorded, 0 complete run(s) kept, 1 earlier attempt(s) set aside" in out
    again, aside = sidecar(tmp_path), sidecar(tmp_path, f"{STEM}.replaced-1")
    assert aside["csv_sha256"] == first["csv_sha256"] and aside["seed"] == 4 and aside["cycles"] == 2
    assert again["complete"] and (again["seed"], again["cycles"]) == ((5, 2) if other[0] == "--seed" else (4, 3))


def test_a_folder_another_process_records_into_is_refused(capsys, tmp_path):
    from isu_bench.rig.campaign import campaign_lock

    with campaign_lock(tmp_path):  # as another `isu rig session` or `isu rig simulate` holds it
        err = one_line_error(capsys, *SESSION, "--out", str(tmp_path))
    assert_names(err, str(tmp_path), "another isu process")
    assert [p.name for p in tmp_path.iterdir()] == [".isu.lock"]
    assert run(capsys, *SESSION, "--out", str(tmp_path))[0] == 0  # free again


@pytest.mark.parametrize("args, words", [
    (("rig", "session", "--program", "damping", "--out", "x", "--port", "70000"), ("--port", "'70000'")),
    (("rig", "session", "--program", "damping", "--out", "x", "--bus-kwarg", "nonsense"), ("--bus-kwarg", "'nonsense'", "KEY=VALUE")),
    (("rig", "session", "--program", "nope", "--out", "x"), ("--program", "'nope'", "damping")),
    (("rig", "session", "--program", "damping", "--out", "x", "--log-format", "trc"), ("--log-format", "'trc'", "blf")),
    (("rig", "session", "--program", "damping", "--out", "x", "--seed", "-1"), ("--seed", "'-1'")),
    (("rig", "serve", "--port", "x"), ("--port", "'x'")),
    (("rig", "node",), ("--interface",)),
])
def test_bad_flags_exit_2_naming_the_flag(capsys, args, words):
    assert_names(argparse_error(capsys, *args), *words)


def test_serve_and_node_refuse_bad_settings(capsys):
    assert_names(one_line_error(capsys, "rig", "serve", "--max-line-bytes", "10"), "--max-line-bytes 10", "64")
    assert_names(one_line_error(capsys, "rig", "node", "--interface", "virtual"), "virtual", "one process")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        err = one_line_error(capsys, "rig", "serve", "--port", str(port))
    assert_names(err, f"127.0.0.1:{port}", "--port")


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.0.2.1", "bench.example"])
def test_serve_refuses_beyond_loopback_without_the_flag(capsys, host):
    """Refused before anything binds: the help says loopback only, and the bus has no authentication."""
    err = one_line_error(capsys, "rig", "serve", "--host", host, "--port", "0", "--no-rig")
    assert_names(err, f"--host {host}", "--allow-remote")


def test_serve_warns_beyond_loopback_with_the_flag(capsys):
    # 192.0.2.1 (TEST-NET-1) is on no interface here: the bind fails locally, no packet is sent
    code, _, err = run(capsys, "rig", "serve", "--host", "192.0.2.1", "--port", "0", "--allow-remote")
    assert code == 2
    lines = err.strip().splitlines()
    assert "warning: --host 192.0.2.1 is not a loopback address" in lines[0]
    assert lines[1].startswith("isu: error: cannot listen on 192.0.2.1:0")


def test_the_bus_defaults_are_the_wires_own():
    """One definition (isu_bench.rig.layout) for the server, the client and the CLI's defaults and help."""
    from isu_bench.cli import build_parser
    from isu_bench.rig import layout
    from isu_bench.rig.can import socketcand as wire

    assert (wire.DEFAULT_HOST, wire.DEFAULT_PORT, wire.DEFAULT_CHANNEL, wire.MAX_LINE_BYTES) == (
        layout.SOCKETCAND_HOST, layout.SOCKETCAND_PORT, layout.SOCKETCAND_CHANNEL, layout.SOCKETCAND_MAX_LINE_BYTES)
    serve = build_parser().parse_args(["rig", "serve"])
    assert (serve.host, serve.port, serve.channel, serve.max_line_bytes) == (
        wire.DEFAULT_HOST, wire.DEFAULT_PORT, wire.DEFAULT_CHANNEL, wire.MAX_LINE_BYTES)
