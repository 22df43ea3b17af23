"""``stiffness``: the stiffness test of Section 4.1 (2) of [1], the gas spring's loops with the damper decoupled.

Every main pre-charge x frequency (the paper's 4 x 4: 5.5, 7.1, 8.8 and 9.5 MPa, 0.02 to
1.952 Hz; sub chamber 11 MPa), +-90 mm (the paper does not state it), 3 cycles, at one oil
temperature. The vane damper is decoupled from the elbow ("the dynamic characteristic without
damping"), so the twin's force is the spring (elastic and loss part), the seal friction and the
stops; the gas's complex polytropic index follows the frequency.
"""

from __future__ import annotations

from isu_bench.rig.errors import ProgramError
from isu_bench.rig.paper import test_conditions
from isu_bench.rig.programs.base import MotionProgram
from isu_bench.rig.runspec import RunSpec, sub_precharge_default

TEMPERATURE_C = 20.0  # ambient; the paper does not state it
AMPLITUDE_MM = 90.0  # the paper does not state it; 90 of the 100 mm each side


def stiffness_plan(*, precharges=None, frequencies=None, amplitude_mm=AMPLITUDE_MM, cycles=3,
                   precharge_sub_MPa=None, temperature_C=TEMPERATURE_C) -> list[RunSpec]:
    """The stiffness test of Section 4.1: every main pre-charge x frequency (defaults: the paper's 4 x 4)."""
    s = test_conditions()["stiffness"]
    pre = s["precharges_main_MPa"] if precharges is None else precharges
    freqs = s["frequencies_Hz"] if frequencies is None else frequencies
    return [
        RunSpec(
            "stiffness",
            temperature_C=float(temperature_C),
            amplitude_mm=float(amplitude_mm),
            frequency_Hz=float(fr),
            precharge_main_MPa=float(p),
            precharge_sub_MPa=float(s["precharge_sub_MPa"] if precharge_sub_MPa is None else precharge_sub_MPa),
            cycles=int(cycles),
        )
        for p in pre
        for fr in freqs
    ]


class Stiffness(MotionProgram):
    name = "stiffness"
    title = "stiffness test: the gas spring's loops per main pre-charge and frequency, the damper decoupled (Section 4.1 (2))"
    measures = "spring"
    takes = frozenset({"temperatures", "precharges", "frequencies", "amplitude_mm", "cycles"})
    fit_columns = ("time_s", "stroke_mm", "force_kN", "velocity_mm_s", "temperature_C", "p_main_MPa", "p_sub_MPa")
    min_rate_hz = 1.0
    required_conditions = ("precharge_main_MPa",)  # the pre-charge is the test's condition: never the unit's assumed

    def plan(self, *, temperatures=None, precharges=None, frequencies=None, amplitude_mm=None, cycles=None):
        extra = {} if amplitude_mm is None else {"amplitude_mm": amplitude_mm}
        if temperatures is not None:
            if len(temperatures) != 1:
                raise ProgramError("a stiffness campaign is run at one oil temperature", condition="temperature_C")
            extra["temperature_C"] = temperatures[0]
        return stiffness_plan(precharges=precharges, frequencies=frequencies, cycles=3 if cycles is None else cycles,
                              **extra)

    def stem(self, spec) -> str:
        extra = "" if spec.amplitude_mm == AMPLITUDE_MM else f"_A{spec.amplitude_mm:g}mm"
        extra += "" if spec.precharge_sub_MPa == sub_precharge_default() else f"_S{spec.precharge_sub_MPa:g}MPa"
        extra += "" if spec.temperature_C == TEMPERATURE_C else f"_T{spec.temperature_C:g}C"
        return f"stiffness_P{spec.precharge_main_MPa:04.1f}MPa_F{spec.frequency_Hz:.3f}Hz{extra}"

    def signals(self, isu, spec, t, rate_hz, thermal_model):
        from isu_bench.rig.programs.simulation import motion_signals

        return motion_signals(isu, self, spec, rate_hz, thermal_model, damper=False)


PROGRAM = Stiffness()
