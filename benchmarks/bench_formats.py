"""Run file formats: writing and reading the paper's campaign as CSV and as Parquet, and the offline campaign in each.

The paper's campaign is every test of Section 4.1 (``isu rig session --program paper``): 24
damping, 16 stiffness and 4 valve runs, 1,090 s of bench time at 1 kHz. Measured in one
process, CSV (pyarrow's writer, the default format) being the peer of every ratio:

- write: the 44 runs, already simulated, written with :func:`isu_bench.rig.runfiles.writer.write_run`
  (data file and sidecar, each atomically with fsync), one after the other;
- read: the 44 runs read back with :func:`isu_bench.rig.runfiles.reader.read_run`, as every reader does
  (sidecar, the recorded samples and SHA-256 checked, every value checked finite, time
  increasing);
- campaign: what ``isu rig simulate`` does for the three programs (simulate, write in
  writer threads, campaign.json as runs finish), as x real time; the twin alone (simulated,
  nothing written) is the ceiling a format can approach.

Goal: the offline campaign at >= 5,000x real time with Parquet.
Run: ``python benchmarks/bench_formats.py`` (``--quick``: fewer repeats).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from isu_bench.rig.campaign import run_campaign
from isu_bench.rig.model import Isu
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.programs.simulation import _motion, simulate
from isu_bench.rig.programs.stiffness import stiffness_plan
from isu_bench.rig.programs.valve import valve_plan
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.runfiles.sidecar import sidecar_for
from isu_bench.rig.runfiles.writer import write_run
from isu_bench.rig.runspec import sample_times
from isu_bench.rig.unit import load_unit

FORMATS = ("csv", "parquet")
GOAL = 5000.0


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="two repeats")
    args = parser.parse_args(argv)
    repeat = 2 if args.quick else args.repeat

    isu = Isu(load_unit())
    plan = damping_plan() + stiffness_plan() + valve_plan()
    samples = sum(len(sample_times(s, 1000.0)) for s in plan)
    bench_seconds = samples / 1000.0
    runs = [simulate(isu, spec) for spec in plan]

    def twin_only():
        _motion.cache_clear()
        for spec in plan:
            simulate(isu, spec)

    with tempfile.TemporaryDirectory() as tmp:
        counter = iter(range(10**6))
        written = {}

        def write(fmt):
            folder = Path(tmp) / f"w{next(counter)}"
            for run in runs:
                meta = sidecar_for(run.spec.conditions(), unit=isu.unit, seed=0, rate_hz=1000.0, noise=1.0,
                                   source="simulate", directory=folder, data_format=fmt)
                write_run(folder, run.spec.stem, run.columns, meta, data_format=fmt)
            written[fmt] = folder

        def read(fmt):
            for path in run_paths([written[fmt]]):
                read_run(path)

        def campaign(fmt):
            _motion.cache_clear()
            run_campaign(isu, plan, Path(tmp) / f"c{next(counter)}", data_format=fmt)

        t_write = {fmt: best_of(lambda: write(fmt), repeat) for fmt in FORMATS}
        t_read = {fmt: best_of(lambda: read(fmt), repeat) for fmt in FORMATS}
        size = {fmt: sum(p.stat().st_size for p in run_paths([written[fmt]])) for fmt in FORMATS}
        t_camp = {fmt: best_of(lambda: campaign(fmt), repeat) for fmt in FORMATS}
        t_twin = best_of(twin_only, repeat)

    print(f"paper campaign: {len(plan)} runs, {bench_seconds:,.1f} s of bench time, {samples:,} samples; best of {repeat}")
    print(f"{'':<34}{'csv':>12}{'parquet':>12}{'parquet/csv':>13}")
    print(f"{'data files on disk [MB]':<34}{size['csv'] / 1e6:>12.2f}{size['parquet'] / 1e6:>12.2f}"
          f"{size['parquet'] / size['csv']:>12.2f}x")
    for name, t in (("write 44 runs [s]", t_write), ("read 44 runs, checked [s]", t_read)):
        print(f"{name:<34}{t['csv']:>12.3f}{t['parquet']:>12.3f}{t['parquet'] / t['csv']:>12.2f}x")
    for name, t in (("write [million samples/s]", t_write), ("read [million samples/s]", t_read)):
        print(f"{name:<34}{samples / t['csv'] / 1e6:>12.2f}{samples / t['parquet'] / 1e6:>12.2f}"
              f"{t['csv'] / t['parquet']:>12.2f}x")
    print(f"{'offline campaign [s]':<34}{t_camp['csv']:>12.3f}{t_camp['parquet']:>12.3f}"
          f"{t_camp['parquet'] / t_camp['csv']:>12.2f}x")
    print(f"{'offline campaign [x real time]':<34}{bench_seconds / t_camp['csv']:>12.0f}"
          f"{bench_seconds / t_camp['parquet']:>12.0f}")
    print(f"twin alone, nothing written: {t_twin:.3f} s, {bench_seconds / t_twin:,.0f}x real time (the ceiling); writing "
          f"adds {t_camp['csv'] - t_twin:+.3f} s with CSV, {t_camp['parquet'] - t_twin:+.3f} s with Parquet")
    met = bench_seconds / t_camp["parquet"] >= GOAL
    print(f"goal >= {GOAL:,.0f}x real time for the campaign with Parquet: {'met' if met else 'NOT met'}")


if __name__ == "__main__":
    main()
