"""The twin out of sample: both parameter sets with one Table 9 row (or column) left out.

For each law of ``isu rig calibrate`` (``calibrated``: yang2016, ``physical``:
yang2016-physical) this script

1. calibrates on all of Table 9 and checks that the committed unit file is that output;
2. calibrates again with each temperature row left out (30, 50, 80, 140 C) and, unless
   ``--quick``, each current column, simulates the left-out runs as the bench records them
   (sensor noise, the oil under the bench's control, 10 cycles) into CSV files, reads them
   with the card read-off (:mod:`isu_bench.rig.readoff`) and reports the left-out cells' worst
   deviation from Table 9, beside the fitted cells' (read the same way);
3. simulates the 110 C row each committed set predicts (Table 9 prints none);
4. for yang2016-physical, shows what the laminar-turbulent orifice law says of its fitted c_h
   and runs the identification on its damping and valve campaigns
   (``isu identify fit`` and ``isu identify tables``) and reports c_w(140 C) / c_w(30 C);
5. measures the floor of Table 9 itself: the best worst cell any model with one
   current-to-effect map shared by every row and an affine law per row can reach (an exact
   linear programme per row, minimised over the map).

Timing: wall time per calibration for each law, as a ratio to the physical law's.
Run: ``python benchmarks/bench_validation.py [--quick] [--markdown FILE]``; the figures
quoted in docs/twin-validation.md come from a full run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.rig import paper
from isu_bench.rig.calibrate import UNIT_OF_LAW, calibrate, differences
from isu_bench.rig.campaign import run_campaign
from isu_bench.rig.model import Isu
from isu_bench.rig.readoff import mid_stroke_force
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.unit import load_unit, unit_from_bytes

LAWS = ("calibrated", "physical")


def read_off_campaign(unit, temperatures, currents, directory: Path) -> pd.DataFrame:
    """Simulate a damping campaign as the bench records it, write its CSVs and read each card back."""
    plan = damping_plan(temperatures=list(temperatures), currents=list(currents))
    run_campaign(Isu(unit), plan, directory, noise=1.0, seed=0)
    rows = []
    for spec in plan:
        run = read_run(directory / f"{spec.stem}.csv")
        d = run.data
        reading = mid_stroke_force(d.time_s, d.stroke_mm, d.force_kN, frequency=run.meta["frequency_Hz"])
        printed = paper.table9_force(spec.temperature_C, spec.current_A)
        rows.append({"temperature_C": spec.temperature_C, "current_A": spec.current_A, "force_kN": reading.damping_force,
                     "paper_kN": printed, "deviation": reading.damping_force / printed - 1.0})
    return pd.DataFrame(rows)


def held_out(law: str, *, temperature=None, current=None, root: Path):
    """Calibrate without one row or column; the left-out and the fitted cells read off written CSVs."""
    started = time.perf_counter()
    result, text = calibrate(law=law, leave_out_temperature=temperature, leave_out_current=current)
    wall = time.perf_counter() - started
    unit = unit_from_bytes(text.encode(), root / f"{law}-{temperature}-{current}.toml")
    T, I, _ = paper.table9_grid()
    table = read_off_campaign(unit, T, I, root / f"{law}-{temperature}-{current}")
    out = table.pivot(index="temperature_C", columns="current_A", values="deviation").to_numpy()
    return {
        "left_out": f"{temperature:g} C" if temperature is not None else f"{current:g} A",
        "held_out_pct": 100 * float(np.max(np.abs(out[~result.used]))),
        "fitted_pct": 100 * float(np.max(np.abs(out[result.used]))),
        "closed_loop_pct": 100 * result.held_out,
        "wall_s": wall,
        "exponents": {n: result.laws[n][1] for n in ("c_w", "c_h")},
    }


def affine_floor(starts: int = 200, seed: int = 0) -> tuple[float, np.ndarray]:
    """Table 9's floor for F(T, i) = a_T + b_T g(i): minimax over g of the rows' exact minimax (LP)."""
    from scipy.optimize import linprog, minimize

    _, _, F = paper.table9_grid()

    def row(g, f):
        A = np.vstack([np.column_stack([1 / f, g / f, -np.ones_like(f)]), np.column_stack([-1 / f, -g / f, -np.ones_like(f)])])
        b = np.r_[np.ones_like(f), -np.ones_like(f)]
        return linprog([0, 0, 1], A_ub=A, b_ub=b, bounds=[(None, None)] * 2 + [(0, None)], method="highs").fun

    def worst(inner):
        g = np.r_[0.0, inner, 1.0]  # the map's gauge: 0 at 0 A, 1 at 1.2 A
        return max(row(g, f) for f in F)

    rng = np.random.default_rng(seed)
    best = (np.inf, None)
    for _ in range(starts):
        r = minimize(worst, np.sort(rng.uniform(-0.5, 1.5, F.shape[1] - 2)), method="Nelder-Mead",
                     options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 4000})
        if r.fun < best[0]:
            best = (float(r.fun), r.x)
    return best[0], np.r_[0.0, best[1], 1.0]


def identified_ratio(unit_path: Path, root: Path) -> dict:
    """c_w(140 C) / c_w(30 C) in ``isu identify tables`` of an identification on the unit's own campaigns."""
    from isu_bench.cli import main

    d, v, fit, tables = root / "damping", root / "valve", root / "fit.json", root / "tables"
    for program, out in (("damping", d), ("valve", v)):
        assert main(["rig", "simulate", "--program", program, "--unit", str(unit_path), "--out", str(out)]) == 0
    assert main(["identify", "fit", str(d), str(v), "--out", str(fit), "--unit", str(unit_path), "--quiet"]) == 0
    assert main(["identify", "tables", str(fit), "--out", str(tables)]) == 0
    t4 = pd.read_csv(tables / "table4.csv").set_index("temperature_C")
    unit = load_unit(unit_path)
    c = unit.damper.coefficients
    true = dict(zip(c.temperature, c.c_w))
    return {"identified": float(t4.loc[140, "c_w"] / t4.loc[30, "c_w"]), "true": float(true[140.0] / true[30.0]),
            "c_w": {T: (float(t4.loc[T, "c_w"]), float(true[float(T)])) for T in (30, 50, 80, 140)}}


def orifice_check(unit_path: Path, *, density=870.0, discharge=0.8, holes=2) -> list[str]:
    """What the laminar-turbulent orifice law says of the fitted c_h: hole size, flow number, exponent b.

    ``dp = a Q^2 + k nu Q`` (an inertial loss and Poiseuille's in series) gives an exponent of
    c_h on 1/nu of ``beta / sqrt(1 + beta^2)``, ``beta = 32 C_d (l/d) / lambda``, lambda the flow
    number ``d sqrt(2 dp / rho) / nu``; the hole diameter follows from c_h = C_d A sqrt(2 / rho)
    for ``holes`` holes. Density and C_d are representative (the unit file states neither).
    """
    from isu_bench.rig.physics import oil
    from isu_bench.rig.unit import damper_coefficients

    unit = load_unit(unit_path)
    isu = Isu(unit)
    tc = paper.test_conditions()["damping"]
    v_peak = 2 * np.pi * tc["frequency_Hz"] * tc["amplitude_mm"] * 1e-3
    out = []
    for T in (30.0, 140.0):
        _, _, c_h = damper_coefficients(unit, T)
        dp = float(isu.damper_pressure(0.0, v_peak, T, 0.0))
        d = np.sqrt(4 * float(c_h) / (discharge * np.sqrt(2 / density)) / holes / np.pi)
        nu = float(oil.kinematic_viscosity(T, nu40=unit.oil.nu40, nu100=unit.oil.nu100))
        lam = d * np.sqrt(2 * dp / density) / nu
        b = [32 * discharge * ld / lam / np.sqrt(1 + (32 * discharge * ld / lam) ** 2) for ld in (5, 10)]
        out.append(f"- {T:g} C, 0 A, peak: dp {dp / 1e6:.2f} MPa, hole {d * 1e3:.2f} mm, flow number {lam:.0f}, "
                   f"exponent b {b[0]:.3f} (l/d 5) to {b[1]:.3f} (l/d 10); at a quarter of that dp, twice these")
    return out


def predict_110(unit_path: Path, root: Path) -> np.ndarray:
    _, I, _ = paper.table9_grid()
    table = read_off_campaign(load_unit(unit_path), [110.0], I, root)
    return table.force_kN.to_numpy()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="temperature rows only, fewer floor starts")
    parser.add_argument("--markdown", type=Path, help="also write the tables as Markdown")
    args = parser.parse_args(argv)
    lines = []

    def say(text=""):
        print(text, flush=True)
        lines.append(text)

    T, I, F = paper.table9_grid()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        say("## In sample: the committed parameter sets")
        say("| set | law | worst cell, fitted [%] | committed file is the output | calibration wall [s] |")
        say("|---|---|---|---|---|")
        walls = {}
        for law in LAWS:
            started = time.perf_counter()
            result, text = calibrate(law=law)
            walls[law] = time.perf_counter() - started
            same = not differences(UNIT_OF_LAW[law].read_text(encoding="utf-8"), text)
            name = load_unit(UNIT_OF_LAW[law]).name
            say(f"| {name} | {law} | {result.in_sample * 100:.3f} | {'yes' if same else 'NO'} | {walls[law]:.1f} |")
        say(f"\ncalibration wall time, calibrated / physical: {walls['calibrated'] / walls['physical']:.1f}x")

        floor, g = affine_floor(starts=60 if args.quick else 200)
        say(f"\nTable 9's floor for one shared current map and an affine law per row: {floor * 100:.3f} % "
            f"(map g = {', '.join(f'{x:.3f}' for x in g)} at {', '.join(f'{i:g}' for i in I)} A)")

        say("\n## Out of sample: one row or column left out (read off written CSVs, bench noise)")
        say("| set | left out | worst left-out cell [%] | worst fitted cell [%] | noise-free read-off [%] "
            "| c_w, c_h exponents | wall [s] |")
        say("|---|---|---|---|---|---|---|")
        cases = [("temperature", t) for t in T] + ([] if args.quick else [("current", i) for i in I])
        for law in LAWS:
            for kind, value in cases:
                r = held_out(law, temperature=value if kind == "temperature" else None,
                             current=value if kind == "current" else None, root=root)
                e = r["exponents"]
                say(f"| {law} | {r['left_out']} | {r['held_out_pct']:.2f} | {r['fitted_pct']:.2f} | "
                    f"{r['closed_loop_pct']:.2f} | {e['c_w']:.3f}, {e['c_h']:.3f} | {r['wall_s']:.1f} |")

        say("\n## The 110 C row each set predicts (Table 9 prints none) [kN]")
        say("| set | " + " | ".join(f"{i:g} A" for i in I) + " |")
        say("|---|" + "---|" * len(I))
        for law in LAWS:
            forces = predict_110(UNIT_OF_LAW[law], root / f"110-{law}")
            say(f"| {load_unit(UNIT_OF_LAW[law]).name} | " + " | ".join(f"{x:.2f}" for x in forces) + " |")
        # a reference, not a measurement: Table 9 interpolated in log-viscosity between its 80 and 140 C rows
        u = load_unit(UNIT_OF_LAW["calibrated"])
        from isu_bench.rig.physics import oil

        L = oil.log_fluidity(np.array([80.0, 110.0, 140.0]), nu40=u.oil.nu40, nu100=u.oil.nu100, reference_temperature=80.0)
        w = (L[1] - L[0]) / (L[2] - L[0])
        ref = np.exp((1 - w) * np.log(F[list(T).index(80.0)]) + w * np.log(F[list(T).index(140.0)]))
        say("| Table 9, 80-140 C interpolated in log-viscosity | " + " | ".join(f"{x:.2f}" for x in ref) + " |")

        say("\n## The orifice law behind yang2016-physical's c_h exponent (two holes, C_d 0.8, 870 kg/m^3)")
        for line in orifice_check(UNIT_OF_LAW["physical"]):
            say(line)

        say("\n## The identification on yang2016-physical's own campaigns (isu identify fit, isu identify tables)")
        r = identified_ratio(UNIT_OF_LAW["physical"], root / "identify")
        say(f"c_w(140 C) / c_w(30 C): identified {r['identified']:.2f}, in the unit {r['true']:.2f} (floor 4.3)")
        for temp, (found, true) in r["c_w"].items():
            say(f"- c_w({temp} C): identified {found:.4g}, unit {true:.4g} m^3/(s Pa) ({(found / true - 1) * 100:+.1f} %)")
    if args.markdown:
        args.markdown.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
