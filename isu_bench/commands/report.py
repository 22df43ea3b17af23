"""``isu report``: the identification report from fit.json and the run files."""

from __future__ import annotations

import sys
from pathlib import Path

from isu_bench.commands.options import add_deprecated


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
    add_deprecated(p, "--runs", "--run", dest="runs", append=True, convert=Path, nargs="+")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="report folder")
    p.add_argument("--quiet", action="store_true", help="do not list the figures as they are drawn")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from isu_bench.reports.build import build_report

    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr))
    report = build_report(args.fit, args.out, runs=args.runs, progress=say)
    for w in report.warnings:
        print(f"warning: {w}")
    print(f"report: {report.html.resolve()}")
    print(f"markdown: {report.markdown.resolve()} ({len(report.figures)} figures in {report.directory / 'figures'})")
    return 0
