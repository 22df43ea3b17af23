"""``isu rig ...``: the bench twin (offline test programs, calibration, card read-off)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from isu.commands import rig_can
from isu.commands.common import (
    command_line,
    float_list,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
)
from rig.errors import DataError, IsuError, RunFileError
from rig.layout import BASE_UNIT, DEFAULT_UNIT, PROGRAMS

# the commands import numpy, pandas and the twin when they run, so that `isu --help` and a bad flag answer at once


def register(sub) -> None:
    p = sub.add_parser("rig", help="the bench's digital twin", description="The bench's digital twin.")
    rig_sub = p.add_subparsers(dest="rig_command", metavar="RIG_COMMAND", required=True)
    _register_simulate(rig_sub)
    _register_readoff(rig_sub)
    _register_calibrate(rig_sub)
    rig_can.register(rig_sub)


def add_unit_argument(parser) -> None:
    parser.add_argument("--unit", type=Path, default=None, metavar="FILE",
                        help=f"unit description (TOML); default {DEFAULT_UNIT.relative_to(DEFAULT_UNIT.parents[2])}")


def _register_simulate(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="run a test program offline and write the run files",
        description=(
            "Run one of the bench's test programs on the twin and write the run files (CSV + JSON sidecar per run, "
            "campaign.json). Defaults are the paper's test conditions (Section 4.1). Complete runs already in --out "
            "are kept, so an interrupted campaign resumes."
        ),
    )
    p.add_argument("--program", choices=PROGRAMS, required=True)
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="campaign folder")
    add_condition_arguments(p)
    p.add_argument("--rate-hz", type=positive_float, default=1000.0, metavar="HZ", help="sample rate (default 1000)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="noise seed (default 0)")
    p.add_argument("--noise", type=nonnegative_float, default=1.0, help="sensor noise scale; 0 = ideal sensors (default 1)")
    p.add_argument("--thermal", choices=("controlled", "ideal"), default="controlled",
                   help="oil heating held by the bench's control (default), or held exactly at the set point")
    p.add_argument("--overwrite", action="store_true", help="simulate runs again even when complete files exist")
    add_unit_argument(p)
    p.set_defaults(func=cmd_simulate)


def add_condition_arguments(parser) -> None:
    """The test conditions a plan takes (``isu rig simulate`` and ``isu rig session``)."""
    g = parser.add_argument_group("conditions (defaults: the paper's, Section 4.1)")
    g.add_argument("--temperatures", type=float_list, metavar="LIST", help="oil temperatures [C], e.g. 30,50,80,140")
    g.add_argument("--currents", type=float_list, metavar="LIST", help="control currents [A] (damping)")
    g.add_argument("--precharges", type=float_list, metavar="LIST", help="main chamber pre-charges [MPa] (stiffness)")
    g.add_argument("--frequencies", type=float_list, metavar="LIST", help="excitation frequencies [Hz]")
    g.add_argument("--amplitude-mm", type=positive_float, metavar="MM", help="wheel travel amplitude [mm]")
    g.add_argument("--cycles", type=positive_int, metavar="N",
                   help="cycles per run, the fade-in included (default: damping 10, stiffness 3)")


def build_plan(args, program: str):
    """The plan a program's flags ask for (shared with ``isu rig session``)."""
    from rig.runspec import damping_plan, stiffness_plan, valve_plan

    if program == "damping":
        return damping_plan(
            temperatures=args.temperatures, currents=args.currents, frequencies=args.frequencies,
            amplitude_mm=args.amplitude_mm, cycles=args.cycles or 10,
        )
    if program == "stiffness":
        extra = {} if args.amplitude_mm is None else {"amplitude_mm": args.amplitude_mm}
        if args.temperatures:
            if len(args.temperatures) != 1:
                raise IsuError("--temperatures: a stiffness campaign takes one temperature")
            extra["temperature_C"] = args.temperatures[0]
        return stiffness_plan(precharges=args.precharges, frequencies=args.frequencies, cycles=args.cycles or 3, **extra)
    return valve_plan(temperatures=args.temperatures)


def cmd_simulate(args) -> int:
    from tqdm import tqdm

    from rig.campaign import run_campaign
    from rig.model import Isu
    from rig.unit import load_unit

    unit = load_unit(args.unit)
    isu = Isu(unit)
    plan = build_plan(args, args.program)
    started = time.perf_counter()
    with tqdm(total=len(plan), desc=f"{args.program} runs", unit="run", disable=None, file=sys.stderr) as bar:
        result = run_campaign(
            isu, plan, args.out, rate_hz=args.rate_hz, noise=args.noise, seed=args.seed, thermal_model=args.thermal,
            overwrite=args.overwrite, command=command_line(), progress=lambda stem: bar.update(1),
        )
    wall = time.perf_counter() - started
    print(f"{len(result.written)} run(s) written, {len(result.kept)} complete run(s) kept, in {args.out}/")
    if result.written:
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
    p.add_argument("--out", type=Path, metavar="FILE", help="also write the table as CSV")
    p.set_defaults(func=cmd_readoff)


def readoff_table(paths):
    """Mid-stroke damping force of every damping run in ``paths``, with Table 9 beside it."""
    import numpy as np
    import pandas as pd

    from rig import paper
    from rig.readoff import mid_stroke_force
    from rig.runfiles import read_run, run_paths

    rows = []
    for path in run_paths(paths):
        run = read_run(path)
        if run.program != "damping":
            continue
        freq, T, i = (_sidecar_number(run, key) for key in ("frequency_Hz", "temperature_C", "current_A"))
        d = run.data
        try:
            reading = mid_stroke_force(d["time_s"], d["stroke_mm"], d["force_kN"], frequency=freq)
        except DataError as exc:
            raise DataError(f"{path}: {exc}") from None
        printed = paper.table9_force(T, i)
        rows.append({
            "temperature_C": T, "current_A": i, "force_kN": round(reading.damping_force, 4),
            "cycle_sd_kN": round(reading.spread, 4), "cycles": reading.cycles_used, "paper_force_kN": printed,
            "deviation_pct": round((reading.damping_force / printed - 1) * 100, 3) if np.isfinite(printed) else float("nan"),
            "complete": run.complete, "run": path.name,
        })
    if not rows:
        raise DataError("no damping runs among the files given")
    return pd.DataFrame(rows).sort_values(["temperature_C", "current_A"]).reset_index(drop=True)


def _sidecar_number(run, key) -> float:
    """A positive (frequency) or finite number from a run's sidecar, or a one-line error naming it."""
    import math

    value = run.meta.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
        key == "frequency_Hz" and value <= 0
    ):
        raise RunFileError(
            f"{run.path.with_suffix('.json')}: [{key}] is {value!r}; the read-off needs it as a "
            f"{'positive' if key == 'frequency_Hz' else 'finite'} number (the run's sidecar)"
        )
    return float(value)


def cmd_readoff(args) -> int:
    from rig.runfiles import write_text

    table = readoff_table(args.paths)
    print(table.drop(columns=["run"]).to_string(index=False))
    from rig.paper import largest_deviation

    worst = largest_deviation(table)
    if worst is not None:
        print(f"\nlargest deviation from Table 9: {worst.deviation_pct:+.2f} % "
              f"({worst.temperature_C:g} C, {worst.current_A:g} A) over {table.deviation_pct.notna().sum()} cell(s)")
    if args.out:
        write_text(args.out, table.to_csv(index=False))
        print(f"written {args.out}")
    return 0


def _register_calibrate(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate the default unit to the paper's Tables 3 and 9",
        description=(
            "Fit the damper coefficients' temperature law and the current-to-opening map to Table 9 (read off simulated "
            "cards) with the valve table from Table 3, and write the complete unit file."
        ),
    )
    p.add_argument("--base", type=Path, default=BASE_UNIT, metavar="FILE", help="base unit (everything but the fitted tables)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="unit file to write (default: the committed unit of --law, which is this command's output)")
    p.add_argument("--starts", type=positive_int, default=None, metavar="N",
                   help="how many of the calibration's deterministic starts to search from (default: all)")
    p.add_argument("--check", action="store_true", help="do not write: exit 1 if --out differs from the calibration's output")
    p.add_argument("--law", choices=("calibrated", "physical"), default="calibrated",
                   help="the coefficients' temperature law: calibrated (yang2016, default) or physical, bounded by flow "
                        "regime (yang2016-physical); the default --out is that unit's committed file")
    p.add_argument("--leave-out-temperature-c", type=float, default=None, metavar="T",
                   help="leave Table 9's row at T C out of the fit (validation; needs --out)")
    p.add_argument("--leave-out-current-a", type=float, default=None, metavar="I",
                   help="leave Table 9's column at I A out of the fit (validation; needs --out)")
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from rig import paper
    from rig.calibrate import UNIT_OF_LAW, calibrate, differences
    from rig.runfiles import write_text

    held_out = args.leave_out_temperature_c is not None or args.leave_out_current_a is not None
    if args.out is None and (args.starts is not None or args.base != BASE_UNIT or held_out):
        raise IsuError("--out: a calibration with other --starts, --base or a --leave-out-* is not a committed unit's; "
                       "name the file to write (the committed units are the output of the defaults)")
    args.out = UNIT_OF_LAW[args.law] if args.out is None else args.out
    options = {} if args.starts is None else {"starts": args.starts}
    result, text = calibrate(args.base, law=args.law, leave_out_temperature=args.leave_out_temperature_c,
                             leave_out_current=args.leave_out_current_a, progress=lambda m: print(m, file=sys.stderr),
                             **options)
    temps, currents, _ = paper.table9_grid()
    dev = result.deviation * 100
    print("deviation from Table 9 [%] (rows: temperature C, columns: current A)")
    print("        " + "".join(f"{i:>8.1f}" for i in currents))
    for T, row in zip(temps, dev):
        print(f"{T:>6.0f}  " + "".join(f"{d:>+8.2f}" for d in row))
    print(f"largest |deviation|: {result.in_sample * 100:.3f} % over the {int(result.used.sum())} cells fitted"
          + ("" if result.held_out is None else f", {result.held_out * 100:.3f} % over the cells left out"))
    if args.check:
        if not args.out.exists():
            raise IsuError(f"{args.out}: no such unit file to check")
        diff = differences(args.out.read_text(encoding="utf-8"), text)
        if diff:
            print(f"{args.out} differs from the calibration's output (run `isu rig calibrate` to rewrite it):")
            print("\n".join(f"  {d}" for d in diff[:20]))
            return 1
        print(f"{args.out} is the calibration's output (every value within 1e-6 relative)")
        return 0
    write_text(args.out, text)
    print(f"written {args.out}")
    return 0
