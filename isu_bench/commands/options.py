"""The option groups several commands share, so that every command speaks the command line's one vocabulary.

The vocabulary itself is listed in one place, the README's "The command line's vocabulary"; what is
built here: the program of a run (``--program``), the test conditions of a plan (a sweep), the
twin's settings, the interlocks, the bus, and ``--quiet``.
"""

from __future__ import annotations

import argparse

from isu_bench.commands.common import finite_float, nonnegative_float, nonnegative_int, positive_float, positive_int
from isu_bench.rig.layout import NOISE_MAX, SOCKETCAND_CHANNEL, SOCKETCAND_HOST, SOCKETCAND_PORT, THERMAL_MODELS
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runfiles.formats import DATA_FORMATS


def add_format_argument(parser) -> None:
    parser.add_argument("--format", choices=DATA_FORMATS, default="csv", dest="data_format",
                        help="run data files: csv (default) or parquet (the sidecar is JSON either way)")


def add_unit_argument(parser) -> None:
    parser.add_argument("--unit", default=None, metavar="NAME|FILE",
                        help="unit description: the name of a shipped unit (default yang2016) or a TOML file")


# --- the program and its test conditions (isu rig simulate and isu rig session) -----------------
def add_program_argument(parser) -> None:
    """``--program``: which of the bench's test programs the plan runs (``paper``: all of Section 4.1)."""
    parser.add_argument("--program", choices=programs.plans(), required=True,
                        help=f"the test program: {', '.join(programs.names())}, or {programs.PAPER} (every test of "
                             f"Section 4.1 at the paper's conditions)")


CONDITIONS = (  # dest, flag, type, help
    ("temperatures", "--temperature-c", finite_float, "oil temperature [C]"),
    ("currents", "--current-a", nonnegative_float, "control current [A] (damping)"),
    ("precharges", "--precharge-main-mpa", positive_float, "main chamber pre-charge [MPa] (stiffness)"),
    ("frequencies", "--frequency-hz", positive_float, "excitation frequency [Hz]"),
)


def add_condition_arguments(parser) -> None:
    """The test conditions a plan takes: a sweep, each repeated flag adds a value to the plan's list."""
    g = parser.add_argument_group(
        "test conditions, a sweep",
        "The values make the plan: one run for every combination of them. Repeat a flag for several values; the "
        "defaults are the paper's test conditions (Section 4.1).")
    for dest, flag, kind, text in CONDITIONS:
        g.add_argument(flag, dest=dest, type=kind, action="append", metavar=flag.rsplit("-", 1)[1].upper(),
                       help=f"{text}, a sweep: repeat for several values")
    g.add_argument("--amplitude-mm", type=positive_float, metavar="MM", help="wheel travel amplitude [mm], every run")
    g.add_argument("--cycles", type=positive_int, metavar="N",
                   help="cycles per run, the fade-in included (default: damping 10, stiffness 3)")


def plan_of(args, program: str):
    """The plan that ``program`` and the condition flags ask for (isu_bench.rig.programs.registry.plan_for)."""
    from isu_bench.rig.programs.registry import plan_for

    return plan_for(program, temperatures=args.temperatures, currents=args.currents, precharges=args.precharges,
                    frequencies=args.frequencies, amplitude_mm=args.amplitude_mm, cycles=args.cycles)


# --- the twin's settings on the rig ------------------------------------------------------------
def seed_number(text: str) -> int:
    value = nonnegative_int(text)
    if value >= 2**32:
        raise argparse.ArgumentTypeError(f"{text!r}: the rig's seed is a 32-bit number (0 to 4294967295)")
    return value


def noise_scale(text: str) -> float:
    """argparse type of ``--noise``: 0 to :data:`~isu_bench.rig.layout.NOISE_MAX`, what the CAN frame carries."""
    value = nonnegative_float(text)
    if value > NOISE_MAX:
        raise argparse.ArgumentTypeError(f"{text!r} is above {NOISE_MAX:g}, the largest sensor noise scale "
                                         "(1 = the bench's sensors, 0 = ideal sensors)")
    return value


def add_rig_arguments(parser, *, defaults: bool = True) -> None:
    """The twin's settings (``defaults=False``: None unless given, to check an external rig against them)."""
    g = parser.add_argument_group("rig settings")
    g.add_argument("--seed", type=seed_number, default=0 if defaults else None, help="noise seed (default 0)")
    g.add_argument("--noise", type=noise_scale, default=1.0 if defaults else None,
                   help="sensor noise scale; 0 = ideal sensors (default 1)")
    g.add_argument("--rate-hz", type=positive_float, default=1000.0 if defaults else None, metavar="HZ",
                   help="sample rate, whole Hz (default 1000)")
    g.add_argument("--thermal", choices=THERMAL_MODELS, default="controlled" if defaults else None,
                   help="oil heating held by the bench's control (default), or held exactly at the set point")
    add_unit_argument(g)


def add_interlock_arguments(parser) -> None:
    g = parser.add_argument_group("interlocks")
    g.add_argument("--over-travel-mm", type=positive_float, metavar="MM",
                   help="over-travel trip, |wheel travel| beyond it (default: the unit's travel + 1 mm)")
    g.add_argument("--over-pressure-mpa", type=positive_float, metavar="MPA",
                   help="over-pressure trip (default: the unit's maximum pressure)")


# --- the bus ---------------------------------------------------------------------------------
def port_number(text: str) -> int:
    value = nonnegative_int(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port (0 to 65535)")
    return value


def bus_kwarg(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` for the python-can bus; VALUE becomes an int, float or bool when it reads as one."""
    key, sep, value = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"{text!r} is not KEY=VALUE (e.g. bitrate=500000)")
    for cast in (int, float):
        try:
            return key, cast(value)
        except ValueError:
            pass
    return key, {"true": True, "false": False}.get(value.lower(), value)


def add_bus_arguments(parser) -> None:
    g = parser.add_argument_group("bus")
    g.add_argument("--host", default=None, help=f"socketcand server (default {SOCKETCAND_HOST})")
    g.add_argument("--port", type=port_number, default=None, help=f"socketcand port (default {SOCKETCAND_PORT})")
    g.add_argument("--channel", default=None, help=f"CAN channel (default {SOCKETCAND_CHANNEL} for socketcand)")
    g.add_argument("--bus-kwarg", dest="bus_kwargs", type=bus_kwarg, action="append", default=[], metavar="KEY=VALUE",
                   help="an extra python-can bus argument, e.g. bitrate=500000; repeat for several")


def add_quiet_argument(parser) -> None:
    """``--quiet``, with one meaning in every command: print only where the output went (warnings and errors
    still go to stderr)."""
    parser.add_argument("--quiet", action="store_true",
                        help="print only where the output went (warnings and errors still go to stderr)")
