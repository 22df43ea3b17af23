"""``isu identify ...``: fit the vane damper, the valve and the gas spring to run files; the paper's tables."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from isu_bench.identify.choices import CV_SOURCES, FRICTION_MODES, SPRING_SOURCES, STROKE_ZERO, TEMPERATURE_BIN_K  # no numpy: --help
from isu_bench.identify.models import registry as models  # no numpy: --help
from isu_bench.rig.programs import registry as programs  # no numpy: --help
from isu_bench.commands.common import (command_line, finite_float, nonnegative_float, nonnegative_int, positive_float,
                                       positive_int)
from isu_bench.commands.options import add_cluster_arguments, add_quiet_argument, runner_of
from isu_bench.commands.outputs import check_out_file, check_out_folder, check_writes, out_path, run_inputs, unit_input


def register(sub) -> None:
    p = sub.add_parser("identify", help="identify the damper, the valve and the gas spring from run files",
                       description="Identify the vane damper, the valve and the gas spring from run files (casadi least "
                                   "squares).")
    isub = p.add_subparsers(dest="identify_command", metavar="IDENTIFY_COMMAND", required=True)
    _register_fit(isub)
    _register_predict(isub)
    _register_tables(isub)
    _register_characterize(isub)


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
            "a bench's own files (docs/reading-your-files.md):\n"
            "  --column TARGET=SOURCE maps a file's column onto the run format's; the unit is read from the header\n"
            "  ('Force (lbf)', 'Stroke [m]'), a units row, or given after @ ('Weg@in'); raw volts take --gain; time\n"
            "  may be date-time stamps. Conditions a file lacks come from --current-a, --temperature-c (or a\n"
            "  temperature column), --frequency-hz, ..., or per file from --manifest or --from-name\n"
            "example:\n"
            "  isu identify fit bench.csv --out fit.json --column time_s=Timestamp --column 'force_kN=Force (N)' \\\n"
            "      --column 'stroke_mm=Travel (m)' --current-a 0.8 --temperature-c 50"
        ),
    )
    add_reading_arguments(p)
    p.add_argument("--out", type=out_path, required=True, metavar="FILE", help="fit.json to write")
    p.add_argument("--model", choices=models.model_choices(), default=None,
                   help=f"the damper model: one of {', '.join(models.names('damper'))}, or {models.AUTO} (every model "
                        f"the runs allow, the best by BIC; a dynamic one (lag, maxwell, bouc-wen, spencer) only where its "
                        f"NRMSE is {models.DYNAMIC_MARGIN_PCT:g} point or more below the best static one's); default "
                        f"{models.UNIT_DEFAULT} for an ISU's runs, the static models by BIC for other dampers")
    p.add_argument("--law", dest="laws", type=law_argument, action="append", default=[], metavar="SYMBOL=LAW",
                   help="a dynamic model's parameter as a law of the runs' control current: independent (per current, "
                        "the default), shared, interpolate (monotone between fitted currents), linear, quadratic or "
                        "exponential, e.g. F_y=linear; repeat for several")
    p.add_argument("--validate", dest="validate", type=Path, action="append", default=[], metavar="RUN",
                   help="hold this run file out of the fit (give it among the inputs as well, so that it is read with "
                        "their flags) and record the model's free-run prediction of it in fit.json; repeat for several; a "
                        "manifest's 'validate' column (yes/no) holds files out too")
    p.add_argument("--name", default=None, help="what was tested, for the report's title (default: the unit's name)")
    p.add_argument("--temperature-bin-k", dest="temperature_bin", type=positive_float, default=TEMPERATURE_BIN_K, metavar="K",
                   help="width of the temperature bins a drifting run is cut into (default 5 K)")
    p.add_argument("--cv-source", choices=CV_SOURCES, default="auto",
                   help="what pins the damper's scale: valve runs, the unit's valve table, or none (refuses); "
                        "auto = valve runs when given, else the unit's table")
    p.add_argument("--spring", choices=SPRING_SOURCES, default="auto",
                   help="the spring taken out of the damping runs: identified from the stiffness runs, the unit's, or "
                        "none; auto = the stiffness runs' when given (and their frequencies give the law m(f)), else the "
                        "unit's; none without a unit")
    p.add_argument("--friction", choices=FRICTION_MODES, default="fit",
                   help="seal friction: fit its Coulomb force (default), take the unit's, or leave it out")
    p.add_argument("--residual-points", type=positive_int, default=400, metavar="N",
                   help="residual samples kept per run in fit.json for the report (default 400)")
    add_cluster_arguments(p)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_fit)


LAW_NAMES = ("independent", "shared", "interpolate", "linear", "quadratic", "exponential")  # core.laws.LAWS, no numpy


def law_argument(text: str) -> tuple[str, str]:
    """argparse type of ``--law``: ``SYMBOL=LAW``."""
    symbol, sep, law = text.partition("=")
    if not sep or not symbol.strip() or law.strip() not in LAW_NAMES:
        raise argparse.ArgumentTypeError(f"{text!r} is not SYMBOL=LAW with LAW one of {', '.join(LAW_NAMES)} "
                                         f"(e.g. F_y=linear)")
    return symbol.strip(), law.strip()


def add_reading_arguments(p) -> None:
    """How the runs are read and conditioned: shared by ``isu identify fit`` and ``isu identify characterize``."""
    p.add_argument("paths", nargs="*", type=Path, metavar="PATH",
                   help="run files (CSV, Parquet, .xlsx), folders or campaign.json; with --manifest, optional")
    p.add_argument("--unit", default=None, metavar="NAME|FILE|none",
                   help="the ISU's unit description (a shipped name such as yang2016, or a TOML file); none for a damper "
                        "that is not an ISU (default: the shipped unit for isu-bench's own run files, none otherwise)")
    r = p.add_argument_group("reading a bench's own files (docs/reading-your-files.md)")
    r.add_argument("--column", dest="columns", action="append", default=[], metavar="TARGET=SOURCE",
                   help="map a file's column onto a run-format column, with its unit after @ (any unit of its "
                        "dimension: 'force_kN=Load@lbf', 'stroke_mm=Pos@in'); repeat for several")
    r.add_argument("--gain", dest="gains", action="append", default=[], metavar="TARGET=VALUE UNIT",
                   help="a raw signal's calibration: 'force_kN=980.665 N/V' for a column read @V (the unit says what "
                        "the signal becomes); repeat for several")
    r.add_argument("--offset", dest="offsets", action="append", default=[], metavar="TARGET=VALUE UNIT",
                   help="a column's zero: 'force_kN=-12 N' (added after the gain) or 'force_kN=0.02 V' (before it)")
    r.add_argument("--names", default=None, metavar="A,B,...",
                   help="the columns' names of a file without a header, in order, as one comma list (the header the "
                        "file lacks), e.g. 't,x,v,F'; then map them with --column")
    r.add_argument("--skip-rows", type=nonnegative_int, default=None, metavar="N",
                   help="lines above the header to skip (a preamble is found and skipped without it)")
    r.add_argument("--sep", default=",", metavar="CHAR",
                   help="the field separator (default ','; tabs and runs of spaces are found; ';' for a spreadsheet's "
                        "export with a decimal comma; 'whitespace' for runs of spaces)")
    r.add_argument("--decimal", default=".", metavar="CHAR", help="the decimal mark (default '.'; ',' with --sep ';')")
    r.add_argument("--manifest", default=None, type=Path, metavar="FILE.csv",
                   help="a table of the files and their per-file values: a column 'file' (relative to the manifest), "
                        "'part' for a part of a file, and one column per flag named without its dashes (setting, flip, "
                        "temperature-c, current-a, ..., several values separated by ';')")
    r.add_argument("--from-name", default=None, metavar="REGEX",
                   help="take settings and conditions from the files' names: a regular expression with named groups "
                        "called like the manifest's columns, setting among them, e.g. '(?P<setting>\\d+_\\d+)_s'")
    p.add_argument("--program", choices=programs.names(),
                   help="the files' test program when no sidecar says it")
    g = p.add_argument_group(
        "conditions, per file (not a sweep)",
        "What the files do not state: give a flag once for every file, or once per file in the order the files are "
        "listed (named one by one, not as a folder), or once per part of a single file cut into parts "
        "(--allow-gaps, --split-at-s); a manifest gives them per file and per part.")
    for flag, dest, kind, metavar, text in (
        ("--setting", "setting", str, "LABEL", "the test setting (clicks, shim stack, valve position); a setting "
         "column or the sidecar's may give it instead"),
        ("--current-a", "current", nonnegative_float, "A", "control current [A] (the ISU's valve)"),
        ("--temperature-c", "temperature", finite_float, "C", "oil temperature set point [C]"),
        ("--frequency-hz", "frequency_hz", positive_float, "HZ", "excitation frequency [Hz] (else from the stroke)"),
        ("--amplitude-mm", "amplitude_mm", positive_float, "MM", "excitation amplitude [mm] (else from the stroke)"),
        ("--precharge-main-mpa", "precharge_main_mpa", positive_float, "MPA", "main chamber pre-charge [MPa] (else the "
         "unit's; a stiffness run must state it)"),
        ("--precharge-sub-mpa", "precharge_sub_mpa", positive_float, "MPA", "sub chamber pre-charge [MPa] (else the "
         "unit's)"),
    ):
        g.add_argument(flag, dest=dest, type=kind, action="append", metavar=metavar, help=f"{text}; per file")
    c = p.add_argument_group("conditioning (recorded in fit.json)")
    c.add_argument("--flip", dest="flips", action="append", default=[], metavar="QUANTITY[=PATH]",
                   help="reverse stroke or force, recorded the other way (the tool's convention is compression "
                        "positive); =PATH for the files at or under PATH only; repeat for several")
    c.add_argument("--stroke-zero", choices=STROKE_ZERO, default="mean",
                   help="the stroke's zero: the mean of the steady window (default), the first sample, or as recorded")
    c.add_argument("--window-s", dest="window", default=None, metavar="START:END",
                   help="the steady window in seconds from each file's (or part's) first sample (default: found)")
    c.add_argument("--allow-gaps", action="store_true",
                   help="split a file at gaps in its time stamps and fit the parts apart (default: refuse)")
    c.add_argument("--split-at-s", dest="split_at", type=positive_float, action="append", default=[], metavar="S",
                   help="cut every file into parts at these seconds from its first sample; repeat for several (a "
                        "manifest's split-at-s gives them per file)")


def reading_of(args):
    """(unit, reading plan, conditioning settings) that the reading flags ask for."""
    from isu_bench.identify.io.columns import ColumnMapping
    from isu_bench.identify.io.conditioning import ConditioningSettings, Flip, parse_window
    from isu_bench.identify.io.manifest import reading_plan
    from isu_bench.identify.io.records import unit_for_runs

    manifests = manifests_of(args)
    mapping = ColumnMapping.parse(args.columns, sep=args.sep, decimal=args.decimal, names=args.names,
                                  skip_rows=args.skip_rows, gains=args.gains, offsets=args.offsets)
    plan = reading_plan(args.paths or None, manifests=manifests, mapping=mapping, program=args.program,
                        given={"current_A": args.current, "temperature_C": args.temperature,
                               "frequency_Hz": args.frequency_hz, "amplitude_mm": args.amplitude_mm,
                               "precharge_main_MPa": args.precharge_main_mpa,
                               "precharge_sub_MPa": args.precharge_sub_mpa, "setting": args.setting},
                        split_at=args.split_at, allow_gaps=args.allow_gaps)
    unit = unit_for_runs([f.path for f in plan], args.unit)
    conditioning = ConditioningSettings(flips=tuple(Flip.parse(f) for f in args.flips), stroke_zero=args.stroke_zero,
                                        window=None if args.window is None else parse_window(args.window),
                                        allow_gaps=args.allow_gaps)
    return unit, plan, conditioning


def manifests_of(args) -> list:
    """The manifest (--manifest) and the file-name pattern (--from-name) given, read; cached on ``args``."""
    if getattr(args, "_manifests", None) is None:
        from isu_bench.identify.errors import InputError
        from isu_bench.identify.io.manifest import names_manifest, read_manifest

        out = []
        if args.manifest is not None:
            out.append(read_manifest(args.manifest))
        if args.from_name is not None:
            paths = args.paths or [f for m in out for f in m.files]
            if not paths:
                raise InputError("--from-name: give the files or folders whose names hold the settings")
            out.append(names_manifest(args.from_name, paths))
        if not args.paths and not out:
            raise InputError("no run files: give files or folders, or --manifest FILE.csv (`isu identify fit --help`)")
        args._manifests = out
    return args._manifests


def reading_inputs(args) -> list:
    """Every file the reading flags read: the run files (the manifest's, when no PATH is given), the manifest, the unit."""
    from isu_bench.identify.io.manifest import manifest_inputs

    manifests = manifests_of(args)
    paths = args.paths or [f for m in manifests for f in m.files]
    return [*run_inputs(paths), *manifest_inputs(manifests), *unit_input(args.unit)]


def cmd_fit(args) -> int:
    from isu_bench.identify.fit import FitSettings, fit_runs
    from isu_bench.rig.fileio import write_bytes

    started = time.perf_counter()
    check_out_file(args.out, reading_inputs(args))
    unit, plan, conditioning = reading_of(args)
    settings = FitSettings(model=args.model, cv_source=args.cv_source, spring=args.spring, friction=args.friction,
                           temperature_bin=args.temperature_bin, residual_points=args.residual_points,
                           conditioning=conditioning, name=args.name, laws=tuple(args.laws),
                           validate=tuple(held_out_files(args)))
    with runner_of(args) as runner:
        result = fit_runs(plan=plan, unit=unit, settings=settings, command=command_line(), relative_to=args.out.parent,
                          runner=runner)
    write_bytes(args.out, result.json_bytes())
    if not args.quiet:
        print(result.fit_report(out=args.out))
    for w in result["warnings"]:  # every warning on stderr as well, so that --quiet hides none
        print(f"isu: warning: {w}", file=sys.stderr)
    print(f"written {args.out} in {time.perf_counter() - started:.2f} s")
    return 0


def held_out_files(args) -> list[Path]:
    """The runs held out of a fit: ``--validate`` and a manifest's ``validate`` column."""
    from isu_bench.identify.io.manifest import held_out

    return [*args.validate, *held_out(manifests_of(args))]


def _register_predict(sub) -> None:
    p = sub.add_parser(
        "predict",
        help="run a fitted dynamic model free on other runs: predict.csv and one CSV per run",
        description=(
            "Run the dynamic damper model of a fit.json (lag, maxwell, bouc-wen, spencer) on other runs from their "
            "measured stroke and speed (and control current) alone, never corrected by the measured force (a free "
            "run, not a one-step-ahead prediction). The runs are read and conditioned as `isu identify fit` reads "
            "them (the same flags and manifest). Writes DIR/predict.csv (per run and pooled: file, setting, "
            "current_A, samples, r2, nrmse_pct = RMSE/std F, rmse_n, rmse_over_max_pct) and DIR/<run>.csv per run "
            "(time_s, force_measured_n, force_model_n)."
        ),
    )
    p.add_argument("fit", type=Path, metavar="FIT", help="fit.json from `isu identify fit` with a dynamic damper model")
    add_reading_arguments(p)
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="folder for predict.csv and the runs' CSVs")
    add_quiet_argument(p)
    p.set_defaults(func=cmd_predict)


def cmd_predict(args) -> int:
    from isu_bench.identify.predict import predict_runs, prediction_paths, write_prediction

    started = time.perf_counter()
    inputs = [args.fit, *reading_inputs(args)]
    check_out_folder(args.out, inputs)
    unit, plan, conditioning = reading_of(args)
    prediction = predict_runs(args.fit, plan=plan, unit=unit, conditioning=conditioning)
    check_writes(prediction_paths(prediction, args.out), inputs)
    written = write_prediction(prediction, args.out)
    for path in written:
        if not args.quiet or path.name == "predict.csv":
            print(f"written {path}")
    for note in prediction["notes"]:
        print(f"isu: note: {note}", file=sys.stderr)
    if not args.quiet:
        pooled = prediction["pooled"]
        print(f"{len(prediction['runs'])} run(s) predicted free-run by the {prediction['model']} model: pooled NRMSE "
              f"{pooled['nrmse_pct']:.3g} %, R^2 {pooled['r2']:.5f} ({time.perf_counter() - started:.2f} s)")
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
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="folder for the tables")
    add_quiet_argument(p)
    p.set_defaults(func=cmd_tables)


def cmd_tables(args) -> int:
    from isu_bench.identify.io.fitfile import read_fit
    from isu_bench.identify.tables import build_tables, write_tables
    from isu_bench.identify.tables.writer import table_paths

    check_out_folder(args.out, [args.fit])
    tables = build_tables(read_fit(args.fit))
    check_writes(table_paths(tables, args.out), [args.fit])
    for path in write_tables(tables, args.out):
        print(f"written {path}")
    for name, reason in tables.skipped.items():
        if args.quiet:
            print(f"isu: note: {name}: not written ({reason})", file=sys.stderr)
        else:
            print(f"{name}: not written ({reason})")
    return 0


def _register_characterize(sub) -> None:
    p = sub.add_parser(
        "characterize",
        help="the dyno sheet without a model: peak forces, force against velocity, energy per cycle",
        description=(
            "Condition damping runs as the fit does (signs, stroke zero, steady window, velocity, temperature per cycle) "
            "and write, with no model, peak_force.csv (per file and direction: the force at peak velocity averaged over "
            "the steady cycles, compression positive), force_velocity.csv (the force in velocity bins per setting, "
            "temperature bin and direction), loop_energy.csv (the energy dissipated per cycle), a Markdown version of each, and "
            "conditioning.json (what was done to each file)."
        ),
    )
    add_reading_arguments(p)
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="folder for the tables")
    p.add_argument("--temperature-bin-k", dest="temperature_bin", type=positive_float, default=TEMPERATURE_BIN_K, metavar="K",
                   help="width of the force-velocity curve's temperature bins (default 5 K, as the fit's)")
    add_cluster_arguments(p)
    add_quiet_argument(p)
    p.set_defaults(func=cmd_characterize)


def cmd_characterize(args) -> int:
    from isu_bench.identify.characterize import characterize_runs
    from isu_bench.identify.tables.writer import table_paths, write_tables
    from isu_bench.rig.fileio import write_json

    started = time.perf_counter()
    inputs = reading_inputs(args)
    check_out_folder(args.out, inputs)
    unit, plan, conditioning = reading_of(args)
    with runner_of(args) as runner:
        sheet = characterize_runs(plan=plan, unit=unit, conditioning=conditioning, temperature_bin=args.temperature_bin,
                                  runner=runner)
    check_writes([*table_paths(sheet.tables, args.out), args.out / "conditioning.json"], inputs)
    written = write_tables(sheet.tables, args.out)
    write_json(args.out / "conditioning.json", sheet.conditioning)
    for path in [*written, args.out / "conditioning.json"]:
        print(f"written {path}")
    for w in sheet.warnings:
        print(f"isu: warning: {w}", file=sys.stderr)
    if not args.quiet:
        print(f"{sheet.runs} run(s) characterised in {time.perf_counter() - started:.2f} s")
    return 0
