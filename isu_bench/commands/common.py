"""The command line's parser, argument types and helpers shared by the commands."""

from __future__ import annotations

import argparse
import contextlib
import math
import shlex
import sys
import warnings
from pathlib import Path


def one_line(text: str) -> str:
    """``text`` on one line: a line break inside a value (a file name, a flag's argument) is shown escaped."""
    return str(text).replace("\r", "\\r").replace("\n", "\\n")


class Parser(argparse.ArgumentParser):
    """argparse's parser with the command line's rules: flags are typed whole (no abbreviations), and a
    refusal is one line on stderr (``isu: error: --frequency-hz: '0' must be a positive number``), exit 2.

    ``--help`` still prints the full usage. Sub-commands' parsers are made of this class too
    (``add_subparsers`` builds them with the parent's class).
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        self._given = list(sys.argv[1:] if args is None else args)
        parsed, extras = super().parse_known_args(args, namespace)
        if not hasattr(parsed, "_parser_prog"):  # the innermost sub-command's parser returns first
            parsed._parser_prog = self.prog
        return parsed, extras

    def _unknown_flags(self) -> list[str]:
        given = getattr(self, "_given", [])
        given = given[:given.index("--")] if "--" in given else given
        return [t for t in given if t.startswith("--") and t.split("=", 1)[0] not in self._option_string_actions]

    def parse_args(self, args=None, namespace=None):
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)} (`{parsed._parser_prog} --help` lists the flags)")
        return parsed

    def error(self, message: str):
        message = message.removeprefix("argument ")
        if message.startswith("the following arguments are required"):
            unknown = self._unknown_flags()
            if unknown:  # a misspelt or removed flag is the likelier cause: name it, not what is missing
                message = f"unrecognized arguments: {' '.join(unknown)} (`{self.prog} --help` lists the flags)"
            else:
                message += f" (`{self.prog} --help` lists them)"
        self.exit(2, f"isu: error: {one_line(message)}\n")


def finite_float(text: str) -> float:
    """A finite number (negative allowed: a temperature may be)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be 0 or a positive number")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive whole number")
    return value


def nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be 0 or a positive whole number")
    return value


_ARGV: list[list[str]] = []  # the command lines being run, innermost last (isu demo runs others)


@contextlib.contextmanager
def running(argv):
    """Record the command line a command runs with, for :func:`command_line` (nests)."""
    _ARGV.append([str(a) for a in argv])
    try:
        yield
    finally:
        _ARGV.pop()


WHERE_FLAGS = {"--serial": 0, "--workers": 1, "--scheduler": 1}  # where the tasks ran: not what was computed


def command_line() -> str:
    """The command line of the command being run, as typed (for provenance records), without the flags that say
    where its tasks ran (``--serial``, ``--workers N``, ``--scheduler ADDRESS``): the same inputs give the same
    record on any cluster."""
    argv = _ARGV[-1] if _ARGV else sys.argv[1:]
    kept, skip = [], 0
    for a in argv:
        if skip:
            skip -= 1
            continue
        flag, eq, _ = a.partition("=")
        if flag in WHERE_FLAGS:
            skip = 0 if eq else WHERE_FLAGS[flag]
            continue
        kept.append(a)
    return " ".join(shlex.quote(a) for a in ["isu", *kept])


@contextlib.contextmanager
def warnings_as_notes():
    """Show a Python warning that reaches the command line (numpy's RuntimeWarning, a library's
    UserWarning) as one line, ``isu: note: MESSAGE (CATEGORY at FILE:LINE)``, once per message.

    The warning filters are left as they are (``python -W error`` and the test suite's filters still
    turn warnings into errors); only the way a shown warning is printed changes: no source line.
    """
    seen = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = one_line(message)
        if (category, text) in seen:
            return
        seen.add((category, text))
        print(f"isu: note: {text} ({category.__name__} at {Path(filename).name}:{lineno})", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield
