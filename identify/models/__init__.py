"""The models of the force, one module per model, each an entry of :mod:`isu_bench.identify.models.registry`.

- :mod:`isu_bench.identify.models.vane`: the ISU's vane damper, Eq. (43) (``isu-vane``), with
  :mod:`isu_bench.identify.models.vane_summary` (what its fit derives for fit.json) and
  :mod:`isu_bench.identify.models.separation` (the spring and stops the ISU's damper fit takes out);
- :mod:`isu_bench.identify.models.valve`: the proportional valve's c_v against opening, Eq. (38)
  (``valve``);
- :mod:`isu_bench.identify.models.spring`: the two-chamber gas spring, Eq. (10)-(19) (``gas-spring``),
  with :mod:`isu_bench.identify.models.spring_model` (its residual and the twin's reference state) and
  :mod:`isu_bench.identify.models.spring_summary`;
- :mod:`isu_bench.identify.models.piecewise`, :mod:`isu_bench.identify.models.digressive`: generic damper laws for
  any damper (``piecewise``, ``digressive``), around :mod:`isu_bench.identify.models.generic` (the offset,
  stiffness and friction every generic model adds, the estimator per setting and temperature)
  and :mod:`isu_bench.identify.models.generic_summary`;
- :mod:`isu_bench.identify.models.lag`, :mod:`isu_bench.identify.models.maxwell`,
  :mod:`isu_bench.identify.models.bouc_wen`, :mod:`isu_bench.identify.models.spencer`: dynamic damper
  models (``lag``, ``maxwell``, ``bouc-wen``, ``spencer``; a state carried from sample to sample, loops
  rather than curves), around :mod:`isu_bench.identify.models.dynamic` (the backbone, the runs, the
  parameters' laws of the current, the estimator, free-run prediction).

A model states its residual once (:class:`isu_bench.identify.core.problem.Structure`), its parameters
with units and bounds, its estimator and its summary; the core fits it. A new model is a new
module and one line of :data:`~isu_bench.identify.models.registry.MODULES`, and touches nothing else
(the registry's notes give the contract). :mod:`isu_bench.identify.models.engineering` derives what an
engineer compares of any damper fit: equivalent damping and forces at stated speeds.

May import: :mod:`isu_bench.identify.core`, :mod:`isu_bench.identify.io`, :mod:`isu_bench.identify.errors`, :mod:`isu_bench.rig`
(the twin's own model functions, so the fit and the twin cannot drift apart). Not
:mod:`isu_bench.identify.fit`, :mod:`isu_bench.identify.tables` or the command line.
"""
