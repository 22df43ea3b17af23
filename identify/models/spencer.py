"""``spencer``: the modified Bouc-Wen model of an MR damper, with its internal dashpot (Spencer et al. 1997).

B. F. Spencer Jr., S. J. Dyke, M. K. Sain and J. D. Carlson, "Phenomenological model for
magnetorheological dampers", J. Eng. Mech. 123(3), 1997, Eq. (10)-(12): a Bouc-Wen element and
a dashpot c0 in parallel, in series with a dashpot c1, an accumulator spring k1 across all::

    F  = c1 dy/dt + k1 (x - x0)
    dy/dt = (alpha z + c0 dx/dt + k0 (x - y)) / (c0 + c1)
    dz/dt = -gamma |dx/dt - dy/dt| z |z|^(n-1) - beta (dx/dt - dy/dt) |z|^n + A (dx/dt - dy/dt)

The internal dashpot c1 gives the roll-off of the force at low velocity that the simple
Bouc-Wen model misses. Written with the deflection ``d = x - y`` of k0 and the normalised
state ``w = z / z_max`` (:mod:`isu_bench.identify.models.bouc_wen`: the same trade-off fixes
A = 1, the same F_y, x_y, b, n)::

    u  = dd/dt = (c1 v - F_y w - k0 d) / (c0 + c1)
    dw/dt = (u - (1 - b) |u| w |w|^(n-1) - b u |w|^n) / x_y
    F  = c1 (v - u) + k x + F_0

with ``k = k1`` and ``F_0 = -k1 x0`` (x0 and an offset are one constant: fitted as F_0). In
Spencer's paper alpha, c0 and c1 follow the current (``alpha = alpha_a + alpha_b u`` and so on):
give them laws (``--law``) to predict other currents. States (w, d), ROS2 with substeps as for
Bouc-Wen, stiffness ``n |u| (|1 - b| + |b|) / x_y + F_y / ((c0 + c1) x_y) + k0 / (c0 + c1)``. No backbone:
the dashpots are linear as in the paper, and no Coulomb friction (the Bouc-Wen element is one).

Start values: the simple Bouc-Wen model's with a linear backbone (slope C), then
``c1 = rho c0``, ``c0 = C (1 + rho)/rho``, ``F_y`` scaled by ``(1 + rho)/rho``, rho large
enough that ``F_y / (c0 + c1)`` is a twentieth of the typical speed: the model starts next to
the simple Bouc-Wen one and the fit moves c1 to where the data put the roll-off.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.models.bouc_wen import FIXED, HYSTERESIS, classical, hysteresis_rate, hysteresis_start, ros2
from isu_bench.identify.models import dynamic_summary
from isu_bench.identify.models.dynamic import DynamicEstimator, DynamicKind
from isu_bench.identify.models.generic import COMMON
from isu_bench.identify.models.registry import Model, ParameterInfo

TARGET = 0.25
DASHPOTS = (
    ParameterInfo("c0", "N s/m", "dashpot in parallel with the Bouc-Wen element (post-yield viscosity)", 0.0, 1e8),
    ParameterInfo("c1", "N s/m", "internal dashpot in series (the low-velocity roll-off)", 1.0, 1e9),
    ParameterInfo("k0", "N/m", "stiffness in parallel with the Bouc-Wen element", 0.0, 1e8),
)


def _relative_rate(w, d, v, p):
    return (p["c1"] * v - p["F_y"] * w - p["k0"] * d) / (p["c0"] + p["c1"])


def _rates(s, v, p):
    w, d = s
    u = _relative_rate(w, d, v, p)
    return [hysteresis_rate(w, u, p), u]


def make_step(backbone: str):
    def step(x, u0, u1, h, p, c):
        return ros2(lambda s, v: _rates(s, v, p), x, u0["speed"], u1["speed"], h)
    return step


def make_output(backbone: str):
    def output(x, u, p, c):
        v = u["speed"]
        return p["c1"] * (v - _relative_rate(x[0], x[1], v, p)) + p["k"] * u["stroke"] + p["F_0"]
    return output


def spencer_start(backbone: str, data, static: dict) -> dict:
    bw = hysteresis_start("linear", data, static)
    C = max(0.5 * (bw.get("C_c", 0.0) + bw.get("C_r", 0.0)), 1.0)
    v_typ = float(np.sqrt(np.mean(np.concatenate([r.speed for r in data.runs]) ** 2))) or 1e-3
    rho = max(10.0, 20.0 * bw["F_y"] / (C * v_typ))
    start = {key: bw[key] for key in ("x_y", "n", "b", "F_0", "k")}
    start["F_y"] = bw["F_y"] * (1.0 + rho) / rho
    start["c0"] = C * (1.0 + rho) / rho
    start["c1"] = rho * start["c0"]
    start["k0"] = 1e-3 * start["F_y"] / max(start["x_y"], 1e-9)
    return start


def stiffness(backbone: str, p: dict, run) -> float:
    c = p["c0"] + p["c1"]
    v = float(np.max(np.abs(run.speed)))
    return float(p["n"] * v * (abs(1.0 - p["b"]) + abs(p["b"])) / p["x_y"] + p["F_y"] / (c * p["x_y"]) + p["k0"] / c)


def literature(p: dict) -> dict:
    """Spencer's parameters at A = 1 (alpha, beta, gamma, n, c0, c1, k0, k1)."""
    return classical(p) | {"c0": p["c0"], "c1": p["c1"], "k0": p["k0"], "k1": p["k"]}


KIND = DynamicKind(
    name="spencer",
    states=2,
    inputs=("speed", "stroke"),
    own=(*HYSTERESIS, *DASHPOTS),
    uses_backbone=False,
    friction=False,
    step=make_step,
    output=make_output,
    start=spencer_start,
    stiffness=stiffness,
    target=TARGET,
    scheme=f"L-stable Rosenbrock ROS2 with substeps on (w, d), the speed linear in time between samples; substeps keep "
           f"stiffness x substep at most {TARGET:g}",
    fixed=(*FIXED[:2], "x0 and the offset are one constant: F_0 = -k1 x0", FIXED[2]),
    derived=literature,
)


class SpencerEstimator(DynamicEstimator):
    """:class:`~isu_bench.identify.models.dynamic.DynamicEstimator` of Spencer's model (its dashpots linear)."""

    kind = KIND

    def __init__(self, **settings):
        settings["backbone"] = "linear"  # Spencer's dashpots are linear; the static start fits a linear law
        super().__init__(**settings)


MODEL = Model(
    name="spencer",
    kind="damper",
    title="modified Bouc-Wen with an internal dashpot (Spencer et al. 1997), A fixed",
    description=("Spencer et al.'s (1997) modified Bouc-Wen model of an MR damper: a Bouc-Wen element and a dashpot c0 "
                 'in parallel, in series with a dashpot c1 (the roll-off of the force at low velocity), a spring k0 '
                 'across the element and an accumulator stiffness k. A fixed at 1 as for bouc-wen.'),
    equation="u = (c1 v - F_y w - k0 d)/(c0 + c1), dd/dt = u, dw/dt = (u - (1 - b)|u| w|w|^(n-1) - b u|w|^n)/x_y; "
             "F = c1 (v - u) + k x + F_0",
    parameters=(*HYSTERESIS, *DASHPOTS, *(c for c in COMMON if c.symbol != "F_c")),
    estimator=SpencerEstimator,
    summary=dynamic_summary.summary,
    dynamic=True,
)
