"""The casadi core of the dynamic models against plain numpy loops written here, and the laws of the current.

The numpy references below integrate each model's discretised dynamics sample by sample
(the lag's exact step, the Maxwell element's trapezoidal rule solved by a bracketing root
finder, Rosenbrock ROS2 with hand-derived Jacobians), from the settled first cycle, with none
of the casadi machinery (mapaccum, chunks, lanes, padding, forward sensitivities): the model
forces must agree to 1e-9, and the casadi Jacobian with central differences of the reference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from isu_bench.identify.core.dynamic import DynamicProblem, Run, build_problem
from isu_bench.identify.core.laws import Law
from isu_bench.identify.core.solver import levenberg_marquardt
from isu_bench.identify.models import bouc_wen, lag, maxwell, spencer
from isu_bench.identify.models.dynamic import structure_of

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
EPS = 1e-3  # the models' smoothing of |w| (stated in their docs)


# --- the references ----------------------------------------------------------------------------
def softplus(z):
    return max(z, 0.0) + math.log1p(math.exp(-abs(z)))


def piecewise(v, p):
    """The piecewise backbone per direction, typed from its docstring: C_LS u - (C_LS - C_HS) d (sp((u-vk)/d) - sp(-vk/d))."""
    def one(u, C_LS, C_HS, vk):
        d = 0.1 * vk
        return C_LS * u - (C_LS - C_HS) * d * (softplus((u - vk) / d) - softplus(-vk / d))
    if v >= 0:
        return one(v, p["C_LS_c"], p["C_HS_c"], p["v_knee_c"])
    return -one(-v, p["C_LS_r"], p["C_HS_r"], p["v_knee_r"])


def sequence(n, settle):
    return list(range(settle)) * 2 + list(range(n))


def reference(model, p, data, h, settle, M):
    """The model force at each of the run's samples (numpy, sample by sample)."""
    v, x, phi = data["speed"], data["stroke"], data["friction"]
    order = sequence(len(v), settle)
    prev = order[0]
    out = []
    if model == "lag":
        F = 0.0
        for i in order:
            a = math.exp(-h / p["tau"])
            q = (1 - a) * p["tau"] / h
            F = a * F + (q - a) * piecewise(v[prev], p) + (1 - q) * piecewise(v[i], p)
            out.append(p["F_0"] + p["k"] * x[i] + p["F_c"] * phi[i] + F)
            prev = i
    elif model == "maxwell":
        vd = 0.0
        for i in order:
            for m in range(M):
                va = v[prev] + (v[i] - v[prev]) * m / M
                vb = v[prev] + (v[i] - v[prev]) * (m + 1) / M
                c = 0.5 * p["k_s"] * h / M
                rhs = piecewise(vd, p) + p["k_s"] * h / M * 0.5 * (va + vb) - c * vd
                vd = brentq(lambda z: piecewise(z, p) + c * z - rhs, -50.0, 50.0, xtol=1e-15, rtol=1e-15)
            out.append(p["F_0"] + p["k"] * x[i] + p["F_c"] * phi[i] + piecewise(vd, p))
            prev = i
    else:
        s = np.zeros(2 if model == "spencer" else 1)
        rates = spencer_rates if model == "spencer" else bw_rates
        for i in order:
            s = ros2_reference(rates, s, v[prev], v[i], h, M, p)
            if model == "spencer":
                u = (p["c1"] * v[i] - p["F_y"] * s[0] - p["k0"] * s[1]) / (p["c0"] + p["c1"])
                out.append(p["c1"] * (v[i] - u) + p["k"] * x[i] + p["F_0"])
            else:
                out.append(p["F_0"] + p["k"] * x[i] + p["F_y"] * s[0] + piecewise(v[i], p))
            prev = i
    return np.array(out[2 * settle:])


def bw_parts(w, u, p):
    """The normalised Bouc-Wen rate, its derivatives in w and in the relative speed u (hand-derived)."""
    a = w * w + EPS * EPS
    n, b, xy = p["n"], p["b"], p["x_y"]
    f = (u - (1 - b) * abs(u) * w * a ** ((n - 1) / 2) - b * u * a ** (n / 2)) / xy
    f_w = (-(1 - b) * abs(u) * (a ** ((n - 1) / 2) + (n - 1) * w * w * a ** ((n - 3) / 2))
           - b * u * n * w * a ** ((n - 2) / 2)) / xy
    f_u = (1 - (1 - b) * np.sign(u) * w * a ** ((n - 1) / 2) - b * a ** (n / 2)) / xy
    return f, f_w, f_u


def bw_rates(s, v, p):
    f, f_w, f_u = bw_parts(s[0], v, p)
    return np.array([f]), np.array([[f_w]]), np.array([f_u])


def spencer_rates(s, v, p):
    w, d = s
    c = p["c0"] + p["c1"]
    u = (p["c1"] * v - p["F_y"] * w - p["k0"] * d) / c
    f, f_w, f_u = bw_parts(w, u, p)
    du = np.array([-p["F_y"] / c, -p["k0"] / c])
    J = np.array([[f_w + f_u * du[0], f_u * du[1]], du])
    return np.array([f, u]), J, np.array([f_u * p["c1"] / c, p["c1"] / c])


def ros2_reference(rates, s, v0, v1, h, M, p):
    hs, slope = h / M, (v1 - v0) / h
    for m in range(M):
        v = v0 + (v1 - v0) * m / M
        f, J, fv = rates(s, v, p)
        W = np.eye(len(s)) - GAMMA * hs * J
        k1 = np.linalg.solve(W, f + GAMMA * hs * fv * slope)
        f2, _, _ = rates(s + hs * k1, v + hs * slope, p)
        k2 = np.linalg.solve(W, f2 - 2 * k1 - GAMMA * hs * fv * slope)
        s = s + 1.5 * hs * k1 + 0.5 * hs * k2
    return s


# --- the runs ------------------------------------------------------------------------------------
RATE = 400.0


def run_data(frequency, amplitude, cycles):
    n = int(round(cycles * RATE / frequency))
    t = np.arange(n) / RATE
    w = 2 * math.pi * frequency
    v = amplitude * w * np.cos(w * t)
    return {"speed": v, "stroke": amplitude * np.sin(w * t), "friction": np.tanh(v / 0.005),
            "force": 100.0 * np.sin(w * t + 0.3)}, int(round(RATE / frequency))


BACKBONE = {"C_LS_c": 9000.0, "C_HS_c": 1500.0, "v_knee_c": 0.06, "C_LS_r": 12000.0, "C_HS_r": 2500.0, "v_knee_r": 0.05}
CASES = {
    "lag": (lag.KIND, "piecewise", {**BACKBONE, "tau": 0.006, "F_0": 30.0, "k": 2000.0, "F_c": 25.0}),
    "maxwell": (maxwell.KIND, "piecewise", {**BACKBONE, "k_s": 1.5e6, "F_0": 30.0, "k": 2000.0, "F_c": 25.0}),
    "bouc-wen": (bouc_wen.KIND, "piecewise", {**BACKBONE, "F_y": 300.0, "x_y": 0.6e-3, "n": 1.7, "b": 0.3,
                                              "F_0": 30.0, "k": 2000.0}),
    "spencer": (spencer.KIND, "linear", {"F_y": 250.0, "x_y": 0.4e-3, "n": 2.0, "b": 0.45, "c0": 2500.0,
                                         "c1": 3.0e4, "k0": 4000.0, "F_0": 20.0, "k": 600.0}),
}


def bind(kind, backbone, p, *, substeps, law_symbol, jit=False):
    """Two runs of different lengths at 0.2 and 0.8 A; ``law_symbol`` follows a linear law of the current."""
    symbols = kind.symbols(backbone)
    theta, runs, raw = [], [], []
    index = {}
    for s in symbols:
        index[s] = (len(theta),) if s != law_symbol else (len(theta), len(theta) + 1)
        theta += [p[s]] if s != law_symbol else [0.8 * p[s], 1.3 * p[s]]
    law = Law.over("linear", [0.2, 0.8])
    shared = Law.over("shared", [0.2, 0.8])
    for (f, a, cycles), current in (((1.5, 0.012, 2.4), 0.2), ((3.0, 0.006, 3.7), 0.8)):
        data, settle = run_data(f, a, cycles)
        params = tuple((index[s], law if s == law_symbol else shared, current) for s in symbols)
        runs.append(Run(data=data, step=1.0 / RATE, settle=settle, parameters=params))
        raw.append((data, settle, {s: (p[s] * (0.8 if current == 0.2 else 1.3) if s == law_symbol else p[s])
                                   for s in symbols}))
    problem = DynamicProblem(structure_of(kind, backbone, substeps), runs, len(theta), chunk=256, lanes=3, jit=jit, settle_cycles=2)
    return problem, np.array(theta), raw


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_casadi_recurrence_is_the_numpy_integration_of_the_same_model(name):
    kind, backbone, p = CASES[name]
    law_symbol = "F_y" if "F_y" in p else "tau" if "tau" in p else "k_s"
    substeps = 1 if name == "lag" else 3
    problem, theta, raw = bind(kind, backbone, p, substeps=substeps, law_symbol=law_symbol)
    model = problem.simulate(theta)  # without sensitivities
    with_sensitivities = problem.residuals_and_jacobians(theta)
    for (data, settle, params), got, (r, _) in zip(raw, model, with_sensitivities):
        expected = reference(name, params, data, 1.0 / RATE, settle, substeps)
        scale = float(np.max(np.abs(expected)))
        assert scale > 50.0  # the model moves: a comparison of zeros would prove nothing
        assert np.max(np.abs(got - expected)) <= 1e-9 * scale
        assert np.max(np.abs((data["force"] - r) - expected)) <= 1e-9 * scale


STATE_PARAMETERS = {"lag": ("tau", "C_LS_c"), "maxwell": ("k_s", "C_LS_r", "v_knee_c"), "bouc-wen": ("x_y", "n", "b"),
                    "spencer": ("x_y", "c1", "k0", "b")}


@pytest.mark.parametrize("name", ["maxwell", "spencer", "bouc-wen", "lag"])
def test_the_forward_sensitivities_are_the_derivatives_of_the_integration(name):
    kind, backbone, p = CASES[name]
    substeps = 1 if name == "lag" else 2  # the lag's step is exact: it takes no substeps
    problem, theta, raw = bind(kind, backbone, p, substeps=substeps, law_symbol="F_0")
    pieces = problem.residuals_and_jacobians(theta)
    symbols = kind.symbols(backbone)
    for (data, settle, params), (r, J), index in zip(raw, pieces, problem.local_index()):
        for column, g in enumerate(index):
            symbol = next(s for s, (idx, _, _) in zip(symbols, problem.runs[0].parameters) if g in idx)
            if symbol not in STATE_PARAMETERS[name]:
                continue  # the output's own parameters enter linearly; the state's are the test
            h = 1e-6 * abs(params[symbol])
            up, down = dict(params), dict(params)
            up[symbol] += h
            down[symbol] -= h
            numeric = -(reference(name, up, data, 1.0 / RATE, settle, substeps)
                        - reference(name, down, data, 1.0 / RATE, settle, substeps)) / (2 * h)
            assert np.allclose(J[:, column], numeric, rtol=1e-4, atol=1e-5 * np.max(np.abs(numeric))), symbol


def test_the_compiled_and_the_interpreted_functions_agree_and_runs_split_by_substeps_add_up():
    kind, backbone, p = CASES["bouc-wen"]
    problem, theta, raw = bind(kind, backbone, p, substeps=2, law_symbol="F_y")
    compiled, _, _ = bind(kind, backbone, p, substeps=2, law_symbol="F_y", jit=True)
    c1, g1, H1 = problem.normal_equations(theta)
    c2, g2, H2 = compiled.normal_equations(theta)
    assert abs(c1 - c2) <= 1e-10 * c1 and np.allclose(g1, g2, rtol=1e-9) and np.allclose(H1, H2, rtol=1e-9)
    # the two runs with 2 and 4 substeps: each run's force is its own integration's
    split = build_problem(lambda m: structure_of(kind, backbone, m), problem.runs, (2, 4), problem.n_parameters,
                          chunk=256, lanes=2, jit=False, settle_cycles=2)
    for (data, settle, params), got, m in zip(raw, split.simulate(theta), (2, 4)):
        expected = reference("bouc-wen", params, data, 1.0 / RATE, settle, m)
        assert np.max(np.abs(got - expected)) <= 1e-9 * np.max(np.abs(expected))


def test_a_state_that_blows_up_gives_non_finite_normal_equations_which_the_solver_steps_back_from():
    """A yield displacement of zero sends the Bouc-Wen state to infinity: the evaluation says so by a non-finite cost
    (no exception), and the Levenberg-Marquardt rejects such a trial step (shrinks it) and still reaches the optimum."""
    kind, backbone, p = CASES["bouc-wen"]
    problem, theta, raw = bind(kind, backbone, p, substeps=2, law_symbol="F_y")
    for run, y in zip(problem.runs, problem.simulate(theta)):
        run.data["force"][:] = y  # the model's own force: the optimum is theta
    problem = DynamicProblem(problem.structure, problem.runs, problem.n_parameters, chunk=256, lanes=3, jit=False, settle_cycles=2)
    at = problem.runs[0].parameters[kind.symbols(backbone).index("x_y")][0][0]
    bad = theta.copy()
    bad[at] = 0.0
    assert not np.isfinite(problem.normal_equations(bad)[0])
    trials = []

    def evaluate(x):  # the first trial is sent to x_y = 0, as a too long step would be
        if len(trials) == 1:
            x = x.copy()
            x[at] = 0.0
        out = problem.normal_equations(x)
        trials.append(bool(np.isfinite(out[0])))
        return out

    start = theta.copy()
    start[at] *= 1.5
    lower = np.full(theta.size, -np.inf)
    x, _, report = levenberg_marquardt(evaluate, start, lower=lower, upper=-lower, vary=np.ones(theta.size, bool),
                                       scale=np.abs(theta), max_iterations=100)
    assert trials[1] is False and report.converged and abs(x[at] / theta[at] - 1) < 1e-6


# --- laws ----------------------------------------------------------------------------------------
def test_a_linear_law_is_the_line_through_its_two_nodes():
    law = Law.over("linear", [0.0, 0.5, 1.0])
    assert law.nodes == (0.0, 1.0)
    value, grad = law.evaluate([100.0, 300.0], 0.25)
    assert value == pytest.approx(150.0) and grad == pytest.approx([0.75, 0.25])
    assert law.evaluate([100.0, 300.0], 1.5)[0] == pytest.approx(400.0) and law.extrapolates(1.5)


def test_a_quadratic_law_passes_through_its_three_nodes():
    law = Law.over("quadratic", [0.0, 0.25, 0.5, 0.75, 1.0])
    assert law.nodes == (0.0, 0.5, 1.0)
    # p(I) = 2 + 3 I - 4 I^2: 2, 2.5, 1 at the nodes; at 0.25: 2.5
    assert law.evaluate([2.0, 2.5, 1.0], 0.25)[0] == pytest.approx(2.5)


def test_an_exponential_law_is_a_exp_b_i():
    law = Law.over("exponential", [0.2, 1.0])
    a, b = 50.0, 1.7
    nodes = [a * math.exp(b * 0.2), a * math.exp(b * 1.0)]
    assert law.evaluate(nodes, 0.6)[0] == pytest.approx(a * math.exp(b * 0.6), rel=1e-12)
    with pytest.raises(ValueError, match="positive"):
        law.evaluate([-1.0, 2.0], 0.6)


def test_a_law_is_started_from_per_current_values_by_least_squares():
    law = Law.over("linear", [0.0, 0.5, 1.0])
    assert law.start({0.0: 1.0, 0.5: 2.0, 1.0: 3.0}) == pytest.approx([1.0, 3.0])


def test_interpolation_is_monotone_between_currents_and_refused_outside():
    law = Law.over("interpolate", [0.0, 0.5, 1.0])
    nodes = [10.0, 40.0, 45.0]
    values = [law.evaluate(nodes, i)[0] for i in np.linspace(0.0, 1.0, 41)]
    assert np.all(np.diff(values) >= 0) and values[0] == 10.0 and values[-1] == 45.0
    with pytest.raises(ValueError, match="1.2"):
        law.evaluate(nodes, 1.2)


def test_an_independent_parameter_predicts_no_other_current():
    law = Law.over("independent", [0.0, 0.5])
    assert law.evaluate([3.0, 4.0], 0.5)[0] == 4.0
    with pytest.raises(ValueError, match="0.25"):
        law.evaluate([3.0, 4.0], 0.25)


def test_a_law_needs_enough_currents_and_stated_ones():
    with pytest.raises(ValueError, match="3 conditions"):
        Law.over("quadratic", [0.0, 1.0])
    with pytest.raises(ValueError, match="state none"):
        Law.over("linear", [None, None])
    assert Law.over("independent", [None]).nodes == (None,)


def test_the_statistical_stops_end_within_a_small_share_of_a_standard_error_of_the_optimum():
    """A nonlinear model that leaves a structured residual (a decay fitted to a decay plus a ripple): the solver told the
    number of observations stops, converged, within 0.05 standard errors of scipy's optimum at tight tolerance."""
    from scipy.optimize import least_squares as scipy_least_squares

    t = np.linspace(0.0, 5.0, 4000)
    rng = np.random.default_rng(7)
    y = 3.0 * np.exp(-0.8 * t) + 0.05 * np.sin(9.0 * t) + rng.normal(0.0, 0.02, t.size)

    def residual(x):
        return y - x[0] * np.exp(-x[1] * t) - x[2]

    def jacobian(x):
        e = np.exp(-x[1] * t)
        return -np.column_stack([e, -x[0] * t * e, np.ones_like(t)])

    def evaluate(x):
        r, J = residual(x), jacobian(x)
        return 0.5 * float(r @ r), J.T @ r, J.T @ J

    reference = scipy_least_squares(residual, [1.0, 0.2, 0.0], jac=jacobian, xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    J = jacobian(reference)
    r = residual(reference)
    se = np.sqrt(np.diag(np.linalg.inv(J.T @ J)) * (r @ r) / (t.size - 3))
    x, _, report = levenberg_marquardt(evaluate, np.array([1.0, 0.2, 0.0]), lower=np.full(3, -np.inf),
                                       upper=np.full(3, np.inf), vary=np.ones(3, bool), scale=np.ones(3),
                                       observations=t.size, gtol=0.0)
    assert report.converged and report.step_in_standard_errors is not None
    assert np.all(np.abs(x - reference) <= 0.05 * se)
