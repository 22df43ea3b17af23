import pytest

from isu_bench.cli import main


@pytest.fixture(scope="session")
def cli():
    """Run ``isu`` in-process; returns its exit code."""
    return lambda *argv: main([str(a) for a in argv])


@pytest.fixture(scope="session")
def damping_dir(tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("damping")
    assert cli("rig", "simulate", "--program", "damping", "--out", out) == 0
    return out


@pytest.fixture(scope="session")
def stiffness_dir(tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("stiffness")
    assert cli("rig", "simulate", "--program", "stiffness", "--out", out) == 0
    return out


@pytest.fixture(scope="session")
def valve_dir(tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("valve")
    assert cli("rig", "simulate", "--program", "valve", "--out", out) == 0
    return out


@pytest.fixture
def isu_at(monkeypatch, capsys):
    """Run ``isu`` in-process from a folder (relative paths as a user types them); returns (exit code, stdout, stderr). A refusal by the parser is exit 2 too."""

    def run(cwd, *argv):
        monkeypatch.chdir(cwd)
        capsys.readouterr()
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse's refusals
            code = exc.code
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return run
