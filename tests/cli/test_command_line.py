"""One command line: every refusal is one line and exit 2, flags are typed whole, ``--quiet`` everywhere
with one meaning, one word for a run's program, warnings as one-line notes."""

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from refusals import assert_names

from isu_bench.cli import build_parser


def _parsers(parser=None, path=("isu",)):
    """Every parser of the command line, as (its command path, the parser), the sub-commands' included."""
    parser = parser or build_parser()
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def _commands():
    """The commands a user runs (the parsers with no sub-commands of their own)."""
    return [(path, p) for path, p in _parsers()
            if not any(isinstance(a, argparse._SubParsersAction) for a in p._actions)]


def _one_line(err: str) -> str:
    assert err.startswith("isu: error: ") and err.count("\n") == 1, err
    return err


def test_the_command_line_has_its_thirteen_commands():
    names = sorted(" ".join(path[1:]) for path, _ in _commands())
    assert names == ["demo", "identify characterize", "identify fit", "identify predict", "identify tables", "report",
                     "rig calibrate", "rig node", "rig readoff", "rig serve", "rig session", "rig simulate", "rig study"]


def test_every_command_takes_quiet_and_no_parser_takes_abbreviations():
    for path, parser in _parsers():
        assert parser.allow_abbrev is False, path
    for path, parser in _commands():
        assert "--quiet" in parser._option_string_actions, path


def test_the_program_of_a_run_is_one_word():
    for path, parser in _parsers():
        assert "--plan" not in parser._option_string_actions, path
    with_program = sorted(" ".join(path[1:]) for path, p in _commands() if "--program" in p._option_string_actions)
    assert with_program == ["identify characterize", "identify fit", "identify predict", "rig session", "rig simulate"]


# the spellings of the development versions before the vocabulary (never released): each is a flag like any
# unknown one now, refused in one line naming it
OLD_SPELLINGS = [
    ("rig", "simulate", "--program", "damping", "--out", "x", "--temperatures", "30"),
    ("rig", "simulate", "--program", "damping", "--out", "x", "--currents", "0,1"),
    ("rig", "simulate", "--program", "stiffness", "--out", "x", "--precharges", "7.1"),
    ("rig", "simulate", "--program", "damping", "--out", "x", "--frequencies", "1"),
    ("rig", "serve", "--over-pressure-MPa", "30"),
    ("rig", "session", "--program", "damping", "--out", "x", "--transport", "virtual"),
    ("rig", "session", "--program", "damping", "--out", "x", "--bus-kwargs", "bitrate=500000"),
    ("identify", "fit", "x.csv", "--out", "f.json", "--temperature-bin", "5"),
    ("identify", "fit", "x.csv", "--out", "f.json", "--columns", "time_s=Time"),
    ("identify", "fit", "x.csv", "--out", "f.json", "--current", "1"),
    ("identify", "fit", "x.csv", "--out", "f.json", "--temperature", "30"),
    ("report", "fit.json", "--out", "r", "--runs", "runs"),
]


@pytest.mark.parametrize("argv", OLD_SPELLINGS, ids=[a[-2] for a in OLD_SPELLINGS])
def test_an_old_spelling_is_refused_in_one_line_naming_it(isu, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    code, out, err = isu(*argv)
    assert code == 2 and out == ""
    assert_names(_one_line(err), argv[-2])
    assert list(tmp_path.iterdir()) == []


def test_an_old_spelling_without_the_required_flags_is_still_named(isu):
    code, _, err = isu("rig", "simulate", "--temperatures", "30")
    assert code == 2 and "--temperatures" in _one_line(err)
    code, _, err = isu("rig", "session", "--plan", "damping", "--out", "x")
    assert code == 2 and "--plan" in _one_line(err)


@pytest.mark.parametrize("argv, flag", [
    (("rig", "simulate", "--program", "damping", "--out", "x", "--temp", "30"), "--temp"),
    (("rig", "simulate", "--prog", "damping", "--out", "x"), "--prog"),
    (("identify", "fit", "x.csv", "--out", "f.json", "--current", "1"), "--current"),  # was ambiguous
    (("rig", "session", "--program", "damping", "--out", "x", "--inter", "virtual"), "--inter"),
])
def test_an_abbreviated_flag_is_refused(isu, argv, flag):
    code, _, err = isu(*argv)
    assert code == 2 and flag in _one_line(err)


@pytest.mark.parametrize("argv, key", [
    (("rig", "simulate", "--program", "shock", "--out", "x"), "'shock'"),
    (("rig", "simulate", "--program", "damping"), "--out"),
    (("rig", "simulate", "--program", "damping", "--out", "x", "--rate-hz", "-5"), "--rate-hz"),
    (("rig",), "RIG_COMMAND"),
    ((), "COMMAND"),
    (("identify", "fit", "x.csv"), "--out"),
    (("identify", "fit", "x.csv", "--out", "f.json", "--model", "nope"), "'nope'"),
    (("report", "--out", "r"), "FIT_JSON"),
    (("rig", "serve", "--port", "70000"), "--port"),
    (("demo", "--seed", "x"), "--seed"),
    (("rig", "simulate", "--program", "damping", "--out", "x", "--noise", "1e308"), "--noise: '1e308' is above 65.535"),
    (("rig", "session", "--program", "damping", "--out", "x", "--noise", "70"), "--noise: '70' is above 65.535"),
])
def test_every_argparse_refusal_is_one_line_and_exit_2(isu, argv, key):
    code, out, err = isu(*argv)
    assert code == 2 and out == "" and key in _one_line(err)


def test_frequency_zero_is_exactly_one_line_from_the_installed_command(tmp_path):
    result = subprocess.run([sys.executable, "-m", "isu_bench", "identify", "fit", "--frequency-hz", "0", "x.csv"],
                            capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == "isu: error: --frequency-hz: '0' must be a positive number\n"


def test_a_line_break_in_a_value_stays_on_the_one_line(isu):
    code, _, err = isu("rig", "simulate", "--program", "damping", "--out", "x", "--seed", "1\n2")
    assert code == 2 and "1\\n2" in _one_line(err)


@pytest.mark.parametrize("path, words", [
    (("rig", "simulate"), ["--temperature-c", "a sweep", "--program", "--quiet"]),
    (("rig", "session"), ["--current-a", "a sweep", "--interface"]),
    (("identify", "fit"), ["--temperature-c", "per file", "not a sweep", "--column"]),
    (("identify", "characterize"), ["--frequency-hz", "per file"]),
])
def test_help_prints_the_full_usage_and_says_sweep_or_per_file(isu, path, words):
    code, out, err = isu(*path, "--help")
    assert code == 0 and err == ""
    assert out.startswith(f"usage: isu {' '.join(path)}")
    for word in words:
        assert word in out, word


def test_quiet_prints_only_where_the_output_went(isu, small, tmp_path):
    code, out, _ = isu("rig", "simulate", "--program", "valve", "--temperature-c", "50", "--out", tmp_path / "v",
                       "--quiet")
    assert code == 0 and out == f"1 run(s) written, 0 complete run(s) kept, in {tmp_path / 'v'}/\n"
    code, out, _ = isu("identify", "fit", small / "valve", "--out", tmp_path / "fit.json", "--quiet")
    assert code == 0 and out.startswith(f"written {tmp_path / 'fit.json'} in ") and out.count("\n") == 1
    code, out, _ = isu("identify", "tables", small / "fit.json", "--out", tmp_path / "t", "--quiet")
    lines = out.splitlines()
    assert code == 0 and lines and all(line.startswith(f"written {tmp_path / 't'}/") for line in lines)
    assert len(lines) == len(list((tmp_path / "t").iterdir()))
    code, out, _ = isu("rig", "readoff", small / "damping", "--out", tmp_path / "t9.csv", "--quiet")
    assert code == 0 and out == f"written {tmp_path / 't9.csv'}\n"
    code, out, _ = isu("identify", "characterize", small / "damping", "--out", tmp_path / "sheet", "--quiet")
    lines = out.splitlines()
    assert code == 0 and all(line.startswith(f"written {tmp_path / 'sheet'}/") for line in lines)
    assert {Path(line.split()[1]).name for line in lines} == {p.name for p in (tmp_path / "sheet").iterdir()}
    code, out, err = isu("report", small / "fit.json", "--out", tmp_path / "r", "--quiet")
    assert code == 0 and [line.split(":")[0] for line in out.splitlines()] == ["report", "markdown"]
    assert "figure" not in err  # the figures are not listed as they are drawn


def test_quiet_session_prints_its_folder_only(isu, tmp_path):
    code, out, _ = isu("rig", "session", "--program", "valve", "--temperature-c", "30", "--fast", "--out",
                       tmp_path / "s", "--quiet")
    assert code == 0 and out.count("\n") == 1 and out.rstrip().endswith(f"in {tmp_path / 's'}/")


def test_a_numpy_warning_is_a_one_line_note(isu, small, monkeypatch):
    from isu_bench.rig import readoff

    table = readoff.readoff_table

    def warns(paths):  # as a numerical corner in the command's code would
        np.log(np.zeros(2))
        np.log(np.zeros(3))  # the same message again: one note
        return table(paths)

    monkeypatch.setattr(readoff, "readoff_table", warns)
    code, out, err = isu("rig", "readoff", small / "damping", "--quiet")
    assert code == 0 and "force_kN" in out
    assert err.count("\n") == 1, err
    assert err.startswith("isu: note: divide by zero encountered in log (RuntimeWarning at test_command_line.py:")
    assert "np.log" not in err  # no source line
