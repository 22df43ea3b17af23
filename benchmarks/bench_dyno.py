"""A damper dyno's campaign: the model-free characterisation and ``--model auto``, against peers in this process.

Ten files of 60 s at 300 Hz (tests/fixtures/dyno.py: a production damper's table behind a
compliance, ramp-up and coast-down, millisecond stamps, an absolute potentiometer recorded
extension positive, an IR thermometer with spikes), the whole command run in this process from
the CSV files to the files it writes:

- ``isu identify characterize`` (reading, checking, conditioning, the three tables, Markdown);
  peer: the same peak forces the way a script would do them, pandas' CSV reader, numpy's
  gradient and a loop over cycles found from the zero crossings, none of the checks;
- ``isu identify fit --model auto`` (both generic models, comparison, report text, fit.json);
  peer: scipy.optimize.least_squares (trust region, 2-point Jacobian) of the piecewise law alone
  on the same conditioned samples.

Goals: characterise in at most 1 s, ``--model auto`` in at most 5 s (2 cores); ``--model auto``
within 2x its scipy peer and the command as a new process within 3x the CSV loading of its
files (ratios taken within rounds, the median printed with the spread). The benchmark runs
OpenBLAS on one thread, as the ``isu`` command does.
Run: ``python benchmarks/bench_dyno.py`` (``--repeat N``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the isu command sets it (isu_bench/cli.py), before numpy

import argparse
import contextlib
import io
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fixtures"))
import dyno  # noqa: E402

from isu_bench.identify.io.columns import ColumnMapping  # noqa: E402
from isu_bench.identify.io.conditioning import ConditioningSettings, Flip, condition_records  # noqa: E402
from isu_bench.identify.io.records import load_records  # noqa: E402
from isu_bench.identify.models import piecewise  # noqa: E402
from isu_bench.identify.models.generic import SMOOTHING_SPEED  # noqa: E402
from isu_bench.cli import main  # noqa: E402

FILES, SECONDS, RATE = 10, 60.0, 300.0


def campaign(root: Path) -> list:
    out = []
    for k, f in enumerate(np.linspace(0.2, 1.25, FILES)):
        steady = int(round((SECONDS - 2.5 / f - 2.0) * f))
        out.append(dyno.make_file(dyno.DynoRun(name=f"run{k:02d}", frequency_hz=float(f), steady_cycles=steady,
                                               seed=k, setting="3 clicks" if k % 2 else "5 clicks"), root))
    return out


def best(fn, repeat):
    times, value = [], None
    for _ in range(repeat):
        started = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - started)
    return min(times), value


def quietly(argv) -> int:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        return main([str(a) for a in argv])


def peak_force_peer(files) -> list:
    """Peak forces as a script does them: no checks, no conditioning beyond a crossing-based cycle cut."""
    rows = []
    for path in files:
        df = pd.read_csv(path)
        t = (pd.to_datetime(df["Time"]) - pd.to_datetime(df["Time"].iloc[0])).dt.total_seconds().to_numpy()
        x = -df["Travel (mm)"].to_numpy() * 1e-3
        F = df["Force (N)"].to_numpy()
        v = np.gradient(x, t)
        centre = np.median(x)
        ups = np.flatnonzero((x[:-1] < centre) & (x[1:] >= centre))
        for a, b in zip(ups[:-1], ups[1:]):
            i = a + int(np.argmax(v[a:b]))
            rows.append((path.name, float(v[i]), float(F[i])))
    return rows


def scipy_peer(records) -> float:
    """The piecewise law with an offset and a stiffness, fitted by scipy on every conditioned sample."""
    v = np.concatenate([r.speed.values for r in records])
    x = np.concatenate([r.data["stroke"] for r in records])
    F = np.concatenate([r.data["force"] for r in records])
    up = v > 0

    def residual(theta):
        c = dict(zip(("C_LS", "C_HS", "v_knee"), theta[0:3]))
        r = dict(zip(("C_LS", "C_HS", "v_knee"), theta[3:6]))
        law = np.where(up, piecewise.force(np.fmax(v, 0), c), -piecewise.force(np.fmax(-v, 0), r))
        return F - (theta[6] + theta[7] * x + theta[8] * np.tanh(v / SMOOTHING_SPEED) + law)

    start = np.array([8e3, 1e3, 0.08, 6e3, 2e3, 0.08, 30.0, 3e3, 10.0])
    result = least_squares(residual, start, method="trf", x_scale=np.abs(start), xtol=1e-10, ftol=1e-10)
    return float(result.cost)


def run(repeat: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        made = time.perf_counter()
        files = campaign(root / "bench")
        made = time.perf_counter() - made
        samples = sum(len(f.frame) for f in files)
        cols = dyno.COLUMNS + ("--column", "setting=Setting")
        reading = [root / "bench", *cols, "--flip", "stroke"]
        t_char, code = best(lambda: quietly(["identify", "characterize", *reading, "--out", root / "sheet"]), repeat)
        assert code == 0, "characterize failed"
        t_peer, _ = best(lambda: peak_force_peer([f.path for f in files]), repeat)
        t_auto, code = best(lambda: quietly(["identify", "fit", *reading, "--out", root / "fit.json", "--quiet"]), repeat)
        assert code == 0, "fit failed"
        mapping = ColumnMapping.parse([c for c in cols if c != "--column"])
        records = load_records([root / "bench"], unit=None, mapping=mapping)
        conditioned, _ = condition_records(records, ConditioningSettings(flips=(Flip("stroke"),)),
                                           smoothing_speed=SMOOTHING_SPEED)
        t_scipy, _ = best(lambda: scipy_peer(conditioned), max(1, repeat // 2))
        # rounds of (--model auto in this process, its scipy peer), and of (the command as a new process, the CSV
        # loading of its files): each ratio taken within a round, so that both sides see the same load
        auto_rounds, process_rounds = [], []
        command = [sys.executable, "-m", "isu_bench", "identify", "fit", *map(str, reading), "--out",
                   str(root / "fit2.json"), "--quiet"]
        for _ in range(repeat):
            t_a, _ = best(lambda: quietly(["identify", "fit", *reading, "--out", root / "fit.json", "--quiet"]), 1)
            t_s, _ = best(lambda: scipy_peer(conditioned), 1)
            auto_rounds.append(t_a / t_s)
            t_l, _ = best(lambda: load_records([root / "bench"], unit=None, mapping=mapping), 1)
            started = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True)
            process_rounds.append((time.perf_counter() - started) / t_l)
    print(f"campaign: {FILES} files x {SECONDS:g} s at {RATE:g} Hz, {samples:,} samples (made in {made:.2f} s)\n")
    print(f"{'step':<62s} {'wall [s]':>9s}")
    print(f"{'isu identify characterize (read, check, condition, 3 tables, md)':<62s} {t_char:9.3f}")
    print(f"{'  peer: pandas + np.gradient + a loop over cycles, no checks':<62s} {t_peer:9.3f}   "
          f"ratio {t_char / t_peer:.2f}x the peer's time")
    print(f"{'isu identify fit --model auto (2 models, BIC, fit.json)':<62s} {t_auto:9.3f}")
    print(f"{'  peer: scipy least_squares of the piecewise law alone':<62s} {t_scipy:9.3f}   "
          f"ratio {t_auto / t_scipy:.2f}x the peer's time")
    ok_char, ok_auto = t_char <= 1.0, t_auto <= 5.0
    auto, process = float(np.median(auto_rounds)), float(np.median(process_rounds))
    print(f"\ncharacterise in at most 1 s: {'met' if ok_char else 'NOT met'} ({t_char:.2f} s)")
    print(f"--model auto in at most 5 s: {'met' if ok_auto else 'NOT met'} ({t_auto:.2f} s)")
    print(f"--model auto / scipy peer (piecewise alone) <= 2x: {'met' if auto <= 2 else 'NOT met'} ({auto:.2f}x, median "
          f"of {len(auto_rounds)} rounds, spread {min(auto_rounds):.2f}-{max(auto_rounds):.2f}x)")
    print(f"isu identify fit (new process) / CSV loading of its files <= 3x: {'met' if process <= 3 else 'NOT met'} "
          f"({process:.2f}x, median of {len(process_rounds)} rounds, spread {min(process_rounds):.2f}-"
          f"{max(process_rounds):.2f}x)")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    raise SystemExit(run(parser.parse_args().repeat))
