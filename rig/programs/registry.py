"""The registry of bench programs: one entry per program, looked up by name, its module imported on first use.

The table :data:`PROGRAMS` names the module that defines each program (as ``PROGRAM``, a
:class:`isu_bench.rig.programs.base.Program`); the module is imported only when the entry is
asked for, as python-can's interface registry does, so that listing the names (the command
line's ``--help`` and choices) loads nothing of numpy. A new program is a new module and one
line here (docs/adding-a-program.md).

This module is the one place that knows the programs by name: everything else asks the entry
(:func:`get`), or asks here which program runs a file (:func:`infer`), which programs measure
what (:func:`measuring`) and what a plan holds (:func:`plan_for`).
"""

from __future__ import annotations

from importlib import import_module

from isu_bench.rig.errors import ProgramError

PROGRAMS: dict[str, str] = {
    "damping": "isu_bench.rig.programs.damping",
    "stiffness": "isu_bench.rig.programs.stiffness",
    "valve": "isu_bench.rig.programs.valve",
}
PAPER = "paper"  # a plan, not a program: every program's plan at the paper's test conditions (Section 4.1)
DEFAULT = "damping"  # the program of a run that neither states one nor holds another's columns
MEASURES = ("damper", "spring", "valve")  # what a program's runs measure: the kinds of model that describe them
PLAN_CONDITIONS = {  # a plan's conditions (a program's plan() keywords), and how a refusal names them
    "temperatures": "oil temperatures", "currents": "control currents", "precharges": "main pre-charges",
    "frequencies": "frequencies", "amplitude_mm": "an amplitude", "cycles": "a cycle count",
}


def names() -> tuple[str, ...]:
    """The programs' names, in the registry's order."""
    return tuple(PROGRAMS)


def plans() -> tuple[str, ...]:
    """What a session or a simulation can run: every program, and :data:`PAPER` (all of them at the paper's conditions)."""
    return (*PROGRAMS, PAPER)


def get(name: str):
    """The program called ``name``; a :class:`ProgramError` names the valid ones."""
    try:
        module = PROGRAMS[name]
    except (KeyError, TypeError):
        raise ProgramError(f"program {name!r} is not one of {', '.join(PROGRAMS)}", condition="program") from None
    program = import_module(module).PROGRAM
    if program.name != name:  # pragma: no cover - a mistake in the table above
        raise RuntimeError(f"{module} defines program {program.name!r}, not {name!r}")
    return program


def all_programs() -> list:
    """Every program, in the registry's order."""
    return [get(name) for name in PROGRAMS]


def measuring(kind: str) -> tuple[str, ...]:
    """The programs whose runs measure ``kind`` (``damper``, ``spring``, ``valve``): what models of that kind describe."""
    return tuple(p.name for p in all_programs() if p.measures == kind)


def runs_of(runs, names) -> list:
    """The runs (anything with a ``program`` name: run files, records) whose program is one of ``names``."""
    wanted = set(names)
    return [r for r in runs if r.program in wanted]


def infer(columns) -> str:
    """The program of a run that does not state one: the program whose marking columns it holds, else :data:`DEFAULT`."""
    present = set(columns)
    for program in all_programs():
        if present & set(program.marks):
            return program.name
    return DEFAULT


def plan_for(name: str, **given) -> list:
    """The runs a program (or :data:`PAPER`) takes with the conditions given (None: the paper's, Section 4.1).

    ``given`` are plan conditions (:data:`PLAN_CONDITIONS`); one the
    program has no use for is refused, naming it, so that a plan is never silently other than
    asked. :data:`PAPER` takes none.
    """
    given = {k: v for k, v in given.items() if v is not None}
    unknown = sorted(set(given) - set(PLAN_CONDITIONS))
    if unknown:
        raise ValueError(f"not a plan condition: {', '.join(unknown)}")
    if name == PAPER:
        if given:
            raise ProgramError(f"the {PAPER} program is every test of Section 4.1 at the paper's conditions; it takes no "
                               f"{', '.join(PLAN_CONDITIONS[k] for k in sorted(given))}", condition=sorted(given)[0])
        return [spec for program in all_programs() for spec in program.plan()]
    if name not in PROGRAMS:
        raise ProgramError(f"program {name!r}: valid programs are {', '.join(plans())}", condition="program")
    program = get(name)
    extra = sorted(set(given) - program.takes)
    if extra:
        raise ProgramError(f"the {name} program takes no {', '.join(PLAN_CONDITIONS[e] for e in extra)}",
                           condition=extra[0])
    return program.plan(**given)
