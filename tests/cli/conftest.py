"""A small campaign and its fit, made once, for the command line's tests (a few seconds in all)."""

import pytest

from isu_bench.cli import main


@pytest.fixture
def isu(capsys):
    """Run ``isu`` in-process; returns (exit code, stdout, stderr). A refusal by the parser is exit 2 too."""

    def run(*argv):
        capsys.readouterr()
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse's refusals and --help
            code = exc.code
        out, err = capsys.readouterr()
        return code, out, err

    return run


@pytest.fixture(scope="session")
def small(tmp_path_factory):
    """One valve run at 30 C (``valve/``), two damping runs at 80 C (``damping/``), and the valve runs' fit.json."""
    root = tmp_path_factory.mktemp("cli")
    assert main(["rig", "simulate", "--program", "valve", "--temperature-c", "30", "--out", str(root / "valve"),
                 "--quiet"]) == 0
    assert main(["rig", "simulate", "--program", "damping", "--temperature-c", "80", "--current-a", "0",
                 "--current-a", "1.2", "--cycles", "3", "--rate-hz", "300", "--out", str(root / "damping"),
                 "--quiet"]) == 0
    assert main(["identify", "fit", str(root / "valve"), "--out", str(root / "fit.json"), "--quiet"]) == 0
    return root
