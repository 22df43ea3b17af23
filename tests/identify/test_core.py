"""The casadi core, the solver and the statistics against independent computations."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from isu_bench.identify.core.least_squares import least_squares
from isu_bench.identify.core.parameters import AT_BOUND, ParameterSpec, at_bounds
from isu_bench.identify.core.problem import Problem
from isu_bench.identify.core.solver import levenberg_marquardt
from isu_bench.identify.core.stats import fit_statistics, long_run_scores, uncertainty
from isu_bench.identify.adequacy import solver_warnings
from isu_bench.identify.io.conditioning import cycle_table, steady_stretches
from isu_bench.identify.io.records import load_records
from isu_bench.identify.io.signals import friction_basis, noise_level
from isu_bench.identify.models.valve import ValveCharacteristic
from isu_bench.identify.models.vane import DamperEstimator
from isu_bench.rig.programs.damping import damping_plan

from .conftest import benchmark_module, simulated_records

NumpyDamperProblem = benchmark_module("baseline").NumpyDamperProblem


@pytest.fixture(scope="module")
def small_setup(unit):
    plan = damping_plan(temperatures=[80.0], currents=[0.0, 1.2], cycles=2)
    records = simulated_records(unit, plan, seed=1)
    return DamperEstimator(unit).setup(records, ValveCharacteristic.from_unit(unit))


def test_chunked_casadi_normal_equations_equal_the_analytic_jacobians(small_setup):
    """Odd chunk sizes (padding, blocks) against the hand-derived Jacobian of benchmarks/baseline.py."""
    numpy_problem = NumpyDamperProblem(small_setup)
    x = numpy_problem.x0 * np.linspace(0.97, 1.03, len(numpy_problem.x0))
    r, J = numpy_problem.residuals(x), numpy_problem.jacobian(x)
    free = numpy_problem.free
    for chunk in (37, 2048):
        problem = Problem(small_setup.structure, small_setup.segments, len(small_setup.specs), chunk=chunk)
        cost, g, H = problem.normal_equations(x)
        assert cost == pytest.approx(0.5 * r @ r, rel=1e-12)
        np.testing.assert_allclose(g[free], J.T @ r, rtol=1e-9, atol=1e-12 * np.abs(J.T @ r).max())
        np.testing.assert_allclose(H[np.ix_(free, free)], J.T @ J, rtol=1e-9, atol=1e-12 * np.abs(J.T @ J).max())
        got = np.concatenate([res for res, _ in problem.residuals_and_jacobians(x)])
        np.testing.assert_allclose(got, r, rtol=1e-12, atol=1e-9)


def test_bounded_levenberg_marquardt_matches_scipy_on_a_linear_problem():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(400, 4)) * np.array([1.0, 1e3, 1e-3, 10.0])
    y = A @ np.array([1.0, -2e-3, 5e2, 0.3]) + rng.normal(scale=0.1, size=400)
    lower, upper = np.array([-np.inf, 0.0, -np.inf, -np.inf]), np.array([np.inf, np.inf, 400.0, np.inf])

    def evaluate(x):
        r = A @ x - y
        return 0.5 * r @ r, A.T @ r, A.T @ A

    x, _, report = levenberg_marquardt(evaluate, np.array([0.0, 1.0, 1.0, 0.0]), lower=lower, upper=upper,
                                       vary=np.ones(4, bool), scale=np.array([1.0, 1e-3, 1e2, 1.0]))
    reference = lsq_linear(A, y, bounds=(lower, upper), tol=1e-14).x
    assert report.converged
    np.testing.assert_allclose(x, reference, rtol=1e-8, atol=1e-12)
    assert x[1] == 0.0 and x[2] == 400.0  # both bounds active


def _quadratic(x):
    """1/2 |x - 1|^2 per parameter: the minimum at x = 1."""
    r = x - 1.0
    return 0.5 * r @ r, r.copy(), np.eye(len(x))


def _solve(evaluate, x0=(0.0, 0.0)):
    x0 = np.asarray(x0, float)
    n = len(x0)
    return levenberg_marquardt(evaluate, x0, lower=np.full(n, -np.inf), upper=np.full(n, np.inf), vary=np.ones(n, bool),
                               scale=np.ones(n), max_iterations=50)


def test_a_cost_that_is_nan_for_any_move_is_a_failure_not_a_minimum():
    start = np.zeros(2)

    def evaluate(x):
        return _quadratic(x) if np.array_equal(x, start) else (np.nan, np.full(2, np.nan), np.full((2, 2), np.nan))

    x, _, report = _solve(evaluate)
    assert not report.converged and report.message.startswith("stalled: no step lowers the cost")
    np.testing.assert_array_equal(x, start)
    warnings = solver_warnings("damper", SimpleNamespace(report=report, estimates=()))
    assert warnings == [f"damper fit: the solver did not converge ({report.message})"]


def test_a_non_finite_normal_matrix_rejects_the_step():
    """Beyond x = 0.5 the cost is finite but J'J is not: the solver stops short of it and says it stalled."""
    def evaluate(x):
        cost, g, H = _quadratic(x)
        return (cost, g, np.full((2, 2), np.inf)) if x[0] > 0.5 else (cost, g, H)

    x, (cost, g, H), report = _solve(evaluate)
    assert np.all(np.isfinite(H)) and x[0] <= 0.5
    assert not report.converged and "the gradient is not zero" in report.message


def test_a_stalled_solver_is_not_converged():
    """A cost that does not fall along its own gradient: the old "the cost stopped falling (ftol)"."""
    x, _, report = _solve(lambda x: (1.0, np.ones(2), np.eye(2)))
    assert not report.converged and report.message.startswith("stalled:")
    assert report.gradient_cosine == pytest.approx(np.sqrt(0.5))


def test_non_finite_start_values_are_a_failure():
    _, _, report = _solve(lambda x: (np.inf, np.zeros(2), np.eye(2)))
    assert not report.converged and "not finite at the start values" in report.message
    assert report.to_dict()["cost"] is None  # fit.json stays valid JSON


def test_a_minimum_is_converged_with_and_without_residual_left():
    """Noisy data end at a small gradient cosine; noise-free data at the rounding floor, where only the step is small."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(200, 2))
    for y in (A @ np.array([1.0, 2.0]) + rng.normal(size=200), A @ np.array([1.0, 2.0])):
        x, _, report = _solve(lambda x: (0.5 * (A @ x - y) @ (A @ x - y), A.T @ (A @ x - y), A.T @ A))
        assert report.converged, report.message
        assert report.gradient_cosine <= 1e-6 or report.newton_step <= 1e-10


def test_the_paper_campaigns_fits_converge(ideal_fit, bench_fit):
    """The thresholds against the real fits: noise-free (rounding floor) and with the bench's noise."""
    for fit in (ideal_fit, bench_fit):
        assert fit["method"]["damper"]["solver"]["converged"], fit["method"]["damper"]["solver"]
        assert not [w for w in fit["warnings"] if "did not converge" in w]


def test_a_parameter_sits_on_its_bound_within_1e_9_of_its_scale():
    """What parameters.at_bounds says and does: 1e-9 of the scale (not a millionth)."""
    spec = ParameterSpec("c_w[30C]", "c_w", "m^3/(s Pa)", 1e-11, 0.0, np.inf, True, 1e-11)
    x = np.array([[0.5e-9 * 1e-11], [1e-7 * 1e-11]])
    assert at_bounds([spec], x[0])[0] and not at_bounds([spec], x[1])[0]
    assert AT_BOUND == 1e-9


def test_covariance_is_the_ols_formula_and_passes_on_a_fixed_parameters_variance():
    rng = np.random.default_rng(5)
    X = np.column_stack([np.ones(200), rng.normal(size=200), rng.normal(size=200)])
    y = X @ np.array([1.0, 2.0, -1.0]) + rng.normal(scale=0.5, size=200)
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    r = y - X @ beta
    H = X.T @ X
    u = uncertainty(H, 0.5 * r @ r, 200, np.ones(3, bool))
    s2 = r @ r / 197
    np.testing.assert_allclose(u.covariance, s2 * np.linalg.inv(H), rtol=1e-10)
    # fix the last coefficient with a variance V: var(b1) gains (X1'X1)^-1 X1'x2 V x2'X1 (X1'X1)^-1
    V = 0.04
    fixed = np.full((3, 3), np.nan)
    fixed[2, 2] = V
    u2 = uncertainty(H, 0.5 * r @ r, 200, np.array([True, True, False]), fixed_covariance=fixed)
    X1, x2 = X[:, :2], X[:, 2]
    S = np.linalg.solve(X1.T @ X1, X1.T @ x2)
    s2_2 = r @ r / 198
    np.testing.assert_allclose(u2.covariance[:2, :2], s2_2 * np.linalg.inv(X1.T @ X1) + V * np.outer(S, S), rtol=1e-10)


def test_a_rank_deficient_jacobian_is_named():
    X = np.column_stack([np.ones(50), np.arange(50.0), 2 * np.arange(50.0)])
    u = uncertainty(X.T @ X, 1.0, 50, np.ones(3, bool))
    assert u.singular_ratio < 1e-7 and set(u.unidentifiable) == {1, 2}
    assert np.isnan(u.stderr[1]) and np.isfinite(u.stderr[0])


@pytest.mark.parametrize("n, L", [(300, 6), (40, 39), (25, 60), (6, 3), (200, 0)])
def test_newey_west_meat_is_the_bartlett_sum_over_lags_exactly(n, L):
    rng = np.random.default_rng(7)
    r = np.convolve(rng.normal(size=n), np.ones(5) / 5, mode="same")
    J = rng.normal(size=(n, 2))
    S = J * r[:, None]
    explicit = S.T @ S
    for lag in range(1, min(L, n - 1) + 1):  # the textbook sum, lag by lag
        G = S[lag:].T @ S[:-lag]
        explicit = explicit + (1 - lag / (min(L, n - 1) + 1)) * (G + G.T)
    got = long_run_scores([(r, J, (0, 1))], 2, L)
    np.testing.assert_allclose(got, explicit, rtol=1e-12, atol=1e-12 * np.abs(explicit).max())


def test_r2_of_a_linear_fit_is_the_squared_correlation():
    rng = np.random.default_rng(9)
    x = rng.normal(size=500)
    y = 3 * x + rng.normal(size=500)
    slope, intercept = np.polyfit(x, y, 1)
    s = fit_statistics(y, y - (slope * x + intercept), 2)
    assert s["r2"] == pytest.approx(np.corrcoef(y, slope * x + intercept)[0, 1] ** 2, rel=1e-10)
    assert s["fit_pct"] == pytest.approx(100 * (1 - np.sqrt(1 - s["r2"])), rel=1e-10)


def test_frequency_and_noise_estimates():
    rng = np.random.default_rng(11)
    t = np.arange(0, 8, 1e-3)
    x = 0.08 * np.sin(2 * np.pi * 0.955 * t) + rng.normal(scale=2e-5, size=t.size)
    table = cycle_table(t, x)
    # one steady stretch: the 6 whole cycles between upward crossings (the run starts on one, unseen, and holds 7.6)
    ((k0, k1),) = steady_stretches(table)
    assert k1 - k0 == 6
    assert 1.0 / np.mean(table["period"][k0:k1]) == pytest.approx(0.955, rel=1e-4)
    assert noise_level(x) == pytest.approx(2e-5, rel=0.05)


def test_friction_through_a_noisy_speed_is_the_mean_of_tanh():
    rng = np.random.default_rng(13)
    v = np.array([-0.01, -0.003, 0.0, 0.002, 0.006, 0.02])
    e = rng.normal(scale=0.001, size=(200_000, 1))
    monte_carlo = np.tanh((v[None, :] - e) / 0.005).mean(axis=0)
    np.testing.assert_allclose(friction_basis(v, smoothing_speed=0.005, velocity_noise=0.001), monte_carlo, atol=2e-3)
    np.testing.assert_array_equal(friction_basis(v, smoothing_speed=0.005, velocity_noise=0.0), np.tanh(v / 0.005))


def test_damping_runs_alone_cannot_pin_the_scale(small_setup):
    """docs/identification.md: with c_v free as well, (A_e - K_w), c_w and c_h + c_v share one scale."""
    specs = tuple(replace(s, vary=True) if s.symbol == "c_v" else s for s in small_setup.specs)
    free = least_squares(small_setup.structure, small_setup.segments, specs, max_iterations=5)
    assert free.identifiability_dict()["rank_deficient"]
    assert {"c_w[80C]", "c_h[80C]"} <= set(free.identifiability_dict()["unidentifiable"])
    pinned = least_squares(small_setup.structure, small_setup.segments, small_setup.specs)
    assert not pinned.identifiability_dict()["rank_deficient"]
    assert pinned.uncertainty.singular_ratio > 1e-4


@pytest.mark.slow
def test_casadi_and_scipy_on_the_hand_derived_jacobian_reach_one_optimum_on_the_paper_campaign(bench_runs, unit):
    """The paper's damping campaign with the bench's noise: the casadi fit's cost is scipy's (trf, analytic Jacobian)."""
    records = load_records([bench_runs[0]], unit=unit)
    assert len(records) == 24
    fit = DamperEstimator(unit).fit(records, ValveCharacteristic.from_unit(unit))
    x, cost, result = NumpyDamperProblem(fit.setup).solve(method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    assert result.success
    assert cost == pytest.approx(fit.solution.report.cost, rel=1e-6)
    free = NumpyDamperProblem(fit.setup).free
    np.testing.assert_allclose(x[free], fit.solution.x[free], rtol=1e-4)
