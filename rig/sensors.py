"""The bench's channels: name, unit, SI factor, resolution and sensor noise.

One table for the whole project. The run files' columns, the quantisation of the twin's
outputs and the scaling of the CAN sample signals (rig/can/isu_bench.dbc) all follow it, so
that a run recorded over CAN and the same run simulated offline are the same numbers.

Resolutions are powers of ten so that a quantised value is written to CSV as its decimal
(rounded with :func:`numpy.round` to ``decimals`` places). The noise is white, Gaussian and
seeded; ``noise`` scales every channel's standard deviation (1 = the bench's sensors,
0 = ideal sensors: no noise and no quantisation).

The Gaussian draws are numpy's ziggurat on the run's generator, one block for every noisy
channel of a run (the same numbers, in the same order, as one call per channel, at less cost).
Cheaper generators were tried and left: a table of the normal's quantiles indexed by random
bytes (3x cheaper; the spring estimator's 95 % intervals then covered the truth in 89 % of
cases against 93-94 % with the ziggurat, two independent draw sets each, which no moment of
the draws explained) and the ziggurat on SFC64 (1.5x cheaper; other numbers for every seed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Channel:
    """One measured channel.

    Attributes
    ----------
    name : str
        Column name, the unit spelled in it (``force_kN``).
    si_factor : float
        Column unit per SI unit (``1e-3`` for kN from N).
    decimals : int
        Resolution as decimal places of the column unit (2 for 0.01 kN).
    noise_sd : float
        Sensor noise standard deviation at noise = 1, in the column unit.
    """

    name: str
    si_factor: float
    decimals: int
    noise_sd: float

    @property
    def resolution(self) -> float:
        return 10.0 ** (-self.decimals)


CHANNELS: dict[str, Channel] = {
    c.name: c
    for c in (
        Channel("time_s", 1.0, 6, 0.0),
        Channel("stroke_mm", 1e3, 2, 0.02),
        Channel("force_kN", 1e-3, 2, 0.02),
        Channel("velocity_mm_s", 1e3, 1, 0.5),
        Channel("temperature_C", 1.0, 1, 0.05),
        Channel("current_A", 1.0, 3, 0.001),
        Channel("p_main_MPa", 1e-6, 2, 0.01),
        Channel("p_sub_MPa", 1e-6, 2, 0.01),
        Channel("opening_mm", 1e3, 3, 0.0),
        Channel("dp_MPa", 1e-6, 3, 0.005),
        Channel("flow_l_min", 60e3, 2, 0.05),
    )
}

MOTION_COLUMNS = ("time_s", "stroke_mm", "force_kN", "temperature_C", "current_A")
MOTION_OPTIONAL = ("velocity_mm_s", "p_main_MPa", "p_sub_MPa")
VALVE_COLUMNS = ("opening_mm", "dp_MPa", "flow_l_min", "temperature_C")
VALVE_OPTIONAL = ("time_s",)


def standard_normal(rng: np.random.Generator, shape) -> np.ndarray:
    """Independent standard normal draws of ``shape``, in one call (row after row, as one call per row would draw them)."""
    return rng.standard_normal(shape)


def measure(si: dict[str, np.ndarray], *, noise: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """What the bench's sensors record of the true SI signals.

    Parameters
    ----------
    si : dict
        Column name -> true signal in SI units.
    noise : float
        Scale of the sensor noise; 0 for ideal sensors (no noise, no quantisation).
    rng : numpy.random.Generator
        Source of the noise (seeded by the caller); the noise of every noisy channel is drawn
        at once, in the order of ``si``.

    Returns
    -------
    dict
        Column name -> recorded values in the column's unit.
    """
    noisy = [name for name in si if noise > 0 and name != "time_s" and CHANNELS[name].noise_sd > 0]
    draws = dict(zip(noisy, standard_normal(rng, (len(noisy), np.size(si[noisy[0]])))) if noisy else ())
    out = {}
    for name, values in si.items():
        channel = CHANNELS[name]
        x = np.asarray(values, dtype=float) * channel.si_factor
        if name in draws:
            x = x + (noise * channel.noise_sd) * draws[name].reshape(x.shape)
        if noise > 0 or name == "time_s":
            x = np.round(x, channel.decimals)
        out[name] = x
    return out
