"""The models of the force, one module per model, each an entry of :mod:`identify.models.registry`.

- :mod:`identify.models.vane`: the ISU's vane damper, Eq. (43) (``isu-vane``), with
  :mod:`identify.models.vane_summary` (what its fit derives for fit.json) and
  :mod:`identify.models.separation` (the spring and stops the ISU's damper fit takes out);
- :mod:`identify.models.valve`: the proportional valve's c_v against opening, Eq. (38)
  (``valve``);
- :mod:`identify.models.spring`: the two-chamber gas spring, Eq. (10)-(19) (``gas-spring``),
  with :mod:`identify.models.spring_model` (its residual and the twin's reference state) and
  :mod:`identify.models.spring_summary`;
- :mod:`identify.models.piecewise`, :mod:`identify.models.digressive`: generic damper laws for
  any damper (``piecewise``, ``digressive``), around :mod:`identify.models.generic` (the offset,
  stiffness and friction every generic model adds, the estimator per setting and temperature)
  and :mod:`identify.models.generic_summary`.

A model states its residual once (:class:`identify.core.problem.Structure`), its parameters
with units and bounds, its start values and its summary; the core fits it. A new model is a new
module and one :func:`~identify.models.registry.register` call, and touches nothing else.

May import: :mod:`identify.core`, :mod:`identify.io`, :mod:`identify.errors`, :mod:`rig`
(the twin's own model functions, so the fit and the twin cannot drift apart). Not
:mod:`identify.fit`, :mod:`identify.tables` or the command line.
"""
