"""The gas spring's loss: the decoupled spring's loop against the gas's own energy balance, solved apart.

The thermal model behind the complex polytropic index is the gas's energy balance with
Newton cooling to its wall, ``dT/dt = -(gamma - 1) T dV/dt / V - (T - T_w) / tau``. Here it is
integrated as an ODE (scipy), independently of the twin's closed form, for the main gas of
the stiffness test's runs whose stroke never reaches the sub chamber (5.5 and 7.1 MPa), and
the work it dissipates per cycle, -loop p dV, is compared with the area of the twin's loop
less the seal friction's.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from isu_bench.rig.model import Isu
from isu_bench.rig.programs import simulate
from isu_bench.rig.programs.stiffness import stiffness_plan
from isu_bench.rig.runspec import wheel_motion
from isu_bench.rig.unit import load_unit


@pytest.fixture(scope="module")
def isu():
    return Isu(load_unit())


def loop_area(force, stroke) -> float:
    """Area of a loop of samples, closed from the last sample back to the first (a period need not be whole samples) [J]."""
    return float(np.trapezoid(np.r_[force, force[:1]], np.r_[stroke, stroke[:1]]))


def last_cycle(run):
    c = run.columns
    t = c["time_s"]
    keep = t >= t[-1] - 1.0 / run.spec.frequency_Hz - 1e-9
    return {k: v[keep] for k, v in c.items()}


def thermal_model_loss(isu, spec, t_end):
    """-loop p dV of the main gas over the run's last cycle, from the energy balance ODE [J]."""
    g = isu.unit.gas_spring
    area = isu.piston_area
    v_m0 = np.pi * g.d_qz**2 / 4 * g.h_main  # gas volume at the pre-charge (full rebound)
    v_c = v_m0 - area * float(isu.piston_travel(0.0))  # at the centre, where the gas is at the wall temperature
    p_c = spec.precharge_main_MPa * 1e6 * v_m0 / v_c  # Boyle from the pre-charge

    def volume(f):
        return v_m0 - area * isu.piston_travel(f)

    def rhs(t, y):
        f, v = (float(a[0]) for a in wheel_motion(spec, np.array([t])))
        v_dot = -area * float(isu.motion_ratio(f)) * v
        return [-(g.gamma - 1.0) * y[0] * v_dot / float(volume(f)) - (y[0] - 1.0) / g.thermal_time_constant]

    period = 1.0 / spec.frequency_Hz
    t = np.linspace(t_end - period, t_end, 4001)
    sol = solve_ivp(rhs, (0.0, t_end), [1.0], t_eval=t, rtol=1e-10, atol=1e-12, max_step=period / 200)
    f, _ = wheel_motion(spec, t)
    V = volume(f)
    p = p_c * v_c / V * sol.y[0]  # p V = m R T, fixed at the centre
    return -loop_area(p, V)


def friction_by_hand(isu, d):
    """The seal friction's law written out: [F_c + dL/df (mu_p p A_seal + mu_g |F_lat|)] tanh(v / v_s) [N]."""
    fr = isu.unit.friction
    f, v, p = d["stroke_mm"] * 1e-3, d["velocity_mm_s"] * 1e-3, d["p_main_MPa"] * 1e6
    load = fr.pressure_coefficient * fr.seal_area * p + fr.side_load_coefficient * np.abs(isu.side_load(f, p))
    return (fr.coulomb_force + isu.motion_ratio(f) * load) * np.tanh(v / fr.smoothing_speed)


@pytest.mark.parametrize("precharge, frequency", [(7.1, 0.1), (5.5, 0.1), (7.1, 0.02), (7.1, 0.955)])
def test_decoupled_spring_loop_less_friction_is_the_thermal_models_loss(isu, precharge, frequency):
    spec = next(s for s in stiffness_plan() if s.precharge_main_MPa == precharge and s.frequency_Hz == frequency)
    run = simulate(isu, spec, noise=0.0)
    d = last_cycle(run)
    f = d["stroke_mm"] * 1e-3
    assert np.max(d["p_main_MPa"]) * 1e6 < spec.precharge_sub_MPa * 1e6  # the sub chamber never joins
    loop = loop_area(d["force_kN"] * 1e3, f)  # J, counter-clockwise positive
    friction = loop_area(friction_by_hand(isu, d), f)
    loss = thermal_model_loss(isu, spec, float(d["time_s"][-1]))
    assert loss > 0
    assert loop - friction == pytest.approx(loss, rel=0.01)  # measured: within 0.3 %


def test_at_0_1_hz_the_loop_less_four_friction_amplitudes_is_the_loss_within_3_percent(isu):
    # the floor's form: loop area - 4 F_c A, with F_c the friction at mid-stroke and A the amplitude
    spec = next(s for s in stiffness_plan() if s.precharge_main_MPa == 7.1 and s.frequency_Hz == 0.1)
    d = last_cycle(simulate(isu, spec, noise=0.0))
    f = d["stroke_mm"] * 1e-3
    loop = loop_area(d["force_kN"] * 1e3, f)
    def at_mid_stroke(direction):
        k = int(np.argmin(np.abs(f) + (np.sign(d["velocity_mm_s"]) != direction) * 1.0))
        return float(friction_by_hand(isu, {key: v[k : k + 1] for key, v in d.items()})[0])

    F_c = 0.5 * (at_mid_stroke(1) - at_mid_stroke(-1))  # the friction as the loop's half opening reads it
    rest = loop - 4 * F_c * spec.amplitude_mm * 1e-3
    loss = thermal_model_loss(isu, spec, float(d["time_s"][-1]))
    assert rest > 0
    assert rest == pytest.approx(loss, rel=0.03)  # measured: -1.8 % (the friction grows with the pressure along the stroke)


def test_the_loss_opens_the_loop_most_where_the_thermal_time_constant_says(isu):
    # the loss per cycle of the spring alone at +-90 mm: largest near 2 pi f tau = 1 among the paper's frequencies
    losses = {}
    for fr in (0.02, 0.1, 0.955, 1.952):
        spec = next(s for s in stiffness_plan() if s.precharge_main_MPa == 7.1 and s.frequency_Hz == fr)
        d = last_cycle(simulate(isu, spec, noise=0.0))
        f = d["stroke_mm"] * 1e-3
        losses[fr] = loop_area(d["force_kN"] * 1e3 - friction_by_hand(isu, d), f)
    assert max(losses, key=losses.get) == 0.1
    assert losses[0.02] < losses[0.1] and losses[0.955] < losses[0.1] and losses[1.952] < losses[0.955]
