"""The choices of ``isu identify fit``'s settings, once for the fit and the command line.

Plain tuples with no imports, so that the command line can offer them (``--help``, argparse's
``choices``) without loading numpy or casadi.
"""

CV_SOURCES = ("auto", "valve-runs", "unit", "none")  # what pins the damper's scale (--cv-source)
SPRING_SOURCES = ("auto", "stiffness-runs", "unit", "none")  # the spring the damper fit takes out (--spring)
FRICTION_MODES = ("fit", "unit", "none")  # the seal friction in the damper fit (--friction)
GENERIC_MODELS = ("piecewise", "digressive")  # the registry's damper models for any damper (no unit needed)
# the damper model (--model): a registry name, or auto (every applicable one, the best by BIC)
MODEL_CHOICES = ("auto", "isu-vane", *GENERIC_MODELS)
TEMPERATURE_BIN_K = 5.0  # width of a temperature bin (--temperature-bin-k), the fit's and the dyno sheet's
STROKE_ZERO = ("mean", "first", "none")  # the stroke's zero (--stroke-zero)
