"""Run every benchmark of the project, one after the other (``make benchmark``).

Each benchmark is its own script and can be run alone; this one passes ``--quick`` where a
benchmark offers a shortened run, unless ``--full`` is given.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--full", action="store_true", help="run every benchmark at full length")
    args = parser.parse_args(argv)
    failed = []
    for script in sorted(HERE.glob("bench_*.py")):
        flags = [] if args.full or "--quick" not in script.read_text() else ["--quick"]
        print(f"\n=== {script.name} {' '.join(flags)}", flush=True)
        if subprocess.run([sys.executable, str(script), *flags]).returncode != 0:
            failed.append(script.name)
    if failed:
        print(f"\nfailed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
