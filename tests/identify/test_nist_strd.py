"""The least-squares core against NIST's certified nonlinear regression results (StRD).

Source: NIST Statistical Reference Datasets, Nonlinear Regression
(https://www.itl.nist.gov/div898/strd/nls/nls_main.shtml): each problem's data, its two
certified start vectors, the certified parameters, their standard deviations and the residual
sum of squares, typed in below as NIST prints them (11 significant digits). The problems are
those of average and higher difficulty that lmfit and MINPACK are tested on; Misra1a (lower
difficulty) is kept as the easy end.

The whole path is tested, as an estimator uses it: the model is a
:class:`~isu_bench.identify.core.problem.Structure` (a residual written once, for numpy and
casadi), the data a :class:`~isu_bench.identify.core.problem.Segment`, and
:func:`~isu_bench.identify.core.least_squares.least_squares` builds the chunked casadi normal
equations, runs the bounded Levenberg-Marquardt and computes the covariance.

Agreement is counted as NIST does, in the log relative error LRE = -log10(|x - c| / |c|). The
solver works on the normal equations J'J, which square the Jacobian's condition number, so on
the ill-conditioned problems (Thurber, MGH09) it cannot reach all 11 digits. The bar, from both
starts: 6 significant digits of every parameter, 5 of every standard deviation and 10 of the
residual sum of squares (it reaches 6.1-10.5, 6.1-10.2 and 10.4-11.6). BoxBOD from start 1 and
MGH09 from start 1 are the hard ones: MINPACK's Levenberg-Marquardt ends BoxBOD start 1 on the
plateau b2 -> infinity (RSS 9771.5); the solver's trust region on each parameter's relative
change keeps the first steps from running off there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from isu_bench.identify.core.least_squares import ParameterSpec, Segment, least_squares
from isu_bench.identify.core.problem import Structure

PARAMETER_DIGITS = 6.0
RSS_DIGITS = 10.0
STDERR_DIGITS = 5.0  # NIST's standard deviations: s^2 (J'J)^-1 at the solution, a derived quantity


@dataclass(frozen=True)
class Problem:
    name: str
    difficulty: str
    model: object  # (b, x) -> y, numpy- and casadi-compatible
    x: tuple
    y: tuple
    starts: tuple  # (start 1, start 2)
    certified: tuple
    certified_sd: tuple
    rss: float


MISRA1A = Problem(
    "Misra1a", "lower", lambda b, x: b[0] * (1 - np.exp(-b[1] * x)),
    x=(77.6, 114.9, 141.1, 190.8, 239.9, 289.0, 332.8, 378.4, 434.8, 477.3, 536.8, 593.1, 689.1, 760.0),
    y=(10.07, 14.73, 17.94, 23.93, 29.61, 35.18, 40.02, 44.82, 50.76, 55.05, 61.01, 66.40, 75.47, 81.78),
    starts=((500.0, 1e-4), (250.0, 5e-4)),
    certified=(2.3894212918e02, 5.5015643181e-04),
    certified_sd=(2.7070075241e00, 7.2668688436e-06),
    rss=1.2455138894e-01,
)

THURBER = Problem(
    "Thurber", "higher",
    lambda b, x: (b[0] + b[1] * x + b[2] * x**2 + b[3] * x**3) / (1 + b[4] * x + b[5] * x**2 + b[6] * x**3),
    x=(-3.067, -2.981, -2.921, -2.912, -2.840, -2.797, -2.702, -2.699, -2.633, -2.481, -2.363, -2.322, -1.501,
       -1.460, -1.274, -1.212, -1.100, -1.046, -0.915, -0.714, -0.566, -0.545, -0.400, -0.309, -0.109, -0.103,
       0.010, 0.119, 0.377, 0.790, 0.963, 1.006, 1.115, 1.572, 1.841, 2.047, 2.200),
    y=(80.574, 84.248, 87.264, 87.195, 89.076, 89.608, 89.868, 90.101, 92.405, 95.854, 100.696, 101.060, 401.672,
       390.724, 567.534, 635.316, 733.054, 759.087, 894.206, 990.785, 1090.109, 1080.914, 1122.643, 1178.351,
       1260.531, 1273.514, 1288.339, 1327.543, 1353.863, 1414.509, 1425.208, 1421.384, 1442.962, 1464.350,
       1468.705, 1447.894, 1457.628),
    starts=((1000.0, 1000.0, 400.0, 40.0, 0.7, 0.3, 0.03), (1300.0, 1500.0, 500.0, 75.0, 1.0, 0.4, 0.05)),
    certified=(1.2881396800e03, 1.4910792535e03, 5.8323836877e02, 7.5416644291e01, 9.6629502864e-01,
               3.9797285797e-01, 4.9727297349e-02),
    certified_sd=(4.6647963344e00, 3.9571156086e01, 2.8698696102e01, 5.5675370270e00, 3.1333340687e-02,
                  1.4984928198e-02, 6.5842344623e-03),
    rss=5.6427082397e03,
)

MGH09 = Problem(
    "MGH09", "higher", lambda b, x: b[0] * (x**2 + x * b[1]) / (x**2 + x * b[2] + b[3]),
    x=(4.0, 2.0, 1.0, 0.5, 0.25, 0.167, 0.125, 0.1, 0.0833, 0.0714, 0.0625),
    y=(0.1957, 0.1947, 0.1735, 0.1600, 0.0844, 0.0627, 0.0456, 0.0342, 0.0323, 0.0235, 0.0246),
    starts=((25.0, 39.0, 41.5, 39.0), (0.25, 0.39, 0.415, 0.39)),
    certified=(1.9280693458e-01, 1.9128232873e-01, 1.2305650693e-01, 1.3606233068e-01),
    certified_sd=(1.1435312227e-02, 1.9633220911e-01, 8.0842031232e-02, 9.0025542308e-02),
    rss=3.0750560385e-04,
)

ECKERLE4 = Problem(
    "Eckerle4", "higher", lambda b, x: (b[0] / b[1]) * np.exp(-0.5 * ((x - b[2]) / b[1]) ** 2),
    x=(400.0, 405.0, 410.0, 415.0, 420.0, 425.0, 430.0, 435.0, 436.5, 438.0, 439.5, 441.0, 442.5, 444.0, 445.5,
       447.0, 448.5, 450.0, 451.5, 453.0, 454.5, 456.0, 457.5, 459.0, 460.5, 462.0, 463.5, 465.0, 470.0, 475.0,
       480.0, 485.0, 490.0, 495.0, 500.0),
    y=(0.0001575, 0.0001699, 0.0002350, 0.0003102, 0.0004917, 0.0008710, 0.0017418, 0.0046400, 0.0065895,
       0.0097302, 0.0149002, 0.0237310, 0.0401683, 0.0712559, 0.1264458, 0.2073413, 0.2902366, 0.3445623,
       0.3698049, 0.3668534, 0.3106727, 0.2078154, 0.1164354, 0.0616764, 0.0337200, 0.0194023, 0.0117831,
       0.0074357, 0.0022732, 0.0008800, 0.0004579, 0.0002345, 0.0001586, 0.0001143, 0.0000710),
    starts=((1.0, 10.0, 500.0), (1.5, 5.0, 450.0)),
    certified=(1.5543827178e00, 4.0888321754e00, 4.5154121844e02),
    certified_sd=(1.5408051163e-02, 4.6803020753e-02, 4.6800518816e-02),
    rss=1.4635887487e-03,
)

BOXBOD = Problem(
    "BoxBOD", "higher", lambda b, x: b[0] * (1 - np.exp(-b[1] * x)),
    x=(1.0, 2.0, 3.0, 5.0, 7.0, 10.0),
    y=(109.0, 149.0, 149.0, 191.0, 213.0, 224.0),
    starts=((1.0, 1.0), (100.0, 0.75)),
    certified=(2.1380940889e02, 5.4723748542e-01),
    certified_sd=(1.2354515176e01, 1.0455993237e-01),
    rss=1.1680088766e03,
)

PROBLEMS = (MISRA1A, THURBER, MGH09, ECKERLE4, BOXBOD)


def lre(value: float, certified: float) -> float:
    """NIST's log relative error: the number of significant digits that agree (15 where they all do)."""
    if value == certified:
        return 15.0
    return float(-np.log10(abs(value - certified) / abs(certified)))


def fit(problem: Problem, start):
    names = tuple(f"b{i + 1}" for i in range(len(start)))
    structure = Structure(
        name=f"nist_{problem.name}", parameters=names, data=("x", "y"), constants=(),
        residual=lambda p, d, c: problem.model([p[n] for n in names], d["x"]) - d["y"],
    )
    specs = [ParameterSpec(name=n, symbol=n, unit="1", initial=float(s), scale=abs(float(s))) for n, s in zip(names, start)]
    segment = Segment(index=tuple(range(len(names))), data={"x": np.array(problem.x), "y": np.array(problem.y)})
    return least_squares(structure, [segment], specs, max_iterations=2000)


@pytest.mark.parametrize("start", [0, 1], ids=["start1", "start2"])
@pytest.mark.parametrize("problem", PROBLEMS, ids=[p.name for p in PROBLEMS])
def test_the_solver_reaches_nists_certified_values(problem, start):
    solution = fit(problem, problem.starts[start])
    assert solution.report.converged, solution.report.message
    rss = 2.0 * solution.report.cost
    assert lre(rss, problem.rss) >= RSS_DIGITS, (rss, problem.rss)
    digits = [lre(v, c) for v, c in zip(solution.x, problem.certified)]
    assert min(digits) >= PARAMETER_DIGITS, dict(zip(solution.names, digits))
    # the standard errors are NIST's standard deviations: s^2 (J'J)^-1 with s^2 = RSS / (n - p)
    stderr = [solution.estimate(n).stderr for n in solution.names]
    assert min(lre(s, c) for s, c in zip(stderr, problem.certified_sd)) >= STDERR_DIGITS, (stderr, problem.certified_sd)


def test_the_agreement_count_is_nists():
    """LRE as NIST defines it, on numbers worked out by hand."""
    assert lre(1.2345e3, 1.2346e3) == pytest.approx(-np.log10(0.1 / 1234.6))  # 4.09 digits
    assert lre(2.0, 2.0) == 15.0
    assert lre(0.99, 1.0) == pytest.approx(2.0)
