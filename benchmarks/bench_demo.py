"""``isu demo`` as a new user runs it: a new process, an empty output folder, the wall time per step.

    .venv/bin/python benchmarks/bench_demo.py            # best of 2
    .venv/bin/python benchmarks/bench_demo.py --repeat 3

The demo (a virtual CAN rig session of the damping and valve programs in fast mode, the fit,
Tables 3, 4 and 9, the report) is started as ``python -m isu_bench demo --out DIR`` into a new
temporary folder each time, imports included, as after ``make demo``'s set-up; its step headers
are timed as they arrive on its standard output. Beside it, the peer in this process: the
interpreter's own start with numpy imported (the floor of any new process). Goal: the demo
within 20 s on this 2-core machine (the README states the figure), reported with the spread of
the repeats.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GOAL_S = 20.0


def demo_once(folder: Path) -> tuple[float, list[tuple[str, float]]]:
    """The demo's wall time and each step's (title, seconds)."""
    errors = tempfile.TemporaryFile("w+")  # not a pipe: a full pipe would stop the demo
    started = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "isu_bench", "demo", "--out", str(folder)], stdout=subprocess.PIPE,
                               stderr=errors, text=True)
    marks = [("start-up and imports", started)]
    for line in process.stdout:
        if line.startswith("== "):
            marks.append((line[3:].split(":")[0].strip(), time.perf_counter()))
    if process.wait() != 0:
        errors.seek(0)
        raise SystemExit(f"isu demo failed with exit code {process.returncode}: {errors.read()[-500:]}")
    ended = time.perf_counter()
    steps = [(title, (marks[k + 1][1] if k + 1 < len(marks) else ended) - t) for k, (title, t) in enumerate(marks)]
    return ended - started, steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    walls, best_steps, floors = [], None, []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            started = time.perf_counter()
            subprocess.run([sys.executable, "-c", "import numpy"], check=True)
            floors.append(time.perf_counter() - started)
            wall, steps = demo_once(Path(tmp) / f"demo{k}")
            walls.append(wall)
            if wall == min(walls):
                best_steps = steps
    print(f"isu demo, new process into an empty folder, {args.repeat} runs: best {min(walls):.1f} s, "
          f"spread {min(walls):.1f}-{max(walls):.1f} s")
    for title, seconds in best_steps:
        print(f"  {title:<48s} {seconds:6.2f} s")
    print(f"peer: a new interpreter importing numpy {min(floors):.2f} s (demo / that: {min(walls) / min(floors):.0f}x)")
    print(f"goal: isu demo within {GOAL_S:g} s: {'met' if min(walls) <= GOAL_S else 'NOT met'} ({min(walls):.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
