"""Physics of the in-arm hydropneumatic suspension unit, one module per sub-model.

Every function is a pure, vectorised function in SI units. Inputs come first, the unit's
coefficients next as named arguments, options keyword-only. Each docstring names the
equation of Yang et al. (2016) it implements and says where it departs from the paper.

The damper and valve functions use only arithmetic and numpy ufuncs (``sqrt``, ``abs``,
``sign``, ``tanh``), so that :mod:`isu_bench.identify` can call the very same functions with casadi
symbols: the twin and the fit cannot drift apart.

Reference
---------
[1] C. Yang, X. Gao, Z. Liu, L. Cai, Q. Cheng, C. Zhang, "Modeling and analysis of the
    vibration characteristics of a new type of in-arm hydropneumatic suspension of a
    tracked vehicle", Journal of Vibroengineering 18(8), 2016. DOI 10.21595/jve.2016.16800
"""
