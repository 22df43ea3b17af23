"""The casadi core for dynamic models: a recurrence over samples, simulated with its forward sensitivities.

A static model's residual at a sample depends on that sample alone
(:mod:`isu_bench.identify.core.problem`); a dynamic model's depends on a state carried from
sample to sample (a lagged force, a spring's deflection, a hysteretic variable). Here:

- A model states its discretised dynamics once, as a :class:`DynamicStructure`: ``step``
  takes the state at one sample to the next from the inputs at both samples and the step
  ``h`` (the model chooses the scheme: an exact discretisation, RK4 with substeps, an
  implicit step solved by Newton's method), and ``output`` gives the model's force from the
  state and the inputs. Both are written in arithmetic and numpy ufuncs, so that they build
  casadi expressions.
- :func:`step_function` builds, once per structure (cached for the process), the SX step
  *with its forward sensitivities*: the state ``x`` and ``S = dx/dp`` go to
  ``x' = step(x)`` and ``S' = (d step/dx) S + d step/dp``, and the sample's residual
  ``r = w (F - y)`` comes out with its gradient ``dr/dp = -w (dy/dx S + dy/dp)``. Single
  shooting with forward-mode derivatives: one pass gives the residuals and their exact
  Jacobian, however many parameters, no finite differences.
- :func:`chunk_function` accumulates the step over a chunk of ``C`` samples
  (``Function.mapaccum``), the data entering as an input matrix (never as constants, so the
  graph is as small as one step whatever the data's length), returns the chunk's final state,
  ``1/2 r'r``, ``J'r``, ``J'J``, r and J, and is mapped over *lanes* of chunks on two threads.
  Compiled to C (casadi's JIT through the system's C compiler) when one is found and the
  problem is large enough to pay for the compilation (about a second per structure); else
  casadi's virtual machine, a few times slower per sample.
- :class:`DynamicProblem` binds a structure to runs. Each run is one sequence of samples,
  simulated whole from a zero state: first its *settling* samples (its first cycle, repeated;
  weight 0), so that the state at the run's first sample is the one a settled cycle gives,
  not zero in the middle of a loop; then the run; then padding at rest to whole chunks. Runs
  are packed into lanes chunk by chunk (a run starts a chunk, where its lane's state is reset),
  and the lanes advance together, one mapped call per chunk step. Runs that need more substeps
  than others are *refined* (points between their samples, the inputs linear in time, weight
  0), not given a structure of their own: every run shares one compiled function and the
  lanes stay full (with one structure per substep count, a part of one long run kept three of
  four lanes idle).
- A run's local parameters are laws of the run's condition (:mod:`isu_bench.identify.core.laws`)
  over global ones: ``p_i = law_i(theta[index_i], condition)``; the normal equations follow by
  the chain rule, ``g = sum G^T g_run``, ``H = sum G^T H_run G``, exactly those of the
  residuals as functions of theta.

A problem offers what :func:`isu_bench.identify.core.least_squares.least_squares` asks of one
(``normal_equations``, ``residuals_and_jacobians``, ``local_index``, ``n_observations``), so the
bounded Levenberg-Marquardt (non-finite trial steps rejected), the covariance, Newey-West and
the identifiability check are the static models'.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Callable

import casadi as ca
import numpy as np

from isu_bench.identify.core.laws import Law
from isu_bench.identify.core.problem import inner_threads  # also sets casadi's numpy mode, once for both

CHUNK = 1024
LANES = 4
JIT_MIN_STEPS = 1_000  # samples x substeps below which the compilation (about a second) costs more than it saves
SETTLE_CYCLES = 1  # the first cycle run once before the run: the run starts from the state a cycle leaves


@dataclass(frozen=True)
class DynamicStructure:
    """A dynamic model's discretised recurrence: the cache key of its casadi functions.

    Attributes
    ----------
    name : str
    parameters : tuple of str
        Local parameter symbols, in the order of a run's parameter vector.
    inputs : tuple of str
        Per-sample input columns (speed, stroke, ...).
    states : int
        Length of the state vector.
    step : callable
        ``step(x, u0, u1, h, p, c) -> list of next states``: one *substep*: ``x`` a list of
        states, ``u0`` and ``u1`` the inputs (by name) at its start and end, ``h`` its length
        [s], ``p`` the parameters by symbol, ``c`` the constants. A sample's step is
        ``substeps`` of them, the inputs linear in time between the samples.
    output : callable
        ``output(x, u, p, c) -> force``: the model's force at a sample.
    constants : tuple of (str, float)
        Scalars fixed for the structure (the substeps, a smoothing speed).
    """

    name: str
    parameters: tuple
    inputs: tuple
    states: int
    step: Callable = field(compare=True)
    output: Callable = field(compare=True)
    constants: tuple = ()

    @property
    def columns(self) -> int:
        """Rows of a chunk's data matrix: the inputs at the previous and this sample, h, force, weight."""
        return 2 * len(self.inputs) + 3

    def constant(self, name: str, default=None):
        return dict(self.constants).get(name, default)


@lru_cache(maxsize=32)
def substep_function(structure: DynamicStructure) -> ca.Function:
    """``(xs, [u_a; u_b], p, h_s) -> xs'``: one substep of the state and its sensitivities ``S = dx/dp`` (SX)."""
    nx, npar, nu = structure.states, len(structure.parameters), len(structure.inputs)
    x = ca.SX.sym("x", nx)
    S = ca.SX.sym("S", nx, npar)
    u = ca.SX.sym("u", 2 * nu)
    p = ca.SX.sym("p", npar)
    hs = ca.SX.sym("h")
    params = {name: p[i] for i, name in enumerate(structure.parameters)}
    ua = {name: u[i] for i, name in enumerate(structure.inputs)}
    ub = {name: u[nu + i] for i, name in enumerate(structure.inputs)}
    nxt = ca.vertcat(*structure.step([x[i] for i in range(nx)], ua, ub, hs, params, dict(structure.constants)))
    S_next = ca.mtimes(ca.jacobian(nxt, x), S) + ca.jacobian(nxt, p)
    return ca.Function(f"{structure.name}_substep", [ca.vertcat(x, ca.vec(S)), u, p, hs],
                       [ca.vertcat(nxt, ca.vec(S_next))])


def _sample_step(sub: ca.Function, x, d, p, nu: int, M: int):
    """One sample's ``M`` substeps of ``sub(x, [u_start; u_end], p, h)`` from the state ``x``: the inputs
    linear in time between the two samples (``d``'s first ``2 nu`` rows, then the step ``h``), as a casadi
    loop (``fold``) when there is more than one substep."""
    u0, u1, h = d[:nu], d[nu:2 * nu], d[2 * nu]
    a = ca.DM(np.arange(M)[None, :] / M)
    b = ca.DM(np.arange(1, M + 1)[None, :] / M)
    U = ca.vertcat(ca.mtimes(u0, 1 - a) + ca.mtimes(u1, a), ca.mtimes(u0, 1 - b) + ca.mtimes(u1, b))
    return sub.fold(M)(x, U, ca.repmat(p, 1, M), ca.repmat(h / M, 1, M)) if M > 1 else sub(x, U, p, h)


@lru_cache(maxsize=32)
def step_function(structure: DynamicStructure) -> ca.Function:
    """``(xs, d, p) -> (xs', out)``: one sample's step with forward sensitivities (see the module notes).

    ``xs = [x; vec(S)]`` (S column-major, ``states x parameters``), ``d`` a column of the data
    matrix, ``out = [r; dr/dp]``. The step is ``substeps`` substeps, the inputs linear in time
    between the two samples, as a casadi loop (``fold``), not unrolled: the graph, and the C code
    the JIT compiles, stay the size of one substep however many there are.
    """
    nx, npar, nu = structure.states, len(structure.parameters), len(structure.inputs)
    M = int(structure.constant("substeps", 1))
    sub = substep_function(structure)
    xs = ca.MX.sym("xs", sub.size1_in(0))
    d = ca.MX.sym("d", structure.columns)
    p = ca.MX.sym("p", npar)
    xs_next = _sample_step(sub, xs, d, p, nu, M)
    # the residual and its gradient at the new state (SX, then called on the MX state)
    xn = ca.SX.sym("xn", nx)
    Sn = ca.SX.sym("Sn", nx, npar)
    ds = ca.SX.sym("d", structure.columns)
    ps = ca.SX.sym("p", npar)
    params = {name: ps[i] for i, name in enumerate(structure.parameters)}
    y = structure.output([xn[i] for i in range(nx)], {name: ds[nu + i] for i, name in enumerate(structure.inputs)},
                         params, dict(structure.constants))
    force, weight = ds[2 * nu + 1], ds[2 * nu + 2]
    dr = -weight * (ca.mtimes(ca.jacobian(y, xn), Sn) + ca.jacobian(y, ps))
    residual = ca.Function("residual", [ca.vertcat(xn, ca.vec(Sn)), ds, ps], [ca.vertcat(weight * (force - y), dr.T)])
    return ca.Function(f"{structure.name}_step", [xs, d, p], [xs_next, residual(xs_next, d, p)])


@lru_cache(maxsize=32)
def forward_step_function(structure: DynamicStructure) -> ca.Function:
    """``(x, d, p) -> (x', r)``: one sample's step without sensitivities (free-run prediction, a peer's residual)."""
    nx, npar, nu = structure.states, len(structure.parameters), len(structure.inputs)
    M = int(structure.constant("substeps", 1))
    xs, u, ps, hs = ca.SX.sym("x", nx), ca.SX.sym("u", 2 * nu), ca.SX.sym("p", npar), ca.SX.sym("h")
    params = {name: ps[i] for i, name in enumerate(structure.parameters)}
    nxt = ca.vertcat(*structure.step([xs[i] for i in range(nx)], {n: u[i] for i, n in enumerate(structure.inputs)},
                                     {n: u[nu + i] for i, n in enumerate(structure.inputs)}, hs, params,
                                     dict(structure.constants)))
    sub = ca.Function("forward_substep", [xs, u, ps, hs], [nxt])
    x = ca.MX.sym("x", nx)
    d = ca.MX.sym("d", structure.columns)
    p = ca.MX.sym("p", npar)
    x_next = _sample_step(sub, x, d, p, nu, M)
    xn, ds = ca.SX.sym("xn", nx), ca.SX.sym("d", structure.columns)
    y = structure.output([xn[i] for i in range(nx)], {name: ds[nu + i] for i, name in enumerate(structure.inputs)},
                         params, dict(structure.constants))
    residual = ca.Function("forward_residual", [xn, ds, ps], [ds[2 * nu + 2] * (ds[2 * nu + 1] - y)])
    return ca.Function(f"{structure.name}_forward", [x, d, p], [x_next, residual(x_next, d, p)])


@lru_cache(maxsize=32)
def forward_chunk_function(structure: DynamicStructure, chunk: int = CHUNK, lanes: int = LANES, jit: bool = False,
                           threads: int = 2):
    """:func:`forward_step_function` accumulated over ``chunk`` samples, mapped over lanes on ``threads`` threads:
    ``(X0, D, P) -> (X, r)``."""
    step = forward_step_function(structure)
    acc = step.mapaccum(f"{structure.name}_forward_acc", chunk)
    X0 = ca.MX.sym("x0", structure.states)
    D = ca.MX.sym("D", structure.columns, chunk)
    P = ca.MX.sym("P", len(structure.parameters))
    X, R = acc(X0, D, ca.repmat(P, 1, chunk))
    fn = ca.Function(f"{structure.name}_forward_chunk", [X0, D, P], [X[:, -1], R.T], _jit_options(jit))
    return fn.map(lanes, "thread", threads)


def _jit_options(jit: bool) -> dict:
    """casadi's JIT through the system's C compiler, its temporary files in the system's temporary folder (casadi
    writes them to the working folder otherwise: a user's)."""
    if not jit:
        return {}
    compiler = "gcc" if shutil.which("gcc") else "cc"
    folder = tempfile.gettempdir()
    return {"jit": True, "compiler": "shell", "jit_name": "isu_bench_jit", "jit_temp_suffix": True,
            "jit_options": {"compiler": compiler, "flags": ["-O2"], "verbose": False, "directory": folder + os.sep}}


def compiler_available() -> bool:
    """Whether casadi's JIT can compile here (a C compiler on the PATH)."""
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


@lru_cache(maxsize=32)
def chunk_function(structure: DynamicStructure, chunk: int = CHUNK, lanes: int = LANES, jit: bool = False,
                   threads: int = 2):
    """The step accumulated over ``chunk`` samples, mapped over ``lanes`` lanes on ``threads`` threads (the
    callers pass :func:`~isu_bench.identify.core.problem.inner_threads`: one on a cluster's worker).

    Inputs: ``XS0`` (states and sensitivities, one column per lane), ``D`` (the data, ``chunk``
    columns per lane), ``P`` (parameters, one column per lane). Outputs: the final ``XS``, per
    lane ``1/2 r'r``, ``J'r``, ``J'J`` (column-major), ``r`` and ``J`` (``chunk x parameters``).
    """
    step = step_function(structure)
    npar = len(structure.parameters)
    acc = step.mapaccum(f"{structure.name}_acc", chunk)
    XS0 = ca.MX.sym("xs0", step.size1_in(0))
    D = ca.MX.sym("D", structure.columns, chunk)
    P = ca.MX.sym("P", npar)
    XS, OUT = acc(XS0, D, ca.repmat(P, 1, chunk))
    R = OUT[0, :].T
    J = OUT[1:, :].T
    fn = ca.Function(f"{structure.name}_chunk", [XS0, D, P],
                     [XS[:, -1], 0.5 * ca.sumsqr(R), ca.mtimes(J.T, R), ca.vec(ca.mtimes(J.T, J)), R, ca.vec(J)],
                     _jit_options(jit))
    return fn.map(lanes, "thread", threads)


@dataclass(frozen=True, eq=False)
class Run:
    """One run to simulate whole.

    Attributes
    ----------
    data : dict
        Input column -> values, and ``force`` [N]; all one length.
    step : float
        Time between samples [s].
    settle : int
        Samples of the run's first cycle, simulated ``settle_cycles`` times before the run
        (0: the run starts from the zero state).
    parameters : tuple
        Per local parameter ``(global indices, Law, condition)``: its value is
        ``law.evaluate(theta[indices], condition)``.
    weight : numpy.ndarray, optional
        Weight of each sample's residual (1 when omitted).
    refine : int
        Points per sample step: each step between two samples is cut into ``refine`` steps, the
        inputs linear in time between the samples (the structure's own substeps on top), the
        residual taken at the samples alone. A run that needs more substeps than another is
        refined, not given a structure of its own, so that every run shares one compiled
        function and its lanes.
    """

    data: dict
    step: float
    settle: int
    parameters: tuple
    weight: np.ndarray | None = None
    refine: int = 1

    @property
    def samples(self) -> int:
        return len(self.data["force"])

    def local(self, theta) -> tuple[np.ndarray, list]:
        """The run's parameter vector at theta, and per local parameter (indices, gradient)."""
        values, grads = [], []
        for indices, law, condition in self.parameters:
            value, grad = law.evaluate(theta[list(indices)], condition)
            values.append(value)
            grads.append((indices, grad))
        return np.array(values), grads

    @property
    def index(self) -> tuple:
        """Every global parameter the run depends on, in increasing order."""
        return tuple(sorted({i for indices, _, _ in self.parameters for i in indices}))


@dataclass
class _Slot:
    run: int  # -1: padding of a lane
    first: bool  # the run starts here: the lane's state is reset
    offset: int  # the chunk's first sample in the run's sequence


class DynamicProblem:
    """A dynamic structure bound to runs (see the module notes).

    Parameters
    ----------
    structure : DynamicStructure
    runs : list of Run
    n_parameters : int
        Length of the global parameter vector.
    chunk, lanes : int
        Samples per chunk, lanes mapped side by side.
    settle_cycles : int
        Times each run's first cycle is simulated before it.
    jit : {"auto", True, False}
        Compile the chunk function (``auto``: when a C compiler is found and the problem has
        :data:`JIT_MIN_STEPS` samples x substeps or more).
    """

    def __init__(self, structure: DynamicStructure, runs, n_parameters: int, *, chunk: int = CHUNK,
                 lanes: int = LANES, settle_cycles: int = SETTLE_CYCLES, jit="auto"):
        self.structure = structure
        self.runs = list(runs)
        if not self.runs:
            raise ValueError(f"{structure.name}: no runs")
        self.n_parameters = int(n_parameters)
        self.chunk, self.lanes = int(chunk), int(lanes)
        self.n_observations = int(sum(r.samples if r.weight is None else np.count_nonzero(r.weight) for r in self.runs))
        substeps = int(structure.constant("substeps", 1))
        steps = sum(r.samples * max(int(r.refine), 1) for r in self.runs) * substeps
        if jit == "auto":
            jit = compiler_available() and steps >= JIT_MIN_STEPS
        self.jit = bool(jit)
        try:
            self._fn = chunk_function(structure, self.chunk, self.lanes, self.jit, inner_threads())
        except RuntimeError:  # the compiler failed: casadi's virtual machine does the same, slower
            if not self.jit:
                raise
            self.jit = False
            self._fn = chunk_function(structure, self.chunk, self.lanes, False, inner_threads())
        nu = len(structure.inputs)
        self._sequences, self._run_part = [], []
        for run in self.runs:
            seq, part = self._sequence(run, settle_cycles, nu)
            self._sequences.append(seq)
            self._run_part.append(part)
        self._layout()
        self._forward = None
        self.evaluations = 0

    # --- layout ----------------------------------------------------------------------------------
    def _sequence(self, run: Run, settle_cycles: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
        """The run's data matrix (columns x points): settling cycles, the run, padding at rest; and where the run's
        own samples sit in it (the refined points between samples carry weight 0)."""
        cols = [np.asarray(run.data[name], dtype=float) for name in self.structure.inputs]
        force = np.asarray(run.data["force"], dtype=float)
        weight = np.ones(run.samples) if run.weight is None else np.asarray(run.weight, dtype=float)
        prefix = int(run.settle) * int(settle_cycles)
        order = np.r_[np.tile(np.arange(run.settle), settle_cycles), np.arange(run.samples)].astype(np.int64)
        n = order.size
        R = max(int(run.refine), 1)
        U = np.vstack([col[order] for col in cols]) if cols else np.empty((0, n))
        if R > 1:  # point k*R is sample k; the R - 1 points before it lie on the straight line from sample k - 1
            frac = np.arange(1, R + 1) / R
            inner = (U[:, :-1, None] + (U[:, 1:] - U[:, :-1])[:, :, None] * frac).reshape(nu, -1)
            U = np.hstack([U[:, :1], inner])
        points = U.shape[1]
        total = -(-points // self.chunk) * self.chunk
        seq = np.zeros((self.structure.columns, total))
        seq[nu:2 * nu, :points] = U
        for j in range(nu):  # padding: at rest
            seq[nu + j, points:] = U[j, -1] if self.structure.inputs[j] != "speed" else 0.0
        seq[:nu, 1:] = seq[nu:2 * nu, :-1]
        seq[:nu, 0] = seq[nu:2 * nu, 0]  # the first step is from the first sample to itself
        seq[2 * nu] = float(run.step) / R
        at = np.arange(n) * R
        seq[2 * nu + 1, at] = force[order]
        seq[2 * nu + 2, at[prefix:]] = weight
        return seq, at[prefix:]

    def _layout(self) -> None:
        """Runs packed into lanes, longest first onto the shortest lane; the chunk steps' data."""
        counts = [s.shape[1] // self.chunk for s in self._sequences]
        lanes = [[] for _ in range(self.lanes)]
        for k in sorted(range(len(counts)), key=lambda k: -counts[k]):
            lane = min(range(self.lanes), key=lambda j: sum(counts[i] for i in lanes[j]))
            lanes[lane].append(k)
        steps = max(sum(counts[i] for i in lane) for lane in lanes)
        C, L = self.chunk, self.lanes
        self._slots = [[_Slot(-1, True, 0) for _ in range(L)] for _ in range(steps)]
        for j, lane in enumerate(lanes):
            t = 0
            for k in lane:
                for c in range(counts[k]):
                    self._slots[t][j] = _Slot(k, c == 0, c * C)
                    t += 1
        ncol = self.structure.columns
        self._data = np.zeros((steps, ncol, C * L))
        self._carry = np.zeros((steps, L))
        filler = self._sequences[0][:, :C].copy()  # a finite chunk of weight 0 for the lanes' idle steps
        filler[-1] = 0.0
        for t, row in enumerate(self._slots):
            for j, slot in enumerate(row):
                block = filler if slot.run < 0 else self._sequences[slot.run][:, slot.offset:slot.offset + C]
                self._data[t, :, j * C:(j + 1) * C] = block
                self._carry[t, j] = 0.0 if slot.first else 1.0
        self._steps = steps

    # --- evaluation ------------------------------------------------------------------------------
    def _locals(self, theta):
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.n_parameters,):
            raise ValueError(f"expected {self.n_parameters} parameters")
        return [run.local(theta) for run in self.runs]

    def _sweep(self, theta, keep: bool, locals_=None):
        """Every chunk step once: per run its cost, J'r, J'J in local parameters (and r, J when ``keep``)."""
        locals_ = self._locals(theta) if locals_ is None else locals_
        npar = len(self.structure.parameters)
        C, L = self.chunk, self.lanes
        P0 = np.array([p for p, _ in locals_])
        xs = np.zeros((self._fn.size1_in(0), L))
        cost = np.zeros(len(self.runs))
        grad = np.zeros((len(self.runs), npar))
        hess = np.zeros((len(self.runs), npar, npar))
        kept = [([], []) for _ in self.runs] if keep else None
        P = np.zeros((npar, L))
        for t in range(self._steps):
            row = self._slots[t]
            for j, slot in enumerate(row):
                P[:, j] = P0[max(slot.run, 0)]
            xs = xs * self._carry[t][None, :]
            out = self._fn(xs, self._data[t], P)
            xs = np.array(out[0])
            c = np.array(out[1]).ravel()
            g = np.array(out[2])
            H = np.array(out[3])
            if keep:
                R = np.array(out[4])
                J = np.array(out[5])
            for j, slot in enumerate(row):
                if slot.run < 0:
                    continue
                cost[slot.run] += c[j]
                grad[slot.run] += g[:, j]
                hess[slot.run] += H[:, j].reshape(npar, npar, order="F")
                if keep:
                    kept[slot.run][0].append(R[:, j])
                    kept[slot.run][1].append(J[:, j].reshape(C, npar, order="F"))
        return locals_, cost, grad, hess, kept

    def _map_jacobian(self, grads) -> np.ndarray:
        """d local / d theta of one run (local parameters x global parameters)."""
        G = np.zeros((len(grads), self.n_parameters))
        for i, (indices, g) in enumerate(grads):
            np.add.at(G[i], list(indices), g)
        return G

    def normal_equations(self, theta) -> tuple[float, np.ndarray, np.ndarray]:
        """``1/2 |r|^2``, ``J^T r`` and ``J^T J`` over every run at the global vector ``theta``."""
        try:
            locals_ = self._locals(theta)
        except ValueError:  # a law without a value there (a non-positive exponential): not a point to step to
            n = self.n_parameters
            return float("nan"), np.full(n, np.nan), np.full((n, n), np.nan)
        locals_, cost, grad, hess, _ = self._sweep(theta, keep=False, locals_=locals_)
        self.evaluations += 1
        g = np.zeros(self.n_parameters)
        H = np.zeros((self.n_parameters, self.n_parameters))
        for k, (_, grads) in enumerate(locals_):
            G = self._map_jacobian(grads)
            g += G.T @ grad[k]
            H += G.T @ hess[k] @ G
        return float(cost.sum()), g, H

    def residuals_and_jacobians(self, theta) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per run: weighted residuals of its samples and their Jacobian in the run's global parameters."""
        locals_, _, _, _, kept = self._sweep(theta, keep=True)
        out = []
        for k, run in enumerate(self.runs):
            r = np.concatenate(kept[k][0])[self._run_part[k]]
            J = np.vstack(kept[k][1])[self._run_part[k]]
            G = self._map_jacobian(locals_[k][1])[:, list(run.index)]
            out.append((r, J @ G))
        return out

    def local_index(self) -> list[tuple]:
        return [run.index for run in self.runs]

    def residual_vectors(self, theta) -> list[np.ndarray]:
        """Per run its weighted residuals at theta, simulated without sensitivities (cheaper: prediction, a peer)."""
        if self._forward is None:
            self._forward = forward_chunk_function(self.structure, self.chunk, self.lanes, self.jit, inner_threads())
        P0 = np.array([p for p, _ in self._locals(theta)])
        L = self.lanes
        x = np.zeros((self.structure.states, L))
        kept = [[] for _ in self.runs]
        P = np.zeros((P0.shape[1], L))
        for t in range(self._steps):
            row = self._slots[t]
            for j, slot in enumerate(row):
                P[:, j] = P0[max(slot.run, 0)]
            x = x * self._carry[t][None, :]
            out = self._forward(x, self._data[t], P)
            x = np.array(out[0])
            R = np.array(out[1])
            for j, slot in enumerate(row):
                if slot.run >= 0:
                    kept[slot.run].append(R[:, j])
        return [np.concatenate(k)[part] for k, part in zip(kept, self._run_part)]

    def simulate(self, theta) -> list[np.ndarray]:
        """Each run's free-run model force [N] at theta (the measured force minus the residual, weight 1)."""
        out = []
        for run, r in zip(self.runs, self.residual_vectors(theta)):
            w = np.ones(run.samples) if run.weight is None else np.asarray(run.weight, dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                out.append(np.where(w > 0, np.asarray(run.data["force"], dtype=float) - r / np.where(w > 0, w, 1.0),
                                    np.nan))
        return out


def build_problem(structure_of, runs, substeps, n_parameters: int, **options) -> DynamicProblem:
    """A problem over ``runs``, run i simulated with ``substeps[i]`` substeps per sample.

    The structure takes the fewest (``structure_of(M)``, a casadi loop over M substeps); a run that
    needs more is refined (:attr:`Run.refine`) by the ratio, so that all share one compiled
    function and the lanes stay full however the runs' needs differ.
    """
    counts = [max(int(m), 1) for m in substeps]
    base = min(counts)
    runs = [replace(run, refine=-(-m // base)) for run, m in zip(runs, counts)]
    return DynamicProblem(structure_of(base), runs, n_parameters, **options)


__all__ = ["DynamicProblem", "DynamicStructure", "Law", "Run", "build_problem", "chunk_function",
           "compiler_available", "step_function"]
