"""Plan execution in a Drake ``MultibodyPlant`` (paper IV-D).

- :mod:`hierplan.execution.plant`: the planar plant of a scenario.
- :mod:`hierplan.execution.plan_reader`: reading ``hierplan.plan/1`` files.
- :mod:`hierplan.execution.controller`: the plan-following controller (a ``LeafSystem``).
- :mod:`hierplan.execution.routes`: finger routes around the object for transits.
- :mod:`hierplan.execution.simulate`: :func:`simulate` and :class:`ExecutionResult`.

Importing this package does not import Drake; import the submodules.
"""
