"""``isu identify ...``: fit the vane damper, the valve and the gas spring to run files; the paper's tables."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from identify.choices import CV_SOURCES, FRICTION_MODES, SPRING_SOURCES  # no numpy: --help stays fast
from isu.commands.common import command_line, finite_float, nonnegative_float, positive_float, positive_int
from isu.commands.options import add_deprecated, add_unit_argument


def register(sub) -> None:
    p = sub.add_parser("identify", help="identify the damper, the valve and the gas spring from run files",
                       description="Identify the vane damper, the valve and the gas spring from run files (casadi least "
                                   "squares).")
    isub = p.add_subparsers(dest="identify_command", metavar="IDENTIFY_COMMAND", required=True)
    _register_fit(isub)
    _register_tables(isub)


def _register_fit(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit c_w, K_w, c_h per temperature, c_v per opening and the gas spring; write fit.json",
        description=(
            "Read damping, valve and stiffness runs (CSV files, folders or campaign.json) and fit, with casadi, the "
            "valve's c_v per opening (and per temperature), the gas spring from stiffness runs (gas volumes shared by "
            "all runs, the polytropic index m and the seal friction per main pre-charge and frequency, the transition "
            "point where the sub chamber joins, and the law m(f)), and the damper's c_w, K_w, c_h per oil temperature "
            "with the seal friction; c_v per control current comes from the valve characteristic through the unit's "
            "current-to-opening map (that is what pins the damper's scale). The spring (identified from stiffness runs "
            "when given, else the unit's) and the stops are taken out of the damping runs. Writes fit.json "
            "(atomically) and prints a fit report."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=(
            "third-party CSV files:\n"
            "  --column TARGET=SOURCE maps a file's column onto the run format's; the unit is read from the header\n"
            "  ('Force (N)', 'Stroke [m]') or given after @ ('Weg@m'); time may be date-time stamps. Conditions a file\n"
            "  lacks come from --current-a, --temperature-c (or a temperature column), --frequency-hz, ...\n"
            "example:\n"
            "  isu identify fit bench.csv --out fit.json --column time_s=Timestamp --column 'force_kN=Force (N)' \\\n"
            "      --column 'stroke_mm=Travel (m)' --current-a 0.8 --temperature-c 50"
        ),
    )
    p.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="run CSVs, folders or campaign.json")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="fit.json to write")
    add_unit_argument(p)
    p.add_argument("--column", dest="columns", action="append", default=[], metavar="TARGET=SOURCE",
                   help="map a CSV column onto a run-format column, e.g. 'force_kN=Force (N)'; repeat for several")
    add_deprecated(p, "--columns", "--column", dest="columns", append=True)
    p.add_argument("--program", choices=("damping", "valve", "stiffness"), help="the files' program when no sidecar says it")
    g = p.add_argument_group("conditions the files do not state: give a flag once for every file, or once per file in "
                             "the order the files are listed")
    for flag, dest, kind, metavar, text, old in (
        ("--current-a", "current", nonnegative_float, "A", "control current [A]", "--current"),
        ("--temperature-c", "temperature", finite_float, "C", "oil temperature set point [C]", "--temperature"),
        ("--frequency-hz", "frequency_hz", positive_float, "HZ", "excitation frequency [Hz] (else from the stroke)", None),
        ("--amplitude-mm", "amplitude_mm", positive_float, "MM", "excitation amplitude [mm] (else from the stroke)", None),
        ("--precharge-main-mpa", "precharge_main_mpa", positive_float, "MPA", "main chamber pre-charge [MPa] (else the "
         "unit's; a stiffness run must state it)", None),
        ("--precharge-sub-mpa", "precharge_sub_mpa", positive_float, "MPA", "sub chamber pre-charge [MPa] (else the "
         "unit's)", None),
    ):
        g.add_argument(flag, dest=dest, type=kind, action="append", metavar=metavar, help=text)
        if old:
            add_deprecated(g, old, flag, dest=dest, append=True, convert=kind)
    p.add_argument("--temperature-bin-k", dest="temperature_bin", type=positive_float, default=5.0, metavar="K",
                   help="width of the temperature bins a drifting run is cut into (default 5 K)")
    add_deprecated(p, "--temperature-bin", "--temperature-bin-k", dest="temperature_bin", convert=positive_float)
    p.add_argument("--cv-source", choices=CV_SOURCES, default="auto",
                   help="what pins the damper's scale: valve runs, the unit's valve table, or none (refuses); "
                        "auto = valve runs when given, else the unit's table")
    p.add_argument("--spring", choices=SPRING_SOURCES, default="auto",
                   help="the spring taken out of the damping runs: identified from the stiffness runs, or the unit's; "
                        "auto = the stiffness runs' when given (and their frequencies give the law m(f)), else the unit's")
    p.add_argument("--friction", choices=FRICTION_MODES, default="fit",
                   help="seal friction: fit its Coulomb force (default), take the unit's, or leave it out")
    p.add_argument("--residual-points", type=positive_int, default=400, metavar="N",
                   help="residual samples kept per run in fit.json for the report (default 400)")
    p.add_argument("--quiet", action="store_true", help="print only where fit.json went")
    p.set_defaults(func=cmd_fit)


def cmd_fit(args) -> int:
    from identify.fit import FitSettings, fit_runs
    from identify.io.columns import ColumnMapping
    from identify.io.records import flags_per_file
    from rig.runfiles import write_json
    from rig.unit import load_unit

    started = time.perf_counter()
    unit = load_unit(args.unit)
    mapping = ColumnMapping.parse(args.columns)
    flags = flags_per_file(args.paths, program=args.program, current_A=args.current, temperature_C=args.temperature,
                           frequency_Hz=args.frequency_hz, amplitude_mm=args.amplitude_mm,
                           precharge_main_MPa=args.precharge_main_mpa, precharge_sub_MPa=args.precharge_sub_mpa)
    settings = FitSettings(cv_source=args.cv_source, spring=args.spring, friction=args.friction,
                           temperature_bin=args.temperature_bin, residual_points=args.residual_points)
    result = fit_runs(args.paths, unit=unit, mapping=mapping, flags=flags, settings=settings, command=command_line())
    write_json(args.out, result.to_dict())
    if not args.quiet:
        print(result.fit_report(out=args.out))
    print(f"written {args.out} in {time.perf_counter() - started:.2f} s")
    return 0


def _register_tables(sub) -> None:
    p = sub.add_parser(
        "tables",
        help="Tables 3, 4 and 9 and the stiffness table from fit.json beside the paper's",
        description=(
            "Write table3, table4 and table9 (CSV and Markdown) in the paper's layout from a fit.json, with the paper's "
            "printed values beside ours and the deviation; Table 9 with the re-derived adjustment range and the 50 to 80 C "
            "attenuation ratios; Table 4 with its column mapping stated; and, from stiffness runs, the stiffness table "
            "(force and Eq. (30) stiffness per pre-charge and frequency at the static position and the ends of the "
            "stroke) with the identified spring's parameters and the law m(f)."
        ),
    )
    p.add_argument("fit", type=Path, metavar="FIT", help="fit.json from `isu identify fit`")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder for the tables")
    p.set_defaults(func=cmd_tables)


def cmd_tables(args) -> int:
    from identify.io.fitfile import read_fit
    from identify.tables import build_tables, write_tables

    tables = build_tables(read_fit(args.fit))
    for path in write_tables(tables, args.out):
        print(f"written {path}")
    for name, reason in tables.skipped.items():
        print(f"{name}: not written ({reason})")
    return 0

