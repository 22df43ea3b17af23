"""The choices of ``isu identify fit``'s settings, once for the fit and the command line.

Plain tuples with no imports, so that the command line can offer them (``--help``, argparse's
``choices``) without loading numpy or casadi. The models (``--model``) and the programs
(``--program``) are their registries' to list: :func:`isu_bench.identify.models.registry.model_choices`
and :func:`isu_bench.rig.programs.registry.names`, as light.
"""

CV_SOURCES = ("auto", "valve-runs", "unit", "none")  # what pins the damper's scale (--cv-source)
SPRING_SOURCES = ("auto", "stiffness-runs", "unit", "none")  # the spring the damper fit takes out (--spring)
FRICTION_MODES = ("fit", "unit", "none")  # the seal friction in the damper fit (--friction)
TEMPERATURE_BIN_K = 5.0  # width of a temperature bin (--temperature-bin-k), the fit's and the dyno sheet's
STROKE_ZERO = ("mean", "first", "none")  # the stroke's zero (--stroke-zero)
