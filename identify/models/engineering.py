"""What a suspension engineer compares of a damper fit: equivalent damping and forces at stated speeds.

A damper model's fitted parameters are in SI and in the model's own terms (a laminar gap
coefficient in m^3/(s Pa), a knee velocity, an exponent); an engineer compares dampers by
numbers of one kind. For every group of a damper fit (a temperature bin and a control current
of the ISU's vane damper; a setting and a temperature bin of a generic model) this module
computes, from the group's force-velocity curve at the wheel ``F(v)`` (compression positive;
the damping force and the friction, no constant force and no stiffness, as a dyno sheet plots
it):

- the **equivalent damping coefficient** at the group's peak speed ``V`` [N s/m]: the linear
  damper that dissipates the same energy per cycle of a sinusoidal stroke with peak velocity
  ``V`` (the energy-equivalent viscous damping of a harmonic excitation),
  ``c_eq = E / (pi omega A^2) = (1 / (pi V)) * integral_0^(2 pi) F(V cos t) cos t dt``, by the
  trapezoidal rule on :data:`QUADRATURE` points (exact to rounding for the periodic integrand);
- the **force** at each of :data:`REFERENCE_SPEEDS` and at the group's peak speed, in
  compression (``+v``) and in rebound (``-v``, a negative force) [N], and whether the runs reached
  that speed in that direction (else the value is the model's extrapolation);

each with its standard error by the delta method (central differences through the same curve,
with the fit's covariance; a parameter held fixed without an uncertainty counts as exact) and
its relative standard error.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.core.numbers import rounded

REFERENCE_SPEEDS = (0.1, 0.3, 0.5)  # m/s: stated speeds every damper's forces are given at
QUADRATURE = 720  # points over a cycle for the equivalent damping
TEXT = ("c_eq: the linear damper that dissipates the same energy per cycle of a sinusoidal stroke with peak velocity "
        "speed_m_s, c_eq = (1/(pi V)) * integral over a cycle of F(V cos t) cos t dt [N s/m]; forces: the model's force at "
        "the wheel at each speed, compression (+v) and rebound (-v, negative), damping plus friction, no constant force or "
        "stiffness [N]; within_data: the runs reached that speed in that direction. Standard errors by the delta method.")


def quantity(value: float, stderr: float | None, unit: str) -> dict:
    """fit.json's record of a derived quantity: its SI value, standard error and relative standard error."""
    rel = None if stderr is None or not value else abs(stderr / value)
    return {"value": rounded(value), "stderr": rounded(stderr), "relative_stderr": rounded(rel, 4), "unit": unit}


def _values(curve, x: np.ndarray, peak_speed: float, speeds: np.ndarray) -> np.ndarray:
    """[c_eq, F(+s), F(-s) for s in speeds] for parameters ``x``."""
    theta = np.linspace(0.0, 2 * np.pi, QUADRATURE, endpoint=False)
    v = np.concatenate([peak_speed * np.cos(theta), speeds, -speeds])
    F = np.asarray(curve(x, v), dtype=float)
    n = theta.size
    c_eq = 2.0 * float(np.mean(F[:n] * np.cos(theta))) / peak_speed
    return np.concatenate([[c_eq], F[n:]])


def engineering(curve, x, covariance, indices, scales, *, peak_speed: float, reach: tuple[float, float]) -> dict:
    """The group's equivalent damping and forces (see the module notes).

    Parameters
    ----------
    curve : callable
        ``curve(x, v) -> F``: the group's force at the wheel [N] at speeds ``v`` [m/s] for the fit's
        parameter vector ``x``.
    x : numpy.ndarray
        The fitted parameters.
    covariance : numpy.ndarray or None
        Their covariance, restricted to ``indices`` (None: no standard errors).
    indices : sequence of int
        The parameters the curve depends on.
    scales : sequence of float
        Their typical sizes (the step of the differences).
    peak_speed : float
        The group's peak stroke velocity [m/s], where ``c_eq`` is taken.
    reach : (float, float)
        The fastest the runs went in compression and in rebound [m/s] (both positive).
    """
    x = np.asarray(x, dtype=float)
    # the peak speed itself, not rounded: rounded up it would lie beyond the data it was read from
    speeds = np.array(sorted({*REFERENCE_SPEEDS, float(peak_speed)}))
    q = _values(curve, x, peak_speed, speeds)
    se = None
    if covariance is not None:
        G = np.empty((q.size, len(indices)))
        for j, (i, scale) in enumerate(zip(indices, scales)):
            h = 1e-6 * max(abs(x[i]), scale)
            up, down = x.copy(), x.copy()
            up[i] += h
            down[i] -= h
            G[:, j] = (_values(curve, up, peak_speed, speeds) - _values(curve, down, peak_speed, speeds)) / (2 * h)
        C = np.nan_to_num(np.asarray(covariance, dtype=float))
        se = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, C, G), 0.0))
    err = (lambda k: None) if se is None else (lambda k: float(se[k]))
    n = speeds.size
    forces = []
    for k, s in enumerate(speeds):
        for direction, index, limit in (("compression", 1 + k, reach[0]), ("rebound", 1 + n + k, reach[1])):
            forces.append({"speed_m_s": rounded(float(s)), "direction": direction, **quantity(q[index], err(index), "N"),
                           "within_data": bool(s <= limit * (1 + 1e-6))})
    return {"peak_speed_m_s": rounded(peak_speed),
            "equivalent_damping": quantity(q[0], err(0), "N s/m") | {"speed_m_s": rounded(peak_speed)},
            "forces": forces}


def section(rows: list[dict]) -> dict:
    """fit.json's ``engineering`` entry of a damper section: the rows, the reference speeds and what they mean."""
    return {"reference_speeds_m_s": list(REFERENCE_SPEEDS), "text": TEXT, "groups": rows}
