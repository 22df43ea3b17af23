"""A batch on Dask against the same batch in this process: a 100-file characterisation and a 200-sample study.

In one run, on one machine:

- **characterisation**: 100 dyno files (tests/fixtures/dyno.py: 20 s at 500 Hz each, a
  production damper's table behind a compliance, ramps, a thermometer with spikes, six settings),
  read, checked and conditioned one task per file, then the three tables
  (:func:`isu_bench.identify.characterize.characterize_runs`);
- **study**: ``isu rig study`` of 200 samples (three tolerances, each sample four damping runs,
  30 and 80 C at 0 and 0.8 A, simulated and read off: :func:`isu_bench.rig.study.run_study`);

each serially (``--serial``) and on a local cluster of 2 single-threaded workers on 127.0.0.1
(``--workers 2``), the cluster started once and warmed (its start-up is printed apart: a
batch on an existing cluster does not pay it). Printed: the wall time of each, the
throughput ratio (goal: the cluster at least 1.7x serial on 2 workers), the per-task overhead
(200 empty tasks, as Dask tasks and through the runner, which cuts a batch into a few Dask tasks per
worker), and, end to end, ``isu identify characterize`` of the
100 files by default (which starts the local cluster itself once the rest of the batch pays).
The outputs of the serial and the cluster runs are checked equal.

Run: ``python benchmarks/bench_dask.py`` (``--quick``: 40 files and 80 samples).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fixtures"))
import dyno  # noqa: E402

from isu_bench.cli import main  # noqa: E402

GOAL = 1.7
STUDY = """program = "damping"
samples = {samples}
seed = 11
rate_hz = 400.0
[conditions]
temperature-c = [30.0, 80.0]
current-a = [0.0, 0.8]
cycles = 4
[[parameter]]
name = "c_w"
value = "damper.coefficients.c_w"
distribution = "normal"
relative = 0.10
[[parameter]]
name = "precharge"
condition = "precharge-main-mpa"
distribution = "uniform"
relative = 0.03
[[parameter]]
name = "gap"
value = "valve.current_map.opening"
distribution = "normal"
absolute = 0.005
"""


def archive(root: Path, files: int) -> list:
    out = []
    for k in range(files):
        f = 0.6 + 0.9 * (k % 10) / 9
        steady = int(round((20.0 - 2.5 / f - 2.0) * f))
        out.append(dyno.make_file(dyno.DynoRun(name=f"run{k:03d}", frequency_hz=f, steady_cycles=steady, seed=k,
                                               rate_hz=500.0, setting=f"{3 + k % 6} clicks"), root).path)
    return out


def _noop(x):
    return x


def timed(fn):
    started = time.perf_counter()
    value = fn()
    return time.perf_counter() - started, value


def run(files: int, samples: int) -> int:
    from isu_bench.identify.characterize import characterize_runs
    from isu_bench.identify.io.columns import ColumnMapping
    from isu_bench.identify.io.conditioning import ConditioningSettings, Flip
    from isu_bench.rig.cluster import CHUNKS_PER_WORKER, Runner, Where
    from isu_bench.rig.study import read_study, run_study
    from isu_bench.rig.unit import load_unit

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        made, paths = timed(lambda: archive(root / "bench", files))
        (root / "study.toml").write_text(STUDY.format(samples=samples))
        cols = [c for c in dyno.COLUMNS + ("--column", "setting=Setting") if c != "--column"]
        reading = dict(paths=paths, mapping=ColumnMapping.parse(cols),
                       conditioning=ConditioningSettings(flips=(Flip("stroke"),)))
        study, unit = read_study(root / "study.toml"), load_unit()
        (root / "warm.toml").write_text(STUDY.format(samples=10))
        warm = read_study(root / "warm.toml")
        print(f"archive: {files} files x 20 s at 500 Hz (made in {made:.1f} s); study: {study.samples} samples "
              f"({len(study.parameters)} parameters, Saltelli N = {study.base_samples})\n")

        serial = Runner(Where(serial=True))
        characterize_runs(**{**reading, "paths": paths[:4]}, runner=serial)  # warm, as the workers are below
        run_study(warm, unit, runner=serial)
        t_char_serial, sheet_serial = timed(lambda: characterize_runs(**reading, runner=serial))
        t_study_serial, study_serial = timed(lambda: run_study(study, unit, runner=serial))
        t_noop_serial, _ = timed(lambda: serial.map(_noop, range(200)))

        t_start, cluster = timed(lambda: Runner(Where(workers=2, quiet=True)))
        with cluster:
            t_connect, _ = timed(lambda: cluster.client)
            # warm: each worker imports what the tasks need (scipy.signal, casadi, the twin) before the clock starts
            characterize_runs(**{**reading, "paths": paths[:4]}, runner=cluster)
            run_study(warm, unit, runner=cluster)
            t_char, sheet = timed(lambda: characterize_runs(**reading, runner=cluster))
            t_study, on_cluster = timed(lambda: run_study(study, unit, runner=cluster))
            t_noop, _ = timed(lambda: cluster.map(_noop, range(200)))
            client = cluster.client
            t_dask_noop, _ = timed(lambda: client.gather(client.map(_noop, range(200), pure=False)))
        same = (sheet.tables.frames.keys() == sheet_serial.tables.frames.keys()
                and all(sheet.tables.frames[n].equals(sheet_serial.tables.frames[n]) for n in sheet.tables.frames)
                and on_cluster.samples.equals(study_serial.samples))

        argv = ["identify", "characterize", *paths, *dyno.COLUMNS, "--column", "setting=Setting", "--flip", "stroke"]
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()):
            t_cli_serial, _ = timed(lambda: main([str(a) for a in [*argv, "--out", root / "s", "--serial"]]))
            with contextlib.redirect_stderr(err):
                t_cli_default, _ = timed(lambda: main([str(a) for a in [*argv, "--out", root / "d"]]))
    started = "started a local cluster" if "local Dask cluster" in err.getvalue() else "stayed in this process"

    print(f"local cluster: 2 workers on 127.0.0.1, started in {t_start + t_connect:.2f} s (not in the figures below)\n")
    print(f"{'batch':<44s} {'serial [s]':>10s} {'2 workers [s]':>14s} {'ratio':>7s}")
    rows = [(f"characterise {files} files", t_char_serial, t_char),
            (f"study of {len(study_serial.samples)} samples", t_study_serial, t_study)]
    for name, a, b in rows:
        print(f"{name:<44s} {a:10.2f} {b:14.2f} {a / b:6.2f}x")
    print(f"\nper-task overhead (200 empty tasks): {t_dask_noop / 200 * 1e3:.2f} ms per Dask task; "
          f"{(t_noop - t_noop_serial) / 200 * 1e3:.3f} ms per item through the runner, which cuts a batch into "
          f"{CHUNKS_PER_WORKER} Dask tasks per worker (in this process: {t_noop_serial / 200 * 1e3:.3f} ms)")
    print(f"end to end, isu identify characterize of {files} files: --serial {t_cli_serial:.2f} s, default "
          f"{t_cli_default:.2f} s ({started})")
    print(f"outputs of the serial and the cluster runs equal: {'yes' if same else 'NO'}\n")
    ok = True
    for name, a, b in rows:
        met = a / b >= GOAL
        ok &= met
        print(f"{name}: throughput on 2 workers at least {GOAL}x serial: {'met' if met else 'NOT met'} ({a / b:.2f}x)")
    return 0 if ok and same else 1


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="40 files and 80 samples")
    args = parser.parse_args()
    raise SystemExit(run(40 if args.quick else 100, 80 if args.quick else 200))
