"""Argument types and helpers shared by the commands."""

from __future__ import annotations

import argparse
import contextlib
import math
import shlex
import sys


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


def command_line() -> str:
    """The command line of the command being run, as typed (for provenance records)."""
    argv = _ARGV[-1] if _ARGV else sys.argv[1:]
    return " ".join(shlex.quote(a) for a in ["isu", *argv])
