"""``isu``: the bench twin, the identification and the report from one entry point.

Errors a user can cause (:class:`isu_bench.rig.errors.IsuError`) and a bad flag print one line on
stderr and exit with code 2; a Python warning that reaches this far is a one-line note; anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations

import os
import sys

# numpy's OpenBLAS runs each product on a thread per core; the products of a fit are small, and on a busy
# machine those threads wait for one another (a fit's residual autocorrelation took 0.3-1.9 s on two
# threads, 0.03 s on one, on this 2-core machine under load). One thread, unless the user's environment
# says otherwise; set before anything imports numpy (nothing above does).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from isu_bench import __version__
from isu_bench.rig.errors import IsuError
from isu_bench.commands import demo, identify, report, rig
from isu_bench.commands.common import Parser, one_line, running, warnings_as_notes


def build_parser() -> Parser:
    parser = Parser(
        prog="isu",
        description="Digital twin of an ISU suspension test bench, and identification of its vane damper.",
    )
    parser.add_argument("--version", action="version", version=f"isu-bench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (rig, identify, report, demo):
        module.register(sub)
    parser.set_defaults(isu_main=main)  # for commands that compose others (isu demo), without importing this module
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with running(argv), warnings_as_notes():
            return int(args.func(args) or 0)
    except IsuError as exc:
        print(f"isu: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("isu: interrupted; complete runs are kept, the current one is marked incomplete", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except MemoryError:  # the readers refuse what they can see will not fit; the rest of a pipeline may still not
        print("isu: error: out of memory (the inputs' samples do not fit in what this process may allocate): give fewer "
              "or shorter files, or run where there is more memory", file=sys.stderr)
        return 2
