"""Offline damping campaign: real-time factor of the twin, with peers run in the same process.

The paper's damping test (4 temperatures x 6 currents = 24 runs, 10 cycles at 0.955 Hz,
sampled at 1 kHz: 251 s of bench time):

- twin only: the 24 runs simulated (vectorised), nothing written;
- campaign: what ``isu rig simulate --program damping`` does (simulate, write CSV + sidecar
  per run with pyarrow in writer threads, campaign.json), and the same with ``--format parquet``;
- the sensor noise: the twin's draws (one block per run) against one ``Generator.normal`` call
  per column (what the twin did; the same numbers), the same 7 columns;
- peer, pandas writer: the same campaign with the CSVs written by ``DataFrame.to_csv``;
- peer, per-sample loop: the same physics stepped one sample at a time in Python (one run,
  extrapolated), the way a naive time-stepping twin would run.

Goals: the CSV campaign at least 1000x real time; the Parquet campaign at least 0.8x the
twin alone (its writing overlapped with the simulation). Run: ``python benchmarks/bench_offline.py``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.rig.campaign import run_campaign
from isu_bench.rig.model import Isu
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.programs.simulation import _motion, simulate
from isu_bench.rig.runspec import sample_times, wheel_motion
from isu_bench.rig.sensors import CHANNELS, standard_normal
from isu_bench.rig.unit import load_unit


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def per_sample_loop(isu, spec, rate_hz, n):
    """The damping run's first n samples stepped one at a time (the same model calls, scalar)."""
    t = sample_times(spec, rate_hz)[:n]
    f_all, v_all = wheel_motion(spec, t)
    th = isu.unit.thermal
    T = spec.temperature_C
    decay = np.exp(-th.conductance / rate_hz / th.heat_capacity)
    out = np.empty(n)
    m = isu.polytropic_index(spec.frequency_Hz)
    charges = dict(precharge_main=spec.precharge_main_MPa * 1e6, precharge_sub=spec.precharge_sub_MPa * 1e6)
    for k in range(n):
        f, v = float(f_all[k]), float(v_all[k])
        spring = isu.spring(f, **charges, m=m)
        loss = isu.spring_loss(f, v, **charges, frequency=spec.frequency_Hz, state=spring)
        dp = isu.damper_pressure(f, v, T, spec.current_A)
        damper = isu.damper_wheel_force(f, dp)
        friction = isu.friction(v, f=f, pressure=spring.p_main + loss.pressure)
        out[k] = spring.wheel_force + loss.wheel_force + damper + friction + isu.stops(f, v)
        power = damper * v
        T = spec.temperature_C + decay * (T - spec.temperature_C) + (1 - decay) / th.conductance * power
    return out


def pandas_campaign(isu, plan, directory):
    for spec in plan:
        run = simulate(isu, spec)
        pd.DataFrame(run.columns).to_csv(Path(directory) / f"{spec.stem}.csv", index=False)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=7, help="rounds of the twin and the campaigns")
    parser.add_argument("--loop-samples", type=int, default=2000, help="samples of the per-sample peer")
    args = parser.parse_args(argv)

    isu = Isu(load_unit())
    plan = damping_plan()
    bench_seconds = sum(len(sample_times(s, 1000.0)) for s in plan) / 1000.0
    samples = bench_seconds * 1000

    def twin_only():
        _motion.cache_clear()
        for spec in plan:
            simulate(isu, spec)

    with tempfile.TemporaryDirectory() as tmp:
        counter = iter(range(10**6))

        def campaign():
            run_campaign(isu, plan, Path(tmp) / f"c{next(counter)}")

        def parquet_campaign():
            run_campaign(isu, plan, Path(tmp) / f"q{next(counter)}", data_format="parquet")

        def pandas_peer():
            d = Path(tmp) / f"p{next(counter)}"
            d.mkdir()
            pandas_campaign(isu, plan, d)

        # rounds of twin, CSV campaign, Parquet campaign: each ratio is taken within a round (the same load),
        # the median over the rounds; the walls are the best of the rounds
        rounds = []
        for _ in range(args.repeat):
            rounds.append((best_of(twin_only, 1), best_of(campaign, 1), best_of(parquet_campaign, 1)))
        t_twin, t_camp, t_parquet = (min(r[k] for r in rounds) for k in range(3))
        parquet_ratio = float(np.median([twin / parquet for twin, _, parquet in rounds]))
        t_pandas = best_of(pandas_peer, 1)
        tracemalloc.start()
        campaign()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        csv_bytes = sum(p.stat().st_size for p in (Path(tmp) / "c0").glob("*.csv"))

    noisy = [c for c in ("stroke_mm", "force_kN", "velocity_mm_s", "temperature_C", "current_A", "p_main_MPa", "p_sub_MPa")]
    sizes = [len(sample_times(s, 1000.0)) for s in plan]

    def noise_table():
        for k, size in enumerate(sizes):
            standard_normal(np.random.default_rng(k), (len(noisy), size))

    def noise_ziggurat():
        for k, size in enumerate(sizes):
            rng = np.random.default_rng(k)
            for name in noisy:
                rng.normal(0.0, CHANNELS[name].noise_sd, size=size)

    t_noise = best_of(noise_table, args.repeat)
    t_ziggurat = best_of(noise_ziggurat, args.repeat)

    n = args.loop_samples
    start = time.perf_counter()
    per_sample_loop(isu, plan[-1], 1000.0, n)
    t_loop_per_sample = (time.perf_counter() - start) / n
    t_loop = t_loop_per_sample * samples

    print(f"damping campaign: {len(plan)} runs, {bench_seconds:.1f} s of bench time, {samples:,.0f} samples, "
          f"{csv_bytes / 1e6:.1f} MB of CSV")
    print(f"{'path':<42}{'wall s':>10}{'x real time':>14}{'time/campaign':>15}")
    rows = [
        ("twin only (vectorised, nothing written)", t_twin),
        ("campaign: isu rig simulate (pyarrow)", t_camp),
        ("campaign: --format parquet", t_parquet),
        ("peer: campaign with pandas to_csv", t_pandas),
        (f"peer: per-sample Python loop (from {n})", t_loop),
    ]
    for name, t in rows:
        print(f"{name:<42}{t:>10.3f}{bench_seconds / t:>14.0f}{t / t_camp:>14.2f}x")
    print(f"peak traced memory of the campaign: {peak / 1e6:.1f} MB")
    print(f"sensor noise, {len(noisy)} columns x {samples:,.0f} samples: one block per run {t_noise * 1e3:.1f} ms, "
          f"a call per column {t_ziggurat * 1e3:.1f} ms ({t_ziggurat / t_noise:.2f}x)")
    print(f"goal >= 1000x real time for the campaign: {bench_seconds / t_camp:.0f}x, "
          f"{'met' if bench_seconds / t_camp >= 1000 else 'NOT met'}")
    print(f"goal Parquet campaign >= 0.8x the twin alone (median of {len(rounds)} rounds): {parquet_ratio:.2f}x, "
          f"{'met' if parquet_ratio >= 0.8 else 'NOT met'}")


if __name__ == "__main__":
    main()
