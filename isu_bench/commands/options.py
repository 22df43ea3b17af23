"""The option groups several commands share, in the command line's one vocabulary.

The vocabulary (the README lists it):

- a flag that carries a physical quantity ends in its unit, lower case: ``--frequency-hz``,
  ``--temperature-c``, ``--current-a``, ``--precharge-main-mpa``, ``--over-pressure-mpa``;
- several values: the flag repeated (``--temperature-c 30 --temperature-c 50``), never a comma
  list and never an option that swallows the arguments after it; repeated flags have singular
  names;
- the python-can interface is ``--interface``, its extra arguments ``--bus-kwarg KEY=VALUE``;
- outputs are ``--out``; a unit is ``--unit NAME|FILE``.

Old spellings stay for one release as hidden aliases that print a deprecation warning on
stderr (:func:`add_deprecated`).
"""

from __future__ import annotations

import argparse
import sys

from isu_bench.commands.common import finite_float, nonnegative_float, nonnegative_int, positive_float, positive_int
from isu_bench.rig.layout import SOCKETCAND_CHANNEL, SOCKETCAND_HOST, SOCKETCAND_PORT
from isu_bench.rig.runfiles.formats import DATA_FORMATS


def _warn(old: str, new: str, how: str = "") -> None:
    print(f"isu: warning: {old} is deprecated and goes in the next release; use {new}{how}", file=sys.stderr)


class _DeprecatedAction(argparse.Action):
    """An old spelling: warns, then stores (or appends, splitting a comma list) into the new flag's dest."""

    def __init__(self, option_strings, dest, *, new: str, append: bool = False, split: bool = False, convert=None,
                 **kwargs):
        self.new, self.append, self.split, self.convert = new, append, split, convert
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        how = " (repeat it for several values)" if self.split else ""
        _warn(option_string, self.new, how)
        items = values if isinstance(values, list) else [values]
        if self.split:
            items = [v for item in items for v in _comma_items(parser, option_string, item, self.convert)]
        elif self.convert is not None:
            items = [self.convert(v) for v in items]
        if self.append:
            current = list(getattr(namespace, self.dest, None) or [])
            setattr(namespace, self.dest, current + items)
        else:
            setattr(namespace, self.dest, items[0] if self.nargs is None else items)


def _comma_items(parser, flag, text, convert):
    out = []
    for item in (t.strip() for t in str(text).split(",")):
        if not item:
            continue
        try:
            out.append(convert(item) if convert else item)
        except argparse.ArgumentTypeError as exc:
            parser.error(f"argument {flag}: {exc}")
    if not out:
        parser.error(f"argument {flag}: expected a value")
    return out


def add_deprecated(parser, old: str, new: str, *, dest: str, append: bool = False, split: bool = False,
                   convert=None, nargs=None) -> None:
    """A hidden alias ``old`` of flag ``new`` (same dest) that warns when used.

    ``split`` reads a comma list (the old way of giving several values) into the new repeated
    flag's list; ``convert`` types each value as the new flag does.
    """
    parser.add_argument(old, dest=dest, action=_DeprecatedAction, new=new, append=append, split=split,
                        convert=convert, nargs=nargs, help=argparse.SUPPRESS)


def add_format_argument(parser) -> None:
    parser.add_argument("--format", choices=DATA_FORMATS, default="csv", dest="data_format",
                        help="run data files: csv (default) or parquet (the sidecar is JSON either way)")


def add_unit_argument(parser) -> None:
    parser.add_argument("--unit", default=None, metavar="NAME|FILE",
                        help="unit description: the name of a shipped unit (default yang2016) or a TOML file")


# --- test conditions (isu rig simulate and isu rig session) ----------------------------------
CONDITIONS = (  # dest, flag, old comma-list flag, type, help
    ("temperatures", "--temperature-c", "--temperatures", finite_float, "oil temperature [C]"),
    ("currents", "--current-a", "--currents", nonnegative_float, "control current [A] (damping)"),
    ("precharges", "--precharge-main-mpa", "--precharges", positive_float, "main chamber pre-charge [MPa] (stiffness)"),
    ("frequencies", "--frequency-hz", "--frequencies", positive_float, "excitation frequency [Hz]"),
)


def add_condition_arguments(parser) -> None:
    """The test conditions a plan takes; each repeated flag adds a value to the plan's list."""
    g = parser.add_argument_group("conditions (repeat a flag for several values; defaults: the paper's, Section 4.1)")
    for dest, flag, old, kind, text in CONDITIONS:
        g.add_argument(flag, dest=dest, type=kind, action="append", metavar=flag.rsplit("-", 1)[1].upper(),
                       help=f"{text}; repeat for several")
        add_deprecated(g, old, flag, dest=dest, append=True, split=True, convert=kind)
    g.add_argument("--amplitude-mm", type=positive_float, metavar="MM", help="wheel travel amplitude [mm]")
    g.add_argument("--cycles", type=positive_int, metavar="N",
                   help="cycles per run, the fade-in included (default: damping 10, stiffness 3)")


def plan_of(args, program: str):
    """The plan that ``program`` and the condition flags ask for (isu_bench.rig.runspec.plan_for)."""
    from isu_bench.rig.runspec import plan_for

    return plan_for(program, temperatures=args.temperatures, currents=args.currents, precharges=args.precharges,
                    frequencies=args.frequencies, amplitude_mm=args.amplitude_mm, cycles=args.cycles)


# --- the twin's settings on the rig ------------------------------------------------------------
def seed_number(text: str) -> int:
    value = nonnegative_int(text)
    if value >= 2**32:
        raise argparse.ArgumentTypeError(f"{text!r}: the rig's seed is a 32-bit number (0 to 4294967295)")
    return value


def add_rig_arguments(parser, *, defaults: bool = True) -> None:
    """The twin's settings (``defaults=False``: None unless given, to check an external rig against them)."""
    g = parser.add_argument_group("rig settings")
    g.add_argument("--seed", type=seed_number, default=0 if defaults else None, help="noise seed (default 0)")
    g.add_argument("--noise", type=nonnegative_float, default=1.0 if defaults else None,
                   help="sensor noise scale; 0 = ideal sensors (default 1)")
    g.add_argument("--rate-hz", type=positive_float, default=1000.0 if defaults else None, metavar="HZ",
                   help="sample rate, whole Hz (default 1000)")
    g.add_argument("--thermal", choices=("controlled", "ideal"), default="controlled" if defaults else None,
                   help="oil heating held by the bench's control (default), or held exactly at the set point")
    add_unit_argument(g)


def add_interlock_arguments(parser) -> None:
    g = parser.add_argument_group("interlocks")
    g.add_argument("--over-travel-mm", type=positive_float, metavar="MM",
                   help="over-travel trip, |wheel travel| beyond it (default: the unit's travel + 1 mm)")
    g.add_argument("--over-pressure-mpa", type=positive_float, metavar="MPA",
                   help="over-pressure trip (default: the unit's maximum pressure)")
    add_deprecated(g, "--over-pressure-MPa", "--over-pressure-mpa", dest="over_pressure_mpa", convert=positive_float)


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
    add_deprecated(g, "--bus-kwargs", "--bus-kwarg", dest="bus_kwargs", append=True, convert=bus_kwarg, nargs="+")
