"""A parameter as a law of a numeric condition (a control current): its nodes, its value, its gradient.

A run's parameter may depend on a number the run states (a damper's control current): per
parameter, a *law* says how. Every law is written in the parameter's own values at a few
*nodes* (conditions the fit was given), so that its coefficients carry the parameter's unit and
its physical bounds (a law's coefficient is the parameter at a node, bounded as the parameter
is):

- ``shared``: one value for every condition (one node);
- ``independent`` (the default): one value per condition fitted, every condition a node; it
  predicts no other condition;
- ``interpolate``: fitted as ``independent``; between the nodes it is the monotone cubic
  (PCHIP, Fritsch-Carlson) through them, so a condition inside the fitted range is predicted;
  outside it is refused;
- ``linear``: the straight line through the values at the lowest and highest node;
- ``quadratic``: the parabola through the values at the lowest, a middle and the highest node;
- ``exponential``: ``p(I) = a exp(b I)`` written as ``p_lo (p_hi / p_lo)^s`` with
  ``s = (I - I_lo) / (I_hi - I_lo)``, positive values only.

``linear``, ``quadratic`` and ``exponential`` are formulas: they predict any condition, also
outside the fitted range (extrapolation, which :func:`Law.extrapolates` tells). Knows no damper:
errors are ``ValueError`` with the reason; the caller names the parameter and the files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

LAWS = ("independent", "shared", "interpolate", "linear", "quadratic", "exponential")
DEFAULT_LAW = "independent"
TOLERANCE = 1e-9  # two conditions closer than this are one


@dataclass(frozen=True)
class Law:
    """One parameter's law over the conditions it was fitted at (see the module notes).

    Attributes
    ----------
    name : str
        One of :data:`LAWS`.
    nodes : tuple of float or None
        The conditions whose values are the law's coefficients (``(None,)``: a shared
        parameter of runs that state no condition).
    levels : tuple of float or None
        Every condition fitted, in increasing order.
    """

    name: str
    nodes: tuple
    levels: tuple

    @classmethod
    def over(cls, name: str, levels) -> "Law":
        """The law ``name`` over the fitted conditions ``levels`` (None: a run stating none)."""
        if name not in LAWS:
            raise ValueError(f"no law {name!r}; the laws are {', '.join(LAWS)}")
        known = sorted({float(v) for v in levels if v is not None})
        unknown = any(v is None for v in levels)
        if unknown and known:
            raise ValueError("some runs state the condition and others do not")
        if unknown:
            if name not in ("independent", "shared", "interpolate"):
                raise ValueError(f"a {name} law needs each run's number (a control current), and the runs state none")
            return cls(name, (None,), (None,))
        levels = _distinct(known)
        if name == "shared":
            return cls(name, (levels[0],), levels)
        if name in ("independent", "interpolate"):
            return cls(name, levels, levels)
        need = {"linear": 2, "exponential": 2, "quadratic": 3}[name]
        if len(levels) < need:
            raise ValueError(f"a {name} law needs runs at {need} conditions or more, and they are at "
                             f"{', '.join(f'{v:g}' for v in levels)}")
        if name == "quadratic":
            middle = min(levels[1:-1], key=lambda v: abs(v - 0.5 * (levels[0] + levels[-1])))
            return cls(name, (levels[0], middle, levels[-1]), levels)
        return cls(name, (levels[0], levels[-1]), levels)

    @property
    def size(self) -> int:
        return len(self.nodes)

    def extrapolates(self, condition) -> bool:
        """Whether ``condition`` lies outside the fitted conditions' range."""
        if condition is None or self.levels == (None,):
            return False
        return not (self.levels[0] - TOLERANCE <= condition <= self.levels[-1] + TOLERANCE)

    def evaluate(self, node_values, condition) -> tuple[float, np.ndarray]:
        """``(p(condition), dp / d node_values)`` from the node values (see the module notes)."""
        c = np.asarray(node_values, dtype=float)
        n = self.size
        if c.shape != (n,):
            raise ValueError(f"a {self.name} law over {n} node(s) takes {n} value(s)")
        if self.nodes == (None,) or self.name == "shared":
            if condition is None and self.nodes != (None,):
                raise ValueError("the run states no condition, and the law was fitted at stated conditions")
            return float(c[0]), np.ones(1)
        if condition is None:
            raise ValueError(f"a {self.name} law needs the run's condition, and the run states none")
        at = _index(self.nodes, condition)
        if self.name in ("independent", "interpolate"):
            if at is not None:
                grad = np.zeros(n)
                grad[at] = 1.0
                return float(c[at]), grad
            if self.name == "independent":
                raise ValueError(f"fitted independently at {', '.join(f'{v:g}' for v in self.nodes)}, so it has no "
                                 f"value at {condition:g}; a law (interpolate, linear, quadratic, exponential) predicts one")
            if self.extrapolates(condition):
                raise ValueError(f"{condition:g} lies outside the fitted {self.nodes[0]:g} to {self.nodes[-1]:g}, where "
                                 f"the interpolation has no data; a formula law (linear, quadratic, exponential) "
                                 f"extrapolates")
            if n == 1:
                return float(c[0]), np.ones(1)
            grad = np.empty(n)
            x = np.asarray(self.nodes)
            value = float(PchipInterpolator(x, c)(condition))
            for j in range(n):  # PCHIP's slopes depend on the values: its gradient by differences
                h = 1e-7 * max(abs(c[j]), 1e-12)
                up, down = c.copy(), c.copy()
                up[j] += h
                down[j] -= h
                grad[j] = (PchipInterpolator(x, up)(condition) - PchipInterpolator(x, down)(condition)) / (2 * h)
            return value, grad
        if self.name == "linear":
            lo, hi = self.nodes
            s = (condition - lo) / (hi - lo)
            grad = np.array([1.0 - s, s])
            return float(grad @ c), grad
        if self.name == "quadratic":
            x0, x1, x2 = self.nodes
            grad = np.array([(condition - x1) * (condition - x2) / ((x0 - x1) * (x0 - x2)),
                             (condition - x0) * (condition - x2) / ((x1 - x0) * (x1 - x2)),
                             (condition - x0) * (condition - x1) / ((x2 - x0) * (x2 - x1))])
            return float(grad @ c), grad
        lo, hi = self.nodes  # exponential
        if np.any(c <= 0):
            raise ValueError("an exponential law takes positive values only")
        s = (condition - lo) / (hi - lo)
        value = float(c[0] ** (1.0 - s) * c[1] ** s)
        return value, np.array([(1.0 - s) * value / c[0], s * value / c[1]])

    def start(self, values: dict) -> np.ndarray:
        """Node values that fit per-condition values ``{condition: value}`` best (least squares)."""
        conditions = list(values)
        y = np.array([values[k] for k in conditions], dtype=float)
        if self.nodes == (None,) or self.name == "shared":
            return np.array([float(np.mean(y))])
        if self.name in ("independent", "interpolate"):
            return np.array([values[min(conditions, key=lambda k: abs(k - node))] for node in self.nodes], dtype=float)
        if self.name == "exponential":
            if np.all(y > 0):
                A = np.array([self.evaluate(np.ones(self.size), k)[1] for k in conditions])  # log-linear in the nodes
                return np.exp(np.linalg.lstsq(A, np.log(y), rcond=None)[0])
            return np.full(self.size, max(float(np.mean(np.abs(y))), 1e-12))
        A = np.array([self.evaluate(np.zeros(self.size), k)[1] for k in conditions])
        return np.linalg.lstsq(A, y, rcond=None)[0]

    def formula(self) -> str:
        """The law in words, for the fit record."""
        nodes = ", ".join("none" if v is None else f"{v:g}" for v in self.nodes)
        return {
            "independent": f"one value per condition ({nodes})",
            "shared": "one value for every condition",
            "interpolate": f"one value per condition ({nodes}), monotone cubic (PCHIP) between them",
            "linear": f"straight line through the values at {nodes}",
            "quadratic": f"parabola through the values at {nodes}",
            "exponential": f"a exp(b I) through the values at {nodes}",
        }[self.name]

    def to_dict(self) -> dict:
        return {"law": self.name, "nodes": list(self.nodes), "levels": list(self.levels), "formula": self.formula()}

    @classmethod
    def from_dict(cls, d: dict) -> "Law":
        as_tuple = lambda xs: tuple(None if v is None else float(v) for v in xs)  # noqa: E731
        return cls(d["law"], as_tuple(d["nodes"]), as_tuple(d["levels"]))


def _distinct(values) -> tuple:
    out = []
    for v in sorted(values):
        if not out or v - out[-1] > TOLERANCE:
            out.append(v)
    return tuple(out)


def _index(nodes, condition):
    for j, node in enumerate(nodes):
        if node is not None and abs(node - condition) <= TOLERANCE:
            return j
    return None
