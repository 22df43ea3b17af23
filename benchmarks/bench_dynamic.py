"""Dynamic damper models: their speed against a peer in this process, and their measured goals.

Speed (2 cores):

- a 30-run, 5-current Bouc-Wen fit of an MR damper's press campaign (6 amplitude/frequency
  conditions from 2 mm at 5 Hz to 25 mm at 0.1 Hz, each at 0, 0.25, 0.5, 0.75 and 1 A; 1 kHz,
  3 steady cycles: about 250,000 samples), from conditioned records to the fit with its
  statistics: goal within 60 s;
- the casadi path (single shooting, forward sensitivities, compiled, Levenberg-Marquardt) against
  scipy.optimize.least_squares (trust region, 2-point finite-difference Jacobian) on the same
  model, data and start, its residual the same compiled simulation without sensitivities: goal
  the casadi path at least 3x faster.

Goals (``tests/fixtures/dynamic_benches.py``, families the tool does not fit exactly), each on
several seeds:

- a dyno damper behind a 4 ms force lag with Dahl friction, stiffness and a gas force: a dynamic
  model at R^2 >= 0.998 (the static curve leaves less) and its backbone within 3 % of the true
  curve at the table's velocities;
- a stiff passive valving behind a compressible column, 1 Hz, one file: NRMSE <= 3 % where the
  static curve leaves 12-15 %;
- the MR campaign (Spencer's model, its own parametrisation, saturating current laws, 2 %
  noise): pooled R^2 >= 0.99 and NRMSE <= 9 %; a held-out condition and a held-out current
  predicted free-run with pooled NRMSE <= 13 %.

Run: ``python benchmarks/bench_dynamic.py`` (``--quick``: the MR campaign at 250 Hz with 2 cycles,
one seed per goal; the goals' figures are then not the full size's).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fixtures"))
import dynamic_benches as db  # noqa: E402
import dyno  # noqa: E402

from isu_bench.identify.io.columns import ColumnMapping  # noqa: E402
from isu_bench.identify.io.conditioning import ConditioningSettings, Flip, condition_records  # noqa: E402
from isu_bench.identify.io.records import load_records  # noqa: E402
from isu_bench.identify.models.bouc_wen import BoucWenEstimator  # noqa: E402
from isu_bench.identify.models.dynamic import backbone_force  # noqa: E402
from isu_bench.identify.models.lag import LagEstimator  # noqa: E402
from isu_bench.identify.models.maxwell import MaxwellEstimator  # noqa: E402
from isu_bench.identify.models.spencer import SpencerEstimator  # noqa: E402

DYNO_MAPPING = ColumnMapping.parse([dyno.COLUMNS[i + 1] for i in range(0, len(dyno.COLUMNS), 2)])
SPENCER_SYMBOLS = ("F_y", "x_y", "n", "b", "c0", "c1", "k0", "k", "F_0")


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def read(paths, mapping, flips=()):
    records = load_records(paths, unit=None, mapping=mapping)
    return condition_records(records, ConditioningSettings(flips=tuple(flips)), smoothing_speed=0.005)[0]


def timed(fn):
    started = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - started


def speed(mr, quick: bool) -> bool:
    records = read(mr, db.column_mapping())
    samples = sum(r.samples for r in records)
    fit, seconds = timed(lambda: BoucWenEstimator().fit(records))
    rep = fit.solution.report
    print(f"bouc-wen, {len(records)} runs, 5 currents, {samples} samples: {seconds:.1f} s "
          f"({rep.iterations} iterations, {rep.evaluations} evaluations, converged {rep.converged}; substeps "
          f"{sorted(set(fit.setup.substeps))}; pooled R^2 {fit.scores['pooled']['r2']:.5f}, NRMSE "
          f"{fit.scores['pooled']['nrmse_pct']:.2f} %)")
    ok = seconds <= 60.0
    print(f"  goal: within 60 s{' (quick: fewer samples than the goal)' if quick else ''}: {verdict(ok)}")

    # the peer: one current's six runs, the same model and start, scipy with finite differences
    one = [r for r in records if abs(r.conditions["current_A"] - 0.5) < 1e-9]
    estimator = BoucWenEstimator()
    setup = estimator.setup(one)
    x0 = np.array([s.initial for s in setup.specs])
    lower = np.array([s.lower for s in setup.specs])
    upper = np.array([s.upper for s in setup.specs])
    problem = estimator.problem(setup)
    problem.residual_vectors(x0)  # compiled before the clock starts, as the casadi path's is
    solution, t_casadi = timed(lambda: estimator._solve(setup, x0))
    evaluations = [0]

    def residual(x):
        evaluations[0] += 1
        return np.concatenate(problem.residual_vectors(x))

    peer, t_scipy = timed(lambda: least_squares(residual, x0, jac="2-point", bounds=(lower, upper), method="trf",
                                                x_scale=np.abs(x0) + 1e-12, max_nfev=400))
    cost_c, cost_s = solution.report.cost, float(peer.cost)
    ratio = t_scipy / t_casadi
    print(f"same model and start, {len(one)} runs, {sum(r.samples for r in one)} samples, {len(x0)} parameters: "
          f"casadi (forward sensitivities, LM) {t_casadi:.2f} s, cost {cost_c:.6g}; scipy least_squares "
          f"(2-point) {t_scipy:.2f} s, {evaluations[0]} simulations, cost {cost_s:.6g}; ratio {ratio:.1f}x")
    ok_ratio = ratio >= 3.0 and cost_c <= 1.001 * cost_s
    print(f"  goal: casadi at least 3x faster, to a cost no higher: {verdict(ok_ratio)}")
    return ok and ok_ratio


def lag_goal(seeds, root: Path) -> bool:
    ok = True
    for seed in seeds:
        files = db.lag_dyno_campaign(root / f"lag{seed}", seed=10 * seed)
        records = read([f.path for f in files], DYNO_MAPPING, (Flip("stroke"), Flip("force", root / f"lag{seed}" / "b")))
        for Est in (LagEstimator, MaxwellEstimator):
            fit, seconds = timed(lambda: Est().fit(records))
            p = {s.symbol: x for s, x in zip(fit.setup.specs, fit.solution.x)}
            top = min(files[-1].peak_velocity.values())
            v = dyno.TABLE_V[(np.abs(dyno.TABLE_V) >= 0.04) & (np.abs(dyno.TABLE_V) <= top)]
            curve = backbone_force("piecewise", v, p) + p["F_c"] * np.tanh(v / 0.005)
            err = float(np.max(np.abs(curve / db.lag_truth_curve(v) - 1)) * 100)
            r2, static = fit.scores["pooled"]["r2"], fit.setup.static[0]["r2"]
            good = r2 >= 0.998 and err <= 3.0 and r2 > static
            ok &= good or Est is MaxwellEstimator  # the goal asks one dynamic model; both are shown
            print(f"lag dyno seed {seed}, {fit.setup.kind.name}: R^2 {r2:.5f} (static {static:.5f}), backbone within "
                  f"{err:.2f} % of the truth at {v.size} table speeds, {seconds:.1f} s: {verdict(good)}")
    print(f"  goal: R^2 >= 0.998 and the curve within 3 % on every seed: {verdict(ok)}")
    return ok


def stiff_goal(seeds, root: Path) -> bool:
    ok = True
    for seed in seeds:
        amplitude = (18.6, 15.0, 21.0)[seed % 3]
        file = db.compressibility_file(root / f"stiff{seed}", seed=seed, amplitude_mm=amplitude)
        records = read([file.path], DYNO_MAPPING, (Flip("stroke"),))
        fit, seconds = timed(lambda: MaxwellEstimator().fit(records))
        lag_fit = LagEstimator().fit(records)
        nrmse, static = fit.scores["pooled"]["nrmse_pct"], fit.setup.static[0]["nrmse_pct"]
        tau = lag_fit.solution.x[[s.symbol for s in lag_fit.setup.specs].index("tau")]
        good = nrmse <= 3.0
        ok &= good
        print(f"stiff valving 1 Hz seed {seed} ({amplitude:g} mm): maxwell NRMSE {nrmse:.2f} % (static {static:.1f} %, "
              f"lag {lag_fit.scores['pooled']['nrmse_pct']:.2f} % with tau {tau * 1e3:.0f} ms), {seconds:.1f} s: "
              f"{verdict(good)}")
    print(f"  goal: NRMSE <= 3 % on every seed: {verdict(ok)}")
    return ok


def mr_goal(mr, quick: bool) -> bool:
    mapping = db.column_mapping()
    held_condition = [p for p in mr if "_0.5Hz_15mm_" in p.name]
    held_current = [p for p in mr if p.name.endswith("_0.5A.csv")]
    laws = {s: "interpolate" for s in SPENCER_SYMBOLS}
    full, seconds = timed(lambda: SpencerEstimator(laws=laws).fit(read(mr, mapping)))
    pooled = full.scores["pooled"]
    ok_fit = pooled["r2"] >= 0.99 and pooled["nrmse_pct"] <= 9.0
    print(f"MR campaign, spencer, 30 runs: pooled R^2 {pooled['r2']:.5f}, NRMSE {pooled['nrmse_pct']:.2f} % "
          f"({seconds:.1f} s): {verdict(ok_fit)}")
    held_ok = []
    for held, what in ((held_condition, "held-out condition 0.5 Hz / 15 mm (5 runs) predicted from the other 25"),
                       (held_current, "held-out current 0.5 A (6 runs) predicted from 0, 0.25, 0.75, 1 A through "
                                      "monotone interpolation")):
        fit = SpencerEstimator(laws=laws).fit(read([p for p in mr if p not in held], mapping))
        score = fit.predict(read(held, mapping))["pooled"]["nrmse_pct"]
        held_ok.append(score <= 13.0)
        print(f"  {what}: NRMSE {score:.2f} %: {verdict(held_ok[-1])}")
    ok_condition, ok_current = held_ok
    bw = BoucWenEstimator().fit(read(mr, mapping))
    print(f"  for comparison, bouc-wen (piecewise backbone + Bouc-Wen state, no internal dashpot): pooled R^2 "
          f"{bw.scores['pooled']['r2']:.5f}, NRMSE {bw.scores['pooled']['nrmse_pct']:.2f} %")
    ok = ok_fit and ok_condition and ok_current
    print(f"  goal: R^2 >= 0.99, NRMSE <= 9 %, held-out condition and current <= 13 %{' (quick size)' if quick else ''}: "
          f"{verdict(ok)}")
    return ok


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller MR campaign, one seed per goal")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        rate, cycles = (250.0, 2) if args.quick else (1000.0, 3)
        mr, seconds = timed(lambda: db.mr_campaign(root / "mr", rate_hz=rate, steady_cycles=cycles))
        print(f"(MR campaign simulated by scipy in {seconds:.1f} s: {len(mr)} files at {rate:g} Hz)")
        seeds = (0,) if args.quick else (0, 1, 2)
        results = [speed(mr, args.quick), lag_goal(seeds, root), stiff_goal(seeds, root), mr_goal(mr, args.quick)]
    print(f"\ndynamic models: {sum(results)} of {len(results)} goal groups met")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
