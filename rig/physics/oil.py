"""Oil viscosity and the temperature law of the damper coefficients (Section 2.2 of [1]).

The paper says that c_w, K_w and c_h grow with oil temperature because viscosity falls
(text after Eq. (43) and Table 4) but gives no law. We state one:

- the oil's kinematic viscosity follows Walther's equation (ASTM D341),
  ``log10(log10(nu + 0.7)) = A - B log10(T)``, nu in mm^2/s and T in kelvin, with A and B
  from the oil's viscosity at 40 and 100 C (its datasheet);
- each damper coefficient depends on temperature through viscosity only, as a quadratic in
  log-viscosity: ``ln c(T) = a0 + a1 L + a2 L^2`` with ``L = ln(nu(T_ref) / nu(T))``.
  a1 = 1, a2 = 0 is laminar (Poiseuille) flow, c ~ 1/nu; a1 = 0 is flow that does not
  feel viscosity (turbulent, inertial); a2 bends between the two.

:func:`fit_coefficient_law` fits the law to a table of calibrated coefficients; the twin
evaluates it at any temperature from 20 to 150 C. It is a least-squares fit, so a table of
three points or more need not lie on it exactly; :func:`law_deviation` says how far it is.

Reference: see :mod:`isu_bench.rig.physics`.
"""

from __future__ import annotations

import numpy as np

_KELVIN = 273.15
_MM2_PER_M2 = 1e6


def _walther_constants(nu40, nu100):
    def w(nu):
        return np.log10(np.log10(nu * _MM2_PER_M2 + 0.7))

    B = (w(nu40) - w(nu100)) / (np.log10(100.0 + _KELVIN) - np.log10(40.0 + _KELVIN))
    A = w(nu40) + B * np.log10(40.0 + _KELVIN)
    return A, B


def kinematic_viscosity(temperature, *, nu40, nu100):
    """Oil kinematic viscosity against temperature, Walther's equation (ASTM D341) [m^2/s].

    Parameters
    ----------
    temperature : array_like
        Oil temperature [C].
    nu40, nu100 : float
        Kinematic viscosity at 40 C and at 100 C [m^2/s], from the oil's datasheet.
    """
    A, B = _walther_constants(nu40, nu100)
    T = np.asarray(temperature, dtype=float) + _KELVIN
    return (10.0 ** (10.0 ** (A - B * np.log10(T))) - 0.7) / _MM2_PER_M2


def log_fluidity(temperature, *, nu40, nu100, reference_temperature):
    """L = ln(nu(T_ref) / nu(T)), the variable of the coefficient law [-]."""
    nu = kinematic_viscosity(temperature, nu40=nu40, nu100=nu100)
    nu_ref = kinematic_viscosity(reference_temperature, nu40=nu40, nu100=nu100)
    return np.log(nu_ref / nu)


def coefficient_at(temperature, law, *, nu40, nu100, reference_temperature):
    """A damper coefficient at any oil temperature from its law ``ln c = sum a_j L^j``.

    Parameters
    ----------
    temperature : array_like
        Oil temperature [C].
    law : sequence of float
        Coefficients a0, a1, a2, ... of the polynomial in L (lowest order first).
    nu40, nu100 : float
        The oil's viscosity at 40 and 100 C [m^2/s].
    reference_temperature : float
        T_ref of L [C].

    Returns
    -------
    numpy.ndarray
        The coefficient, in the unit of the table the law was fitted to.
    """
    return coefficients_at(temperature, [law], nu40=nu40, nu100=nu100, reference_temperature=reference_temperature)[0]


def coefficients_at(temperature, laws, *, nu40, nu100, reference_temperature):
    """Several coefficients' laws at once (the viscosity is evaluated once); returns a tuple."""
    L = log_fluidity(temperature, nu40=nu40, nu100=nu100, reference_temperature=reference_temperature)
    return tuple(np.exp(np.polynomial.polynomial.polyval(L, np.asarray(law, dtype=float))) for law in laws)


def fit_coefficient_law(temperatures, values, *, nu40, nu100, reference_temperature, degree=2):
    """Fit ``ln c = a0 + a1 L + a2 L^2`` to a table of coefficients by least squares.

    Parameters
    ----------
    temperatures : array_like
        Table temperatures [C].
    values : array_like
        The coefficient at those temperatures, all positive.
    degree : int, keyword-only
        Polynomial degree, lowered to len(table) - 1 for short tables.

    Returns
    -------
    numpy.ndarray
        a0, a1, ... (lowest order first).
    """
    values = np.asarray(values, dtype=float)
    if np.any(~np.isfinite(values)) or np.any(values <= 0):
        raise ValueError("the coefficient law needs positive, finite values")
    L = log_fluidity(temperatures, nu40=nu40, nu100=nu100, reference_temperature=reference_temperature)
    degree = min(degree, len(values) - 1)
    return np.polynomial.polynomial.polyfit(L, np.log(values), degree)


def law_deviation(temperatures, values, law, *, nu40, nu100, reference_temperature):
    """Largest relative deviation of the law from the table it was fitted to [-]."""
    fitted = coefficient_at(temperatures, law, nu40=nu40, nu100=nu100, reference_temperature=reference_temperature)
    return float(np.max(np.abs(fitted / np.asarray(values, dtype=float) - 1.0)))
