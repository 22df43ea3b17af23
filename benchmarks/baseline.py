"""The damper fit in plain numpy with an analytic Jacobian, for scipy.optimize.least_squares.

The benchmark's reference path (``benchmarks/bench_identify.py``) and an independent check
of casadi's derivatives (tests): the same residuals as :mod:`isu_bench.identify.models.vane` (the same
function, :func:`isu_bench.identify.damper.damper_residual`, evaluated on arrays), and their
Jacobian from the implicit derivative of the flow balance of Eq. (43), written by hand:

    (A_e - K_w) ds/dt = c_w dp + C u,   u = sgn(dp) sqrt|dp|,   dp = u |u|,   C = c_h + c_v
    d dp / d theta = -(d balance / d theta) * 2|u| / (2 c_w |u| + C)

with d balance / d(c_w, K_w, c_h) = (dp, ds/dt, u). The force is ``lever A_e dp + F_c phi + mu_p L + F_0``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from isu_bench.identify.models.vane import LOCAL, DamperProblemData


class NumpyDamperProblem:
    """A damper set-up's residuals and Jacobian over the varying parameters, in numpy.

    Parameters
    ----------
    setup : DamperProblemData
    """

    def __init__(self, setup: DamperProblemData):
        self.setup = setup
        segs = setup.segments
        self.data = {k: np.concatenate([np.asarray(s.data[k], float) for s in segs]) for k in setup.structure.data}
        self.index = np.concatenate([np.tile(np.asarray(s.index), (s.samples, 1)) for s in segs])  # (N, parameters per sample)
        self.area = dict(setup.structure.constants)["area"]
        self.vary = np.array([s.vary for s in setup.specs])
        self.free = np.flatnonzero(self.vary)
        self.scale = np.array([s.scale for s in setup.specs])
        self.x0 = np.array([s.initial for s in setup.specs])
        self.n_observations = len(self.index)

    def local(self, x):
        return {name: x[self.index[:, k]] for k, name in enumerate(LOCAL)}

    def residuals(self, x) -> np.ndarray:
        return np.asarray(self.setup.structure.evaluate(self.local(x), self.data), dtype=float)

    def jacobian(self, x) -> np.ndarray:
        """dr/dx over the varying parameters, (N, n_free), from the implicit derivative of Eq. (43)."""
        p = self.local(x)
        d = self.data
        ds = d["arm_speed"]
        C = p["c_h"] + p["c_v"]
        q = (self.area - p["K_w"]) * ds
        u = 2.0 * q / (C + np.sqrt(C * C + 4.0 * p["c_w"] * np.abs(q)))
        dp = u * np.abs(u)
        gain = 2.0 * np.abs(u) / (2.0 * p["c_w"] * np.abs(u) + C)
        force_per_dp = -d["lever"] * self.area  # dr/d(dp)
        local = {
            "c_w": force_per_dp * (-dp * gain),
            "K_w": force_per_dp * (-ds * gain),
            "c_h": force_per_dp * (-u * gain),
            "F_c": -d["friction"],
            "mu_p": -d["load"],
            "F_0": -np.ones_like(ds),
            "c_v": force_per_dp * (-u * gain),
        }
        J = np.zeros((self.n_observations, len(self.vary)))
        rows = np.arange(self.n_observations)
        for k, name in enumerate(LOCAL):
            J[rows, self.index[:, k]] += local[name]
        return J[:, self.free]

    def solve(self, *, method: str = "lm", x0=None, **options):
        """scipy.optimize.least_squares on the scaled varying parameters; returns (x, cost, result)."""
        x_full = (self.x0 if x0 is None else np.asarray(x0, float)).copy()
        s = self.scale[self.free]

        def fun(z):
            x = x_full.copy()
            x[self.free] = z * s
            return self.residuals(x)

        def jac(z):
            x = x_full.copy()
            x[self.free] = z * s
            return self.jacobian(x) * s

        result = least_squares(fun, x_full[self.free] / s, jac=jac, method=method, **options)
        x = x_full.copy()
        x[self.free] = result.x * s
        return x, float(result.cost), result
