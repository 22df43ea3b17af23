"""``damping``: the damping test of Section 4.1 (1) of [1], the wheel driven sinusoidally at each oil temperature and current.

Every temperature x control current x frequency (the paper's 4 x 6 x 1: 30, 50, 80 and 140 C,
0 to 1.5 A, +-80 mm at 0.955 Hz), 10 cycles of which the first is a fade-in. The twin's force is
the spring (elastic and loss part), the damper, the seal friction and the stops at the wheel; the
damper's oil heats with the power it dissipates (:func:`isu_bench.rig.programs.simulation.damping_signals`).
Table 9 is read off these runs at mid-stroke (:mod:`isu_bench.rig.readoff`).
"""

from __future__ import annotations

from isu_bench.rig.paper import test_conditions
from isu_bench.rig.programs.base import MotionProgram
from isu_bench.rig.runspec import DAMPING_PRECHARGE_MAIN_MPA, RunSpec, sub_precharge_default


def damping_plan(*, temperatures=None, currents=None, amplitude_mm=None, frequencies=None, cycles=10,
                 precharge_main_MPa=DAMPING_PRECHARGE_MAIN_MPA, precharge_sub_MPa=None) -> list[RunSpec]:
    """The damping test of Section 4.1: every temperature x current x frequency (defaults: the paper's 4 x 6 x 1)."""
    d = test_conditions()["damping"]
    temps = d["temperatures_C"] if temperatures is None else temperatures
    curr = d["currents_A"] if currents is None else currents
    freqs = [d["frequency_Hz"]] if frequencies is None else frequencies
    return [
        RunSpec(
            "damping",
            temperature_C=float(t),
            current_A=float(i),
            amplitude_mm=float(d["amplitude_mm"] if amplitude_mm is None else amplitude_mm),
            frequency_Hz=float(fr),
            precharge_main_MPa=float(precharge_main_MPa),
            precharge_sub_MPa=float(sub_precharge_default() if precharge_sub_MPa is None else precharge_sub_MPa),
            cycles=int(cycles),
        )
        for t in temps
        for i in curr
        for fr in freqs
    ]


class Damping(MotionProgram):
    name = "damping"
    title = "damping test: the wheel driven sinusoidally at each oil temperature and control current (Section 4.1 (1))"
    measures = "damper"
    takes = frozenset({"temperatures", "currents", "frequencies", "amplitude_mm", "cycles"})
    readoff = True
    fit_columns = ("time_s", "stroke_mm", "force_kN", "velocity_mm_s", "temperature_C", "current_A", "setting",
                   "p_main_MPa")
    min_rate_hz = 10.0
    conditions = ("current_A", "temperature_C", "setting")

    def plan(self, *, temperatures=None, currents=None, frequencies=None, amplitude_mm=None, cycles=None):
        return damping_plan(temperatures=temperatures, currents=currents, frequencies=frequencies,
                            amplitude_mm=amplitude_mm, cycles=10 if cycles is None else cycles)

    def stem(self, spec) -> str:
        base = f"damping_T{spec.temperature_C:05.1f}C_I{spec.current_A:.2f}A_F{spec.frequency_Hz:.3f}Hz"
        extra = "" if spec.amplitude_mm == test_conditions()["damping"]["amplitude_mm"] else f"_A{spec.amplitude_mm:g}mm"
        if (spec.precharge_main_MPa, spec.precharge_sub_MPa) != (DAMPING_PRECHARGE_MAIN_MPA, sub_precharge_default()):
            extra += f"_P{spec.precharge_main_MPa:g}-{spec.precharge_sub_MPa:g}MPa"
        return (base + extra).replace(".0C", "C")

    def signals(self, isu, spec, t, rate_hz, thermal_model):
        from isu_bench.rig.programs.simulation import motion_signals

        return motion_signals(isu, self, spec, rate_hz, thermal_model, damper=True)


PROGRAM = Damping()
