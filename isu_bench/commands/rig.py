"""``isu rig ...``: the bench twin (offline test programs, calibration, card read-off) and the bench over CAN."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from isu_bench.commands import rig_can
from isu_bench.commands.common import command_line, positive_int
from isu_bench.commands.options import (
    add_cluster_arguments,
    add_condition_arguments,
    add_format_argument,
    add_program_argument,
    add_quiet_argument,
    add_rig_arguments,
    add_unit_argument,
    plan_of,
    runner_of,
)
from isu_bench.commands.outputs import (check_out_file, check_out_folder, check_writes, in_campaign, out_path, run_inputs,
                                        unit_input)
from isu_bench.rig.errors import IsuError

# the commands import numpy, pandas and the twin when they run, so that `isu --help` and a bad flag answer at once


def register(sub) -> None:
    p = sub.add_parser("rig", help="the bench's digital twin", description="The bench's digital twin.")
    rig_sub = p.add_subparsers(dest="rig_command", metavar="RIG_COMMAND", required=True)
    _register_simulate(rig_sub)
    _register_readoff(rig_sub)
    _register_calibrate(rig_sub)
    _register_study(rig_sub)
    rig_can.register(rig_sub)


def _register_simulate(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="run a test program offline and write the run files",
        description=(
            "Run one of the bench's test programs on the twin and write the run files (CSV + JSON sidecar per run, "
            "campaign.json). The test conditions are a sweep: the plan is one run for every combination of the values "
            "given; the defaults are the paper's test conditions (Section 4.1). Complete runs already in --out are kept, "
            "so an interrupted campaign resumes."
        ),
    )
    add_program_argument(p)
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="campaign folder")
    add_condition_arguments(p)
    p.add_argument("--overwrite", action="store_true", help="simulate runs again even when complete files exist")
    add_rig_arguments(p)
    add_format_argument(p)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args) -> int:
    from tqdm import tqdm

    from isu_bench.rig.campaign import run_campaign
    from isu_bench.rig.model import Isu
    from isu_bench.rig.unit import load_unit

    check_out_folder(args.out, unit_input(args.unit), writes=in_campaign)
    unit = load_unit(args.unit)
    isu = Isu(unit)
    plan = plan_of(args, args.program)
    started = time.perf_counter()
    with tqdm(total=len(plan), desc=f"{args.program} runs", unit="run", disable=True if args.quiet else None,
              file=sys.stderr) as bar:
        result = run_campaign(
            isu, plan, args.out, rate_hz=args.rate_hz, noise=args.noise, seed=args.seed, thermal_model=args.thermal,
            overwrite=args.overwrite, command=command_line(), progress=lambda stem: bar.update(1),
            data_format=args.data_format,
        )
    wall = time.perf_counter() - started
    print(f"{len(result.written)} run(s) written, {len(result.kept)} complete run(s) kept"
          f"{f', {len(result.set_aside)} earlier attempt(s) set aside' if result.set_aside else ''}, in {args.out}/")
    if result.written and not args.quiet:
        print(f"simulated {result.simulated_seconds:.1f} s of bench time in {wall:.2f} s of wall time "
              f"({result.simulated_seconds / wall:.0f}x real time)")
    return 0


def _register_readoff(sub) -> None:
    p = sub.add_parser(
        "readoff",
        help="read Table 9's damping force off damping runs' CSV files",
        description=(
            "Read each damping run's dynamometer card at mid-stroke (half the compression-rebound difference, averaged "
            "over the cycles after the first) from its CSV alone, and compare with the paper's Table 9."
        ),
    )
    p.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="run CSVs, folders or campaign.json")
    p.add_argument("--out", type=out_path, metavar="FILE", help="also write the table as CSV")
    add_quiet_argument(p)
    p.set_defaults(func=cmd_readoff)


def cmd_readoff(args) -> int:
    from isu_bench.rig.paper import largest_deviation
    from isu_bench.rig.readoff import readoff_table
    from isu_bench.rig.fileio import write_text

    if args.out is not None:
        check_out_file(args.out, run_inputs(args.paths))
    table = readoff_table(args.paths)
    if not (args.quiet and args.out):  # without --out the table is the output
        print(table.drop(columns=["run"]).to_string(index=False))
    worst = largest_deviation(table)
    if worst is not None and not args.quiet:
        print(f"\nlargest deviation from Table 9: {worst.deviation_pct:+.2f} % "
              f"({worst.temperature_C:g} C, {worst.current_A:g} A) over {table.deviation_pct.notna().sum()} cell(s)")
    if args.out:
        write_text(args.out, table.to_csv(index=False))
        print(f"written {args.out}")
    return 0


def _register_calibrate(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate a unit to the paper's Tables 3 and 9",
        description=(
            "Fit the damper coefficients' temperature law and the current-to-opening map to Table 9 (read off simulated "
            "cards) with the valve table from Table 3, and write the complete unit file to --out. The shipped unit "
            "yang2016 is the output of the defaults; --check verifies that a unit (default: the shipped one) is."
        ),
    )
    p.add_argument("--base", default=None, metavar="NAME|FILE",
                   help="base unit: everything but the fitted tables (default: the shipped yang2016-base)")
    p.add_argument("--law", choices=("calibrated", "physical"), default="calibrated",
                   help="the coefficients' temperature law: calibrated (to Table 9: the shipped yang2016, default) or "
                        "physical (each coefficient on its flow regime's law: the shipped yang2016-physical)")
    p.add_argument("--out", type=out_path, default=None, metavar="FILE", help="unit file to write (required unless --check)")
    p.add_argument("--starts", type=positive_int, default=None, metavar="N",
                   help="how many of the calibration's deterministic starts to search from (default: all)")
    p.add_argument("--leave-out-temperature-c", type=float, default=None, metavar="T",
                   help="leave Table 9's row at T C out of the fit (validation)")
    p.add_argument("--leave-out-current-a", type=float, default=None, metavar="I",
                   help="leave Table 9's column at I A out of the fit (validation)")
    p.add_argument("--check", action="store_true",
                   help="write nothing: exit 1 if --unit (default: the shipped unit of --law) is not the calibration's "
                        "output")
    add_unit_argument(p)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from isu_bench.rig import paper
    from isu_bench.rig.calibrate import UNIT_OF_LAW, calibrate, differences
    from isu_bench.rig.layout import BASE_UNIT
    from isu_bench.rig.fileio import write_text
    from isu_bench.rig.unit import load_unit, unit_file

    held_out = args.leave_out_temperature_c is not None or args.leave_out_current_a is not None
    if args.check == (args.out is not None):
        raise IsuError("isu rig calibrate: give --out FILE (the unit file to write) or --check (write nothing)")
    if args.check and (args.starts is not None or args.base is not None or held_out):
        raise IsuError("--check verifies the output of a shipped unit's calibration; it takes no --starts, --base or "
                       "--leave-out-*")
    if args.out is not None:
        check_out_file(args.out, unit_input(BASE_UNIT if args.base is None else args.base))
    checked = load_unit(args.unit if args.unit is not None else UNIT_OF_LAW[args.law]) if args.check else None
    options = {} if args.starts is None else {"starts": args.starts}
    base = BASE_UNIT if args.base is None else unit_file(args.base)
    result, text = calibrate(base, law=args.law, leave_out_temperature=args.leave_out_temperature_c,
                             leave_out_current=args.leave_out_current_a,
                             progress=None if args.quiet else lambda m: print(m, file=sys.stderr), **options)
    if not args.quiet:
        temps, currents, _ = paper.table9_grid()
        dev = result.deviation * 100
        print("deviation from Table 9 [%] (rows: temperature C, columns: current A)")
        print("        " + "".join(f"{i:>8.1f}" for i in currents))
        for T, row in zip(temps, dev):
            print(f"{T:>6.0f}  " + "".join(f"{d:>+8.2f}" for d in row))
        print(f"largest |deviation|: {result.in_sample * 100:.3f} % over the {int(result.used.sum())} cells fitted"
              + ("" if result.held_out is None else f", {result.held_out * 100:.3f} % over the cells left out"))
    if args.check:  # nothing is written: the verdict is the output (and the exit code)
        diff = differences(checked.path.read_text(encoding="utf-8"), text)
        if diff:
            print(f"{checked.path.name} differs from the calibration's output (`isu rig calibrate --out FILE` writes it)"
                  + ("" if args.quiet else ":"))
            if not args.quiet:
                print("\n".join(f"  {d}" for d in diff[:20]))
            return 1
        print(f"{checked.path.name} is the calibration's output (every value within 1e-6 relative)")
        return 0
    write_text(args.out, text)
    print(f"written {args.out}")
    return 0


def _register_study(sub) -> None:
    p = sub.add_parser(
        "study",
        help="a Monte-Carlo study: a unit's tolerances sampled, the program simulated per sample, Sobol' indices",
        description=(
            "Sample the unit's values (and the runs' conditions) from the distributions a study file states, simulate "
            "its program for every sample (one task each: on a Dask cluster when it pays), read off each run's peak "
            "forces and, for the damping test, Table 9's mid-stroke force, and write one row per sample to a Parquet "
            "dataset (--out/samples/, partitioned), the quantiles of every output, the Sobol' indices of each output to "
            "each parameter (SALib), and a report with their chart (--out/index.html). Each sample has its own seed: "
            "the same study gives the same files on any cluster."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=(
            "a study file (TOML):\n"
            "  program = \"damping\"\n  samples = 200\n  seed = 1\n  [conditions]\n  temperature-c = [50.0]\n"
            "  current-a = [0.0, 0.8]\n  cycles = 4\n  [[parameter]]\n  name = \"c_w\"\n"
            "  value = \"damper.coefficients.c_w\"\n  distribution = \"normal\"\n  relative = 0.10\n"
            "  [[parameter]]\n  name = \"precharge\"\n  condition = \"precharge-main-mpa\"\n"
            "  distribution = \"uniform\"\n  relative = 0.03\n"
            "(the module isu_bench.rig.study says every key)"
        ),
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="the study file")
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="folder for the study's files")
    add_unit_argument(p)
    add_cluster_arguments(p)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_study)


def cmd_study(args) -> int:
    from isu_bench.reports.study import write_study_report
    from isu_bench.rig.study import read_study, run_study, study_paths, write_study
    from isu_bench.rig.unit import load_unit

    study = read_study(args.study)
    asked = args.unit if args.unit is not None else study.unit
    check_out_folder(args.out, [args.study, *unit_input(asked)])
    check_writes(study_paths(study, args.out), [args.study, *unit_input(asked)])
    unit = load_unit(asked)
    started = time.perf_counter()
    with runner_of(args) as runner:
        result = run_study(study, unit, runner=runner)
    args.out.mkdir(parents=True, exist_ok=True)
    written = write_study(result, study, unit, args.out)
    html, md = write_study_report(args.out)
    for path in [*written, html, md]:
        print(f"written {path}")
    if not args.quiet:
        print(f"{len(result.samples)} samples of {len(result.outputs)} output(s) in {time.perf_counter() - started:.2f} s")
    return 0
