"""``bouc-wen``: a backbone plus a Bouc-Wen hysteretic state, a stiffness and an offset (semi-active dampers).

An MR or electro-rheological damper's force has a yield: below it the fluid is nearly rigid
and the force rises with the stroke, above it the force follows the speed. The Bouc-Wen state
z draws that loop (Wen 1976; for MR dampers Spencer et al. 1997)::

    dz/dt = A v - gamma |v| z |z|^(n-1) - beta v |z|^n
    F = F_0 + k x + alpha z + f(v)

with f the backbone (:mod:`isu_bench.identify.models.dynamic`; ``linear`` gives Spencer's simple
Bouc-Wen model, ``c0 v``).

**What is fixed, and why.** Scaling z by any s > 0 maps ``(A, alpha, beta, gamma)`` to
``(A/s, alpha s, beta s^(n-1), gamma s^(n-1))`` and leaves the force unchanged: the four trade
off exactly, so A is fixed at 1, and the fit uses the equivalent, well scaled parameters of the
normalised state ``w = z / z_max`` in [-1, 1], ``z_max = (A / (beta + gamma))^(1/n)``::

    dw/dt = (v - (1 - b) |v| w |w|^(n-1) - b v |w|^n) / x_y
    F = F_0 + k x + F_y w + f(v)

``F_y = alpha z_max`` [N] the hysteretic force's amplitude, ``x_y = z_max / A`` [m] the
stroke over which it builds up (yield displacement), ``b = beta / (beta + gamma)`` the loop's
shape (0.5: Spencer's beta = gamma), ``n`` in [1, 4] its sharpness. The record also gives
alpha, beta, gamma at A = 1. The Coulomb friction F_c is left out: the Bouc-Wen element is a
smoothed Coulomb friction (as x_y -> 0), so F_c and F_y would trade off. ``|w|`` is written
``sqrt(w^2 + e^2)`` with e = 1e-3 (a thousandth of the state's range): with a corner at w = 0,
which the state crosses at every reversal, the fit's cost would not be smooth at n = 1 (its
derivative in x_y, n and b jumps where a sample's state lands near 0), and the derivative in n
of ``|w|^(n-1)`` would not exist there.

**Discretisation**: the L-stable Rosenbrock method ROS2 (:func:`ros2`) with M substeps per
sample, the speed linear in time between samples; M keeps the stiffness
``n v_max (|1 - b| + |b|) / x_y``
times the substep at most :data:`TARGET` (for accuracy: the scheme is stable at any step; an
explicit step at the data rate blows up where the yield takes less than a sample, as an MR
damper's does at 1 kHz).

Start values: the static fit gives the backbone's knee and slopes; then for each (x_y, n, b)
of a small grid the normalised state w is integrated along the measured stroke (it depends on
the path only: the Bouc-Wen model is rate-independent), the force is linear in F_y, the
backbone's slopes, F_0 and k, and linear least squares picks the start, with the static fit's
knee and with the knee moved to the top speed (a nearly linear backbone: the static curve's knee
may be the yield the loop draws).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from isu_bench.identify.models import dynamic_summary
from isu_bench.identify.models.dynamic import (
    DynamicEstimator,
    DynamicKind,
    backbone_basis,
    backbone_force,
)
from isu_bench.identify.models.generic import COMMON
from isu_bench.identify.models.registry import Model, ParameterInfo

EPS = 1e-3  # |w| smoothed as sqrt(w^2 + EPS^2): a corner at w = 0 would make the cost non-smooth at n = 1
TARGET = 0.25
YIELD_SHARES = (0.01, 0.03, 0.08, 0.2, 0.5)  # x_y of the start's grid, in amplitudes
EXPONENTS = (1.0, 2.0)
SHAPES = (0.5, 0.0, -0.5)
START_POINTS = 400  # samples per cycle the start uses (integrated along the stroke, least squares)

HYSTERESIS = (
    ParameterInfo("F_y", "N", "Bouc-Wen hysteretic force amplitude (alpha z_max)", 0.0, 1e6),
    ParameterInfo("x_y", "m", "Bouc-Wen yield displacement (z_max / A)", 1e-7, 1.0),
    ParameterInfo("n", "1", "Bouc-Wen exponent (sharpness of the yield)", 1.0, 4.0),
    ParameterInfo("b", "1", "Bouc-Wen shape beta / (beta + gamma)", -1.0, 0.9),
)


def hysteresis_rate(w, v, p):
    """dw/dt of the normalised Bouc-Wen state [1/s] at relative speed ``v`` (numpy or casadi).

    ``|w|^(n-1)`` is ``exp((n-1)/2 log a)`` with ``a = w^2 + EPS^2`` and ``|w|^n`` that times
    ``sqrt(a)``: one logarithm and one exponential, which every derivative the sensitivities
    take reuses (written as two powers, the step and its sensitivities made 14 calls of ``pow``,
    most of a substep's cost).
    """
    a = w * w + EPS * EPS
    lower = np.exp(0.5 * (p["n"] - 1.0) * np.log(a))  # |w|^(n-1), smoothed
    return (v - (1.0 - p["b"]) * np.fabs(v) * w * lower - p["b"] * v * lower * np.sqrt(a)) * (1.0 / p["x_y"])


def ros2(rate, x, v0, v1, h):
    """One step of the L-stable second-order Rosenbrock method ROS2 on ``dx/dt = rate(x, v)`` (casadi).

    Verwer, Spee, Blom and Hundsdorfer (1999), SIAM J. Sci. Comput. 20(4), Eq. (2.2), with
    gamma = 1 + 1/sqrt(2), on the system made autonomous by taking the speed, linear in time
    from v0 to v1 over h, as a state of slope ``a = (v1 - v0)/h``; with its exact Jacobian
    ``W = I - gamma h df/dx``::

        W k1 = f(x, v0) + gamma h (df/dv) a
        W k2 = f(x + h k1, v0 + h a) - 2 k1 - gamma h (df/dv) a
        x'   = x + 3/2 h k1 + 1/2 h k2

    Linearly implicit (no Newton iteration), stable however stiff the state (a Bouc-Wen state
    whose yield takes a fraction of a sample), second order where it is resolved.
    """
    nx = len(x)
    gamma = 1.0 + 1.0 / np.sqrt(2.0)
    xs = ca.SX.sym("xs", nx)
    vs = ca.SX.sym("vs")
    f_sym = ca.vertcat(*rate([xs[i] for i in range(nx)], vs))
    exprs = [f_sym, ca.jacobian(f_sym, xs), ca.jacobian(f_sym, vs)]

    def parts(X, v):  # the rate and its Jacobians at (X, v), by substitution (the parameters stay free symbols)
        return ca.substitute(exprs, [xs, vs], [X, v])

    a = (v1 - v0) / h
    X = ca.vertcat(*x)
    f, fx, fv = parts(X, v0)
    W = ca.SX.eye(nx) - gamma * h * fx
    if nx == 1:  # one division, its reciprocal taken by both stages
        inverse = 1.0 / W
        solve = lambda b: b * inverse  # noqa: E731
    else:
        solve = lambda b: ca.solve(W, b)  # noqa: E731
    k1 = solve(f + gamma * h * fv * a)
    f2, _, _ = parts(X + h * k1, v0 + h * a)
    k2 = solve(f2 - 2.0 * k1 - gamma * h * fv * a)
    X = X + 1.5 * h * k1 + 0.5 * h * k2
    return [X[i] for i in range(nx)]


def make_step(backbone: str):
    def step(x, u0, u1, h, p, c):
        return ros2(lambda s, v: [hysteresis_rate(s[0], v, p)], x, u0["speed"], u1["speed"], h)
    return step


def make_output(backbone: str):
    def output(x, u, p, c):
        return p["F_0"] + p["k"] * u["stroke"] + p["F_y"] * x[0] + backbone_force(backbone, u["speed"], p)
    return output


def start_picks(runs) -> list[np.ndarray]:
    """Per run the samples a start uses: about :data:`START_POINTS` per cycle (every sample of a short cycle)."""
    return [np.arange(0, r.force.size, max(1, (r.settle or r.force.size) // START_POINTS)) for r in runs]


def path_states(runs, candidates, picks) -> list[np.ndarray]:
    """The normalised state w along each run's stroke for several (x_y, n, b) at once, at the picked samples
    (per run: picked samples x candidates), numpy.

    Integrated in the stroke itself (dw/dx, the model being rate-independent) through the picked
    samples, from the state the first cycle (thinned alike) leaves; every run at once, a shorter
    run's path held at its end: good enough for a start.
    """
    paths, own = [], []
    for r, pick in zip(runs, picks):
        q = max(1, int(pick[1] - pick[0])) if pick.size > 1 else 1
        x = np.asarray(r.stroke, dtype=float)
        front = x[np.arange(0, r.settle, q)] if r.settle else x[:0]
        paths.append(np.r_[front, x[pick]])
        own.append(front.size)
    points = max(p.size for p in paths)
    X = np.column_stack([np.r_[p, np.full(points - p.size, p[-1])] for p in paths])  # points x runs
    xy = np.array([c[0] for c in candidates])[None, :]
    n = np.array([c[1] for c in candidates])[None, :]
    b = np.array([c[2] for c in candidates])[None, :]
    w = np.zeros((X.shape[1], len(candidates)))
    out = np.empty((points, X.shape[1], len(candidates)))
    out[0] = w
    for i in range(1, points):  # linearly implicit Euler in the stroke: stable for any step, enough for a start
        d = 0.5 * (X[i] - X[i - 1])[:, None]
        for _ in range(2):
            a = np.abs(w) + 1e-12
            lower = a ** (n - 1)
            G = (d - (1 - b) * np.abs(d) * w * lower - b * d * lower * a) / xy
            dG = -((1 - b) * np.abs(d) + b * d * np.sign(w)) * n * lower / xy
            w = np.minimum(np.maximum(w + G / (1.0 - dG), -1.2), 1.2)
        out[i] = w
    return [out[k:k + pick.size, j] for j, (k, pick) in enumerate(zip(own, picks))]


def hysteresis_start(backbone: str, data, static: dict) -> dict:
    """Start values of a backbone plus Bouc-Wen state (see the module notes)."""
    amplitude = float(np.median([r.amplitude for r in data.runs]))
    candidates = [(share * amplitude, n, b) for share in YIELD_SHARES for n in EXPONENTS for b in SHAPES]
    picks = start_picks(data.runs)
    u_max = max(float(np.max(np.abs(r.speed))) for r in data.runs)
    variants = [dict(data.nonlinear)]  # the static fit's backbone, and one nearly linear (the loop may take the knee)
    if backbone == "piecewise":
        variants.append({"v_knee_c": 0.9 * u_max, "v_knee_r": 0.9 * u_max})
    elif backbone == "digressive":
        variants.append({"n_c": 1.0, "n_r": 1.0})
    # each picked sample stands for the samples between picks: weighted so that the start's least squares is the
    # full data's (a slow run is not weighted like a fast one)
    weights = [np.full(p.size, np.sqrt(r.force.size / max(p.size, 1))) for r, p in zip(data.runs, picks)]
    states = path_states(data.runs, candidates, picks)
    W = np.vstack([s * wt[:, None] for s, wt in zip(states, weights)])
    E = np.vstack([np.column_stack([np.ones(p.size), r.stroke[p]]) * wt[:, None]
                   for r, p, wt in zip(data.runs, picks, weights)])
    y = np.concatenate([r.force[p] * wt for r, p, wt in zip(data.runs, picks, weights)])
    best = None
    yy = float(y @ y)
    for nonlinear in variants:
        B = np.vstack([backbone_basis(backbone, r.speed[p], nonlinear)[0] * wt[:, None]
                       for r, p, wt in zip(data.runs, picks, weights)])
        names = backbone_basis(backbone, data.runs[0].speed[:1], nonlinear)[1]
        fixed = np.column_stack([B, E])
        norm = np.r_[1.0, np.maximum(np.max(np.abs(fixed), axis=0), 1e-300)]
        G_ff, g_f = fixed.T @ fixed, fixed.T @ y
        WW, WF, Wy = np.einsum("ij,ij->j", W, W), W.T @ fixed, W.T @ y
        for j, cand in enumerate(candidates):  # the normal equations with the state's column bordered on
            G = np.block([[np.array([[WW[j]]]), WF[j][None, :]], [WF[j][:, None], G_ff]])
            g = np.r_[Wy[j], g_f]
            Gn = G / np.outer(norm, norm)
            coef = np.linalg.lstsq(Gn, g / norm, rcond=1e-12)[0] / norm
            sse = yy - 2 * coef @ g + coef @ G @ coef
            if coef[0] > 0 and (best is None or sse < best[0]):
                best = (sse, cand, coef, nonlinear, names)
    start = dict(static)
    if best is None:  # no loop of the grid fits with a positive force: a small one
        start.update(data.nonlinear)
        start.update({"F_y": 1e-3 * float(np.std(y)), "x_y": 0.03 * amplitude, "n": 2.0, "b": 0.5})
        return start
    _, (xy, n, b), coef, nonlinear, names = best
    nb = len(names)
    start.update(nonlinear)
    start.update({"F_y": float(coef[0]), "x_y": float(xy), "n": float(n), "b": float(b)})
    start.update({name: max(float(c), 0.0) for name, c in zip(names, coef[1:1 + nb])})
    start["F_0"], start["k"] = float(coef[1 + nb]), float(coef[2 + nb])
    return start


def stiffness(backbone: str, p: dict, run) -> float:
    """The largest |d(dw/dt)/dw| over |w| <= 1: n |v| (|1 - b| + |b|) / x_y."""
    return float(p["n"] * np.max(np.abs(run.speed)) * (abs(1.0 - p["b"]) + abs(p["b"])) / max(p["x_y"], 1e-12))


def classical(p: dict) -> dict:
    """The classical parameters at A = 1: alpha [N/m], beta and gamma [1/m^n], n."""
    zmax = p["x_y"]
    return {"A": 1.0, "alpha": p["F_y"] / zmax, "beta": p["b"] / zmax ** p["n"],
            "gamma": (1.0 - p["b"]) / zmax ** p["n"], "n": p["n"]}


FIXED = ("A = 1: scaling z maps (A, alpha, beta, gamma) to (A/s, alpha s, beta s^(n-1), gamma s^(n-1)) and leaves "
         "the force unchanged, so the four trade off exactly; fitted as F_y = alpha z_max, x_y = z_max/A, "
         "b = beta/(beta + gamma) with z_max = (A/(beta + gamma))^(1/n) (the record's 'derived' gives alpha, beta, "
         "gamma at A = 1)",
         "no Coulomb friction F_c: the Bouc-Wen element is a smoothed Coulomb friction, so F_c and F_y would trade off",
         "n bounded to [1, 4], b to [-1, 0.9] (a bounded, dissipative loop)")

KIND = DynamicKind(
    name="bouc-wen",
    states=1,
    inputs=("speed", "stroke"),
    own=HYSTERESIS,
    uses_backbone=True,
    friction=False,
    step=make_step,
    output=make_output,
    start=hysteresis_start,
    stiffness=stiffness,
    target=TARGET,
    scheme=f"L-stable Rosenbrock ROS2 (linearly implicit, second order) with substeps, the speed linear in time "
           f"between samples; substeps keep stiffness x substep (n |v| (|1 - b| + |b|) / x_y) at most {TARGET:g}",
    fixed=FIXED,
    derived=classical,
)


class BoucWenEstimator(DynamicEstimator):
    """:class:`~isu_bench.identify.models.dynamic.DynamicEstimator` of the Bouc-Wen model."""

    kind = KIND


MODEL = Model(
    name="bouc-wen",
    kind="damper",
    title="backbone plus a Bouc-Wen hysteretic state (A fixed), a stiffness and an offset",
    description=('A backbone plus a Bouc-Wen hysteretic state (A fixed at 1, normalised: F_y the hysteretic force, x_y '
                 "the yield displacement, n the yield's sharpness, b the loop's shape), a parallel stiffness and an "
                 'offset: the yield loop of an MR or ER damper. No Coulomb friction (the Bouc-Wen element is one).'),
    equation="dw/dt = (v - (1 - b)|v| w|w|^(n-1) - b v|w|^n)/x_y; F = F_0 + k x + F_y w + f(v) "
             "(z = z_max w of dz/dt = A v - gamma|v|z|z|^(n-1) - beta v|z|^n with A = 1)",
    parameters=(*HYSTERESIS, *(c for c in COMMON if c.symbol != "F_c")),
    estimator=BoucWenEstimator,
    summary=dynamic_summary.summary,
    dynamic=True,
)
