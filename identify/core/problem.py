"""The casadi least-squares core: a residual written once per sample, evaluated in chunks.

A casadi graph that embeds the data as constants takes seconds to build for tens of thousands
of samples, far longer than the solve (docs/identification.md, "casadi"). Here the graph never
sees the data:

- A model states its residual as a function of named parameters, named data columns and
  constants, in arithmetic and numpy ufuncs only, so the same code runs on numpy arrays and
  on casadi symbols (the damper's is :func:`isu_bench.rig.physics.vane_damper.pressure_drop` itself).
- :func:`chunk_functions` builds, once per model *structure* (names, constants, chunk
  length; cached for the process), an MX graph over a chunk of ``C`` samples. Each node is
  a vector operation over the chunk, so the graph is as small as the per-sample formula
  whatever the data's size. It returns the chunk's ``1/2 sum r^2``, ``J^T r`` and ``J^T J``
  with ``J = dr/dp`` from casadi's algorithmic differentiation: the Gauss-Newton normal
  equations, so nothing of the data's length crosses back into Python.
- :class:`Problem` binds a structure to data: the samples are cut into chunks (a chunk
  never straddles two segments, so its samples share one local parameter vector), padded
  with weight-0 copies of a real sample, laid out once in the column-major memory casadi
  reads. The chunk function, mapped over a block of chunks on two threads (built once per
  structure too), is called block by block through casadi's copy-free buffer interface.
- A segment maps its local parameters onto the global vector (per-temperature damper
  coefficients, a friction force shared by all, a fixed c_v per current); the chunks'
  contributions are scatter-added into the global normal equations.
- :class:`MappedProblem`: segments whose local parameters are a smooth numpy function of
  fewer global ones (the gas spring's reference state from the shared gas volumes, by the
  twin's own function); the normal equations follow by the chain rule.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import casadi as ca
import numpy as np

try:  # numpy ufuncs on casadi symbols without casadi's FutureWarning
    ca.GlobalOptions.setNumpyMode(1)
except AttributeError:  # pragma: no cover - older casadi
    pass

CHUNK = 2048
BLOCK = 8
THREADS = 2
THREADS_ENV = "ISU_BENCH_CASADI_THREADS"  # set to 1 on a Dask worker (isu_bench.rig.cluster), one task per core


def inner_threads() -> int:
    """The threads casadi's maps use: :data:`THREADS`, or :data:`THREADS_ENV` where set (1 on a cluster's worker)."""
    try:
        return max(1, int(os.environ.get(THREADS_ENV, THREADS)))
    except ValueError:
        return THREADS


@dataclass(frozen=True)
class Structure:
    """What a model's symbolic functions depend on: the cache key of :func:`chunk_functions`.

    Attributes
    ----------
    name : str
    parameters : tuple of str
        Local parameter names, in the order of a segment's ``index``.
    data : tuple of str
        Per-sample data columns.
    constants : tuple of (str, float)
        Scalars fixed for the model (e.g. the effective area).
    residual : callable
        ``residual(params, data, constants) -> vector``, numpy- and casadi-compatible.
    """

    name: str
    parameters: tuple
    data: tuple
    constants: tuple
    residual: Callable = field(compare=True)

    def evaluate(self, params: dict, data: dict):
        """The residual on numpy arrays (the same formula the casadi graph holds)."""
        return self.residual(params, data, dict(self.constants))


@lru_cache(maxsize=32)
def chunk_functions(structure: Structure, chunk: int = CHUNK) -> tuple[ca.Function, ca.Function]:
    """The chunk's normal equations ``(p, D) -> (1/2 r'r, J'r, J'J)`` and residuals ``(p, D) -> (r, J)``.

    ``D`` is ``chunk x (len(data) + 1)``: the data columns, then the sample weights.
    """
    ps = [ca.MX.sym(name) for name in structure.parameters]
    D = ca.MX.sym("data", chunk, len(structure.data) + 1)
    cols = {name: D[:, j] for j, name in enumerate(structure.data)}
    r = D[:, -1] * structure.residual(dict(zip(structure.parameters, ps)), cols, dict(structure.constants))
    p = ca.vertcat(*ps)
    J = ca.jacobian(r, p)
    normal = ca.Function(f"{structure.name}_normal", [p, D], [0.5 * ca.dot(r, r), ca.mtimes(J.T, r), ca.mtimes(J.T, J)])
    residual = ca.Function(f"{structure.name}_residual", [p, D], [r, J])
    return normal, residual


@lru_cache(maxsize=32)
def block_functions(structure: Structure, chunk: int = CHUNK, block: int = BLOCK, threads: int = THREADS):
    """The chunk functions mapped over ``block`` chunks on ``threads`` threads (built once per structure).

    A data set is evaluated a block at a time, so the mapped function's size does not depend
    on the data (casadi's map takes about a millisecond per copy to build).
    """
    return tuple(f.map(block, "thread", threads) for f in chunk_functions(structure, chunk))


@dataclass(frozen=True, eq=False)
class Segment:
    """Samples that share one local parameter vector.

    Attributes
    ----------
    index : tuple of int
        Global index of each of the structure's local parameters.
    data : dict
        Column name -> values (all one length).
    weight : numpy.ndarray, optional
        Weight of each sample's residual (1 when omitted; 0 excludes a sample).
    """

    index: tuple
    data: dict
    weight: np.ndarray | None = None

    @property
    def samples(self) -> int:
        return len(next(iter(self.data.values())))


class _Blocks:
    """A mapped function called block by block on slices of numpy buffers, without copies."""

    def __init__(self, function: ca.Function, n_blocks: int, inputs, outputs):
        self.function = function
        self._calls = []
        for b in range(n_blocks):
            views = [memoryview(a[b]) for a in (*inputs, *outputs)]  # a[b]: block b, contiguous
            buffer, evaluate = function.buffer()
            for i, view in enumerate(views[: len(inputs)]):
                buffer.set_arg(i, view)
            for i, view in enumerate(views[len(inputs):]):
                buffer.set_res(i, view)
            self._calls.append((buffer, evaluate, views))  # the views keep the memory alive

    def __call__(self) -> None:
        for _, evaluate, _ in self._calls:
            evaluate()


class Problem:
    """A structure bound to data: the normal equations and residuals at a global parameter vector.

    Parameters
    ----------
    structure : Structure
    segments : list of Segment
    n_parameters : int
        Length of the global parameter vector.
    chunk : int
        Samples per chunk.
    """

    def __init__(self, structure: Structure, segments, n_parameters: int, *, chunk: int = CHUNK):
        self.structure = structure
        self.segments = list(segments)
        self.n_parameters = int(n_parameters)
        self.chunk = chunk
        if not self.segments:
            raise ValueError(f"{structure.name}: no data")
        n_local = len(structure.parameters)
        n_cols = len(structure.data) + 1
        counts = [-(-s.samples // chunk) for s in self.segments]
        n_blocks = -(-int(sum(counts)) // BLOCK)
        n_chunks = n_blocks * BLOCK
        self.n_observations = int(sum(s.samples for s in self.segments))
        # per chunk: column-major chunk x n_cols, i.e. row-major n_cols x chunk
        data = np.empty((n_chunks, n_cols, chunk))
        index = np.zeros((n_chunks, n_local), dtype=np.int64)
        self._slices = []  # (first chunk, samples) per segment
        k = 0
        for seg, count in zip(self.segments, counts):
            if len(seg.index) != n_local:
                raise ValueError(f"a segment of {structure.name} needs {n_local} parameter indices")
            n = seg.samples
            block = np.empty((n_cols, count * chunk))
            for j, name in enumerate(structure.data):
                col = np.asarray(seg.data[name], dtype=float)
                block[j, :n] = col
                block[j, n:] = col[-1]  # padding: a real sample with weight 0, so no 0/0 anywhere
            block[-1, :n] = 1.0 if seg.weight is None else np.asarray(seg.weight, dtype=float)
            block[-1, n:] = 0.0
            data[k:k + count] = block.reshape(n_cols, count, chunk).transpose(1, 0, 2)
            index[k:k + count] = np.asarray(seg.index, dtype=np.int64)
            self._slices.append((k, n))
            k += count
        data[k:] = data[k - 1]  # chunks that fill the last block
        data[k:, -1, :] = 0.0
        index[k:] = index[k - 1]
        shape = (n_blocks, BLOCK)
        self._data = data.reshape(*shape, n_cols * chunk)
        self._index = index
        self._theta = np.zeros((*shape, n_local))
        self._cost = np.zeros(shape)
        self._grad = np.zeros((*shape, n_local))
        self._hess = np.zeros((*shape, n_local * n_local))
        self._resid = np.zeros((*shape, chunk))
        self._jac = np.zeros((*shape, n_local, chunk))  # a chunk's J, column-major chunk x n_local
        # position a + b * n_local of a chunk's J'J is element (a, b)
        n = self.n_parameters
        self._g_at = index.ravel()
        self._h_at = (index[:, None, :] * n + index[:, :, None]).reshape(n_chunks, -1).ravel()
        normal, residual = block_functions(structure, chunk, threads=inner_threads())
        self._normal = _Blocks(normal, n_blocks, [self._theta, self._data], [self._cost, self._grad, self._hess])
        self._residual = _Blocks(residual, n_blocks, [self._theta, self._data], [self._resid, self._jac])
        self.evaluations = 0

    def _set(self, theta) -> None:
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.n_parameters,):
            raise ValueError(f"expected {self.n_parameters} parameters")
        self._theta.reshape(self._index.shape)[...] = theta[self._index]

    def normal_equations(self, theta) -> tuple[float, np.ndarray, np.ndarray]:
        """``1/2 |r|^2``, ``J^T r`` and ``J^T J`` over all samples at the global vector ``theta``."""
        self._set(theta)
        self._normal()
        self.evaluations += 1
        n = self.n_parameters
        g = np.bincount(self._g_at, weights=self._grad.ravel(), minlength=n)
        H = np.bincount(self._h_at, weights=self._hess.ravel(), minlength=n * n).reshape(n, n)
        return float(self._cost.sum()), g, H

    def residuals(self, theta) -> list[np.ndarray]:
        """Weighted residuals per segment at ``theta``."""
        return [r for r, _ in self.residuals_and_jacobians(theta)]

    def residuals_and_jacobians(self, theta) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per segment: weighted residuals (n,) and their Jacobian in local parameters (n, n_local)."""
        self._set(theta)
        self._residual()
        flat = self._resid.reshape(-1, self.chunk)
        jac = self._jac.reshape(-1, self._jac.shape[-2], self.chunk)
        out = []
        for first, n in self._slices:
            count = -(-n // self.chunk)
            J = jac[first:first + count].transpose(1, 0, 2).reshape(jac.shape[1], -1)[:, :n].T.copy()
            out.append((flat[first:first + count].ravel()[:n].copy(), J))
        return out

    def local_index(self) -> list[tuple]:
        """Each segment's local-to-global parameter index."""
        return [tuple(seg.index) for seg in self.segments]


@lru_cache(maxsize=32)
def point_function(structure: Structure) -> ca.Function:
    """``(p, d) -> (r, dr/dp)`` for one sample (SX), for predictions and their standard errors."""
    ps = [ca.SX.sym(name) for name in structure.parameters]
    ds = [ca.SX.sym(name) for name in structure.data]
    r = structure.residual(dict(zip(structure.parameters, ps)), dict(zip(structure.data, ds)), dict(structure.constants))
    p, d = ca.vertcat(*ps), ca.vertcat(*ds)
    return ca.Function(f"{structure.name}_point", [p, d], [r, ca.jacobian(r, p)])


class MappedProblem:
    """A :class:`Problem` whose segments' local parameters are smooth functions of fewer global ones.

    Segment k of ``inner`` holds its own block of local parameters (the structure's, at
    global positions ``inner.segments[k].index``); ``maps[k] = (outer_index, local_of)``
    says which global parameters theta[outer_index] it depends on and how:
    ``local_of(theta[outer_index]) -> local vector``. The map can be any numpy function (the
    twin's own, e.g. the gas spring's reference state from the unit's gas volumes); its
    Jacobian G_k is taken by central differences, and the Gauss-Newton normal equations
    follow by the chain rule, ``g = sum G_k^T g_k``, ``H = sum G_k^T H_k G_k``, exactly those
    of the residuals as functions of theta. It offers what :func:`isu_bench.identify.core.least_squares.least_squares`
    asks of a problem (``normal_equations``, ``residuals_and_jacobians``, ``local_index``,
    ``n_observations``).

    Parameters
    ----------
    inner : Problem
    maps : list of (tuple of int, callable)
        One per segment of ``inner``, in its order.
    n_parameters : int
        Length of theta.
    scale : array_like
        Typical magnitude of each global parameter (sets the difference steps).
    step : float
        Relative difference step.
    """

    def __init__(self, inner: Problem, maps, n_parameters: int, *, scale, step: float = 1e-6):
        if len(maps) != len(inner.segments):
            raise ValueError("one map per segment of the inner problem")
        self.inner = inner
        self.maps = [(np.asarray(idx, dtype=np.int64), fn) for idx, fn in maps]
        self.n_parameters = int(n_parameters)
        self.n_observations = inner.n_observations
        self.scale = np.asarray(scale, dtype=float)
        self.step = float(step)
        self.evaluations = 0

    def local_parameters(self, theta) -> np.ndarray:
        """The inner problem's parameter vector at theta."""
        theta = np.asarray(theta, dtype=float)
        phi = np.zeros(self.inner.n_parameters)
        for seg, (idx, fn) in zip(self.inner.segments, self.maps):
            phi[list(seg.index)] = fn(theta[idx])
        return phi

    def map_jacobian(self, k: int, theta) -> np.ndarray:
        """d local / d theta[outer_index] of segment k (n_local x len(outer_index)), central differences."""
        idx, fn = self.maps[k]
        x = np.asarray(theta, dtype=float)[idx]
        G = np.empty((len(self.inner.structure.parameters), idx.size))
        for j in range(idx.size):
            h = self.step * max(abs(x[j]), self.scale[idx[j]])
            up, down = x.copy(), x.copy()
            up[j] += h
            down[j] -= h
            G[:, j] = (np.asarray(fn(up), dtype=float) - np.asarray(fn(down), dtype=float)) / (2.0 * h)
        return G

    def _full_jacobian(self, theta) -> np.ndarray:
        G = np.zeros((self.inner.n_parameters, self.n_parameters))
        for k, (seg, (idx, _)) in enumerate(zip(self.inner.segments, self.maps)):
            G[np.ix_(list(seg.index), idx)] += self.map_jacobian(k, theta)
        return G

    def normal_equations(self, theta) -> tuple[float, np.ndarray, np.ndarray]:
        cost, g, H = self.inner.normal_equations(self.local_parameters(theta))
        self.evaluations += 1
        G = self._full_jacobian(theta)
        return cost, G.T @ g, G.T @ H @ G

    def residuals_and_jacobians(self, theta) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per segment: weighted residuals and their Jacobian in the segment's global parameters."""
        pieces = self.inner.residuals_and_jacobians(self.local_parameters(theta))
        return [(r, J @ self.map_jacobian(k, theta)) for k, (r, J) in enumerate(pieces)]

    def local_index(self) -> list[tuple]:
        return [tuple(int(i) for i in idx) for idx, _ in self.maps]
