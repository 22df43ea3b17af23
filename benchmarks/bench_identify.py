"""The damper fit: casadi path against scipy.optimize.least_squares with an exact Jacobian.

    .venv/bin/python benchmarks/bench_identify.py            # best of 3
    .venv/bin/python benchmarks/bench_identify.py --repeat 5

The paper's damping campaign (24 runs: 30, 50, 80, 140 C x 0 to 1.5 A, 10 cycles at 1 kHz,
the bench's default sensor noise) is simulated into a temporary folder and read back from
CSV. Both paths fit the same residuals from the same start values (c_v per current from the
unit's valve table, the same separation): the casadi path (identify/problem.py: MX graph
over 2048-sample chunks, mapped over blocks on two threads, J'J and J'r by casadi's AD,
bounded Levenberg-Marquardt on them) and scipy's least_squares, ``lm`` (MINPACK) and
``trf``, with the analytic Jacobian of benchmarks/baseline.py on the same parameters scaled
to order one. Each path's wall time includes its build: for casadi the symbolic functions
(their process cache cleared before every repeat), the map and the data's layout; for scipy
the concatenated arrays. The CSV loading and the shared set-up (separation, start values)
are timed beside them, and the whole ``isu identify fit`` of the campaign (a new process,
imports included), against the CSV loading timed in the same round. Goals: final costs equal
within 1e-6 relative; casadi at least 2x faster than scipy; ``isu identify fit`` under 3 s and
within 3x the CSV loading of its runs (median of the rounds).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from baseline import NumpyDamperProblem  # benchmarks/baseline.py, beside this script
from isu_bench.identify.core.problem import Problem, block_functions, chunk_functions
from isu_bench.identify.core.solver import levenberg_marquardt
from isu_bench.identify.io.records import load_records
from isu_bench.identify.models.valve import ValveCharacteristic
from isu_bench.identify.models.vane import DamperEstimator
from isu_bench.rig.campaign import run_campaign
from isu_bench.rig.model import Isu
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.unit import load_unit

ISU = [sys.executable, "-m", "isu_bench"]


def best(fn, repeat):
    """Best wall time of ``repeat`` calls and the last call's result."""
    times, out = [], None
    for _ in range(repeat):
        started = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - started)
    return min(times), out


def casadi_path(setup):
    chunk_functions.cache_clear()
    block_functions.cache_clear()
    problem = Problem(setup.structure, setup.segments, len(setup.specs))
    specs = setup.specs
    x, (cost, _, _), report = levenberg_marquardt(
        problem.normal_equations, np.array([s.initial for s in specs]),
        lower=np.array([s.lower for s in specs]), upper=np.array([s.upper for s in specs]),
        vary=np.array([s.vary for s in specs]), scale=np.array([s.scale for s in specs]),
    )
    return x, float(cost), report.iterations, problem.evaluations


def scipy_path(setup, method):
    problem = NumpyDamperProblem(setup)
    x, cost, result = problem.solve(method=method, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    return x, cost, result.nfev, result.njev


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    unit = load_unit()
    with tempfile.TemporaryDirectory() as tmp:
        runs = Path(tmp) / "damping"
        result = run_campaign(Isu(unit), damping_plan(), runs, seed=0)
        print(f"campaign: {len(result.written)} damping runs, {result.simulated_seconds:.0f} s of bench time at 1 kHz")
        t_load, records = best(lambda: load_records([runs], unit=unit), args.repeat)
        samples = sum(r.samples for r in records)
        estimator = DamperEstimator(unit)
        characteristic = ValveCharacteristic.from_unit(unit)
        t_setup, setup = best(lambda: estimator.setup(records, characteristic), args.repeat)
        t_casadi, (x_c, cost_c, iterations, evaluations) = best(lambda: casadi_path(setup), args.repeat)
        scipy = {m: best(lambda m=m: scipy_path(setup, m), args.repeat) for m in ("lm", "trf")}
        t_full, fit = best(lambda: estimator.fit(records, characteristic), args.repeat)
        cli, per_round = [], []
        for _ in range(args.repeat):  # each round: the loading, then the whole command, so that both see one load
            t_round_load, _ = best(lambda: load_records([runs], unit=unit), 1)
            started = time.perf_counter()
            subprocess.run([*ISU, "identify", "fit", str(runs), "--out", str(Path(tmp) / "fit.json"), "--quiet"],
                           check=True, capture_output=True)
            cli.append(time.perf_counter() - started)
            per_round.append(cli[-1] / t_round_load)
    n_free = sum(s.vary for s in setup.specs)
    print(f"{samples} samples, {n_free} parameters estimated\n")
    print(f"{'step':<58s} {'wall [s]':>9s}")
    print(f"{'CSV loading (24 files, checked, SI)':<58s} {t_load:9.3f}")
    print(f"{'shared set-up (separation, bins, start values)':<58s} {t_setup:9.3f}")
    print(f"{'casadi: build + solve (' + str(iterations) + ' iterations, ' + str(evaluations) + ' evaluations)':<58s} "
          f"{t_casadi:9.3f}")
    ok = True
    for method, (t, (x_s, cost_s, nfev, njev)) in scipy.items():
        rel = abs(cost_s - cost_c) / cost_s
        ok &= rel <= 1e-6
        print(f"{f'scipy least_squares {method}: build + solve ({nfev} f, {njev} J)':<58s} {t:9.3f}"
              f"   cost {cost_s:.10e}  rel. difference {rel:.1e}   speed-up {t / t_casadi:.1f}x")
    print(f"{'casadi cost':<58s} {'':9s}   cost {cost_c:.10e}")
    print(f"{'casadi estimator with statistics (Newey-West covariance)':<58s} {t_full:9.3f}")
    print(f"{'isu identify fit (new process, imports, fit.json)':<58s} {min(cli):9.3f}")
    fastest = min(t for t, _ in scipy.values())
    ratio = fastest / t_casadi
    print(f"\nratio scipy (fastest) / casadi: {ratio:.1f}x   (goal >= 2x: {'met' if ratio >= 2 else 'NOT met'})")
    print(f"final costs equal within 1e-6 relative: {'yes' if ok else 'NO'}")
    print(f"isu identify fit under 3 s: {'met' if min(cli) < 3 else 'NOT met'} ({min(cli):.2f} s)")
    over = float(np.median(per_round))
    print(f"isu identify fit (new process) / CSV loading of the same runs: {over:.2f}x, median of {len(per_round)} "
          f"rounds (spread {min(per_round):.2f}-{max(per_round):.2f}x)   (goal <= 3x: {'met' if over <= 3 else 'NOT met'})")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
