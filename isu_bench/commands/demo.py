"""``isu demo``: the whole job on the embedded default unit, as a new user's first command.

1. a virtual CAN rig session of the paper's damping and valve programs in fast mode
   (``isu rig session --program damping|valve --fast``);
2. the fit (``isu identify fit``) and the paper-layout tables (``isu identify tables``);
3. the report (``isu report``).

Each step is the command a user would type, run in this process; a folder that already
holds complete runs is resumed, not redone.
"""

from __future__ import annotations

import time
from pathlib import Path

from isu_bench.commands.common import nonnegative_int
from isu_bench.commands.options import add_quiet_argument
from isu_bench.commands.outputs import check_out_folder, out_path
from isu_bench.rig.errors import IsuError


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run a CAN rig session, fit the damper and write the report (the whole job)",
        description=(
            "The whole job on the embedded default unit: a virtual CAN rig session of the paper's damping and valve "
            "programs in fast mode, the fit, Tables 3, 4 and 9, and the identification report."
        ),
    )
    p.add_argument("--out", type=out_path, default=Path("out/demo"), metavar="DIR", help="output folder (default out/demo)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="sensor noise seed (default 0)")
    add_quiet_argument(p)
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    main = args.isu_main  # the command line's own entry point (isu.cli sets it): the demo composes the commands

    out = check_out_folder(args.out)
    runs, fit, tables, report = out / "runs", out / "fit.json", out / "tables", out / "report"
    quiet = ["--quiet"] if args.quiet else []
    steps = [
        ("CAN rig session, damping program",
         ["rig", "session", "--program", "damping", "--fast", "--seed", args.seed, "--out", runs, *quiet]),
        ("CAN rig session, valve program",
         ["rig", "session", "--program", "valve", "--fast", "--seed", args.seed, "--out", runs, *quiet]),
        ("fit", ["identify", "fit", runs, "--out", fit, *quiet]),
        ("Tables 3, 4 and 9", ["identify", "tables", fit, "--out", tables, *quiet]),
        ("report", ["report", fit, "--run", runs, "--out", report, "--quiet"]),
    ]
    started = time.perf_counter()
    for number, (title, argv) in enumerate(steps, start=1):
        shown = " ".join(str(a) for a in argv)
        if not args.quiet:
            print(f"\n== {number}/{len(steps)} {title}: isu {shown}", flush=True)
        code = main([str(a) for a in argv])
        if code != 0:
            raise IsuError(f"demo step {number} ({title}) failed with exit code {code}; run `isu {shown}` to see why")
    if not args.quiet:
        print(f"\ndemo done in {time.perf_counter() - started:.1f} s")
    print(f"open the report: {(report / 'index.html').resolve()}")
    return 0
