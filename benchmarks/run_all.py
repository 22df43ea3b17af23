"""Run every benchmark of the project, one after the other (``make benchmark``).

Each benchmark is its own script and can be run alone; this one passes ``--quick`` where a
benchmark offers a shortened run, unless ``--full`` is given. Every line a benchmark prints
about a goal (``met`` or ``NOT met``, with its figure or ratio) is gathered and printed again at
the end, so that one run shows every goal; a benchmark that fails is named and the next one runs.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--full", action="store_true", help="run every benchmark at full length")
    args = parser.parse_args(argv)
    failed, goals = [], []
    for script in sorted(HERE.glob("bench_*.py")):
        flags = [] if args.full or "--quick" not in script.read_text() else ["--quick"]
        print(f"\n=== {script.name} {' '.join(flags)}", flush=True)
        process = subprocess.Popen([sys.executable, str(script), *flags], stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        for line in process.stdout:
            print(line, end="", flush=True)
            if GOAL.search(line):
                goals.append((script.name, line.strip()))
        if process.wait() != 0:
            failed.append(script.name)
    print("\n=== goals")
    for name, line in goals:
        print(f"{name:<22s} {line}")
    print(f"{sum('NOT met' not in line for _, line in goals)} of {len(goals)} goals met")
    if failed:
        print(f"\nfailed: {', '.join(failed)}")
    return 1 if failed else 0


GOAL = re.compile(r"\bmet\b")


if __name__ == "__main__":
    raise SystemExit(main())
