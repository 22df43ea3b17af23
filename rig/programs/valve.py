"""``valve``: the proportional valve on a flow bench, c_v against opening (Section 2.2 and Table 3 of [1]).

At each opening of Table 3 (0 to 4 mm) every pressure difference (1 to 10 MPa) is held for
``hold_s`` seconds; one run per oil temperature (by default the damping test's four). The twin's
flow is Eq. (38) with no temperature derating, as the paper says
(:func:`isu_bench.rig.programs.simulation.valve_signals`). Nothing moves the wheel.
"""

from __future__ import annotations

from isu_bench.rig.errors import ProgramError
from isu_bench.rig.paper import test_conditions
from isu_bench.rig.programs.base import Program
from isu_bench.rig.runspec import RunSpec
from isu_bench.rig.sensors import VALVE_COLUMNS, VALVE_OPTIONAL

DP_MPA = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)


def valve_plan(*, temperatures=None, openings=None, dp_MPa=DP_MPA, hold_s=0.25) -> list[RunSpec]:
    """Valve flow tests at Table 3's openings, one run per temperature (default: the damping test's)."""
    tc = test_conditions()
    temps = tc["damping"]["temperatures_C"] if temperatures is None else temperatures
    opens = tc["valve"]["openings_mm"] if openings is None else openings
    return [
        RunSpec(
            "valve",
            temperature_C=float(t),
            openings_mm=tuple(float(o) for o in opens),
            dp_MPa=tuple(float(p) for p in dp_MPa),
            hold_s=float(hold_s),
        )
        for t in temps
    ]


class Valve(Program):
    name = "valve"
    title = "valve flow test: flow against opening and pressure difference on a flow bench (Section 2.2, Table 3)"
    measures = "valve"
    columns = VALVE_OPTIONAL + VALVE_COLUMNS
    required = VALVE_COLUMNS
    marks = ("opening_mm", "dp_MPa", "flow_l_min")
    sample_frames = ("ValveA", "ValveB")
    interlocks = (("dp_MPa", "pressure"),)
    takes = frozenset({"temperatures"})
    bench_columns = ("opening_mm", "dp_MPa", "flow_l_min")
    fit_columns = ("time_s", "opening_mm", "dp_MPa", "flow_l_min", "temperature_C")
    conditions = ("temperature_C",)
    required_conditions = ("temperature_C",)

    def plan(self, *, temperatures=None):
        return valve_plan(temperatures=temperatures)

    def stem(self, spec) -> str:
        return f"valve_T{spec.temperature_C:05.1f}C".replace(".0C", "C")

    def check(self, unit, spec) -> None:
        table = unit.valve.flow_table.opening
        for o in spec.openings_mm:
            if not table[0] * 1e3 <= o <= table[-1] * 1e3:
                raise ProgramError(f"valve opening {o:g} mm is outside the valve table {table[0] * 1e3:g} to "
                                   f"{table[-1] * 1e3:g} mm", condition="openings_mm")
        if not spec.openings_mm or not spec.dp_MPa:
            raise ProgramError("a valve run needs at least one opening and one pressure difference", condition="levels")
        if any(not 0 < p <= unit.gas_spring.max_pressure / 1e6 for p in spec.dp_MPa):
            raise ProgramError(f"valve pressure differences must lie in (0, {unit.gas_spring.max_pressure / 1e6:g}] MPa",
                               condition="dp_MPa")
        if not spec.hold_s > 0:
            raise ProgramError("hold_s must be positive", condition="hold_s")

    def exact_samples(self, spec, rate_hz: float) -> float:
        return spec.hold_s * rate_hz * len(spec.openings_mm) * len(spec.dp_MPa)

    def samples(self, spec, rate_hz: float) -> int:
        return int(round(spec.hold_s * rate_hz)) * len(spec.openings_mm) * len(spec.dp_MPa)

    def length(self, spec) -> tuple[str, str]:
        return (f"hold_s = {spec.hold_s:g} s x {len(spec.openings_mm)} opening(s) x {len(spec.dp_MPa)} pressure "
                f"difference(s)", "hold_s")

    def cycle_of(self, spec, t: float) -> int:
        return int(t / spec.hold_s)

    def signals(self, isu, spec, t, rate_hz, thermal_model):
        from isu_bench.rig.programs.simulation import valve_signals

        return valve_signals(isu, spec, t, rate_hz)


PROGRAM = Valve()
