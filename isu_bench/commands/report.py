"""``isu report``: the identification report from fit.json and the run files."""

from __future__ import annotations

import sys
from pathlib import Path

from isu_bench.commands.options import add_quiet_argument
from isu_bench.commands.outputs import check_out_folder, out_path, run_inputs


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="write the identification report (HTML and Markdown)",
        description=(
            "Render the identification report from fit.json (isu identify fit) and the run files: a self-contained "
            "index.html (figures embedded, opens offline), report.md, and each figure as a PNG file. The report never "
            "refits."
        ),
    )
    p.add_argument("fit", type=Path, metavar="FIT_JSON", help="fit.json from `isu identify fit`")
    p.add_argument("--run", dest="runs", type=Path, action="append", metavar="PATH",
                   help="a run CSV, folder or campaign.json to draw (default: the fit's input files); repeat for several")
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="report folder")
    add_quiet_argument(p)
    p.set_defaults(func=cmd_report)


def _writes(relative: Path) -> bool:
    """Whether the report writes at ``relative`` in its folder: index.html, report.md, figures/NAME.png."""
    parts = relative.parts
    return parts in (("index.html",), ("report.md",)) or (len(parts) == 2 and parts[0] == "figures"
                                                          and relative.suffix == ".png")


def _inputs(args) -> list[Path]:
    """The files the report reads: fit.json, and the runs given (else the fit's inputs, where they exist)."""
    from isu_bench.identify.io.fitfile import read_fit

    if args.runs:
        return [args.fit, *run_inputs(args.runs)]
    files = []
    for entry in read_fit(args.fit).get("provenance", {}).get("inputs", []):  # where the report looks for each
        for path in (args.fit.parent / entry["from_fit"] if entry.get("from_fit") else None, Path(entry["path"])):
            if path is not None:
                files += [path, path.with_suffix(".json")]
    return [args.fit, *(f for f in files if f.exists())]


def cmd_report(args) -> int:
    from isu_bench.reports.build import build_report

    check_out_folder(args.out, _inputs(args), writes=_writes)
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr))
    report = build_report(args.fit, args.out, runs=args.runs, progress=say)
    for w in report.warnings:  # on stderr, as every command's warnings, so that --quiet hides none
        print(f"isu: warning: {w}", file=sys.stderr)
    print(f"report: {report.html.resolve()}")
    print(f"markdown: {report.markdown.resolve()} ({len(report.figures)} figures in {report.directory / 'figures'})")
    return 0
