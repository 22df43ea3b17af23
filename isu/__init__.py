"""The ``isu`` command line: composes :mod:`rig`, :mod:`identify` and :mod:`reports`.

No package imports this one; it sits on top.
"""
