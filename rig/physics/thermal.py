"""Oil temperature of the vane damper on the bench, held by the bench's temperature control.

The energy the damper dissipates heats its oil and housing (heat capacity C); the bench's
temperature control takes heat away in proportion to the deviation from its set point
(conductance G, a proportional controller acting on a heat exchanger)::

    C dT/dt = P(t) - G (T - T_set)

The paper reports the oil temperature as a test condition (Section 4.1) and that "the
cylinder wall temperature did not rise" in the stiffness test; the law is ours. Between
runs the bench conditions the oil to the set point, so each run starts at T_set.

Reference: see :mod:`isu_bench.rig.physics`.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter


def oil_temperature(power, *, dt, set_point, heat_capacity, conductance, initial=None):
    """Oil temperature under dissipated power P(t), exact for P held over each step [C].

    The linear equation is integrated with its exact zero-order-hold discretisation as a
    first-order recursive filter, so a whole run costs one vectorised pass.

    Parameters
    ----------
    power : array_like
        Power dissipated into the oil at each sample [W].
    dt : float
        Sample interval [s].
    set_point : float
        Set point of the bench's temperature control [C].
    heat_capacity : float
        Heat capacity of oil and housing [J/K].
    conductance : float
        Heat taken away per kelvin above the set point [W/K].
    initial : float, optional
        Temperature at the first sample [C]; the set point when omitted.

    Returns
    -------
    numpy.ndarray
        Oil temperature at each sample [C]; sample k is the temperature at the start of
        interval k.
    """
    power = np.asarray(power, dtype=float)
    decay = np.exp(-conductance * dt / heat_capacity)
    gain = (1.0 - decay) / conductance
    start = (set_point if initial is None else initial) - set_point
    # x[k+1] = decay x[k] + gain P[k]; report x[k] (temperature at the start of interval k)
    x_next, _ = lfilter([gain], [1.0, -decay], power, zi=[decay * start])
    x = np.empty_like(power)
    if x.size:
        x[0] = start
        x[1:] = x_next[:-1]
    return set_point + x
