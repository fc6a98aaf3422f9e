"""Sweeps: many planning (and execution) runs over scenarios, seeds and parameters, on Dask.

``hierplan sweep CONFIG.yaml --out DIR`` (``docs/sweeps.md``) runs every point of a config (a
scenario, a seed, values of the swept parameters; plan, check, simulate) as one task of a Dask
cluster, stores one Parquet row per point as it finishes, and resumes where a stopped run left
off; ``hierplan sweep-report DIR`` summarises the rows; ``hierplan robustness`` executes one
plan in many perturbed worlds on the same machinery; ``hierplan bench`` runs its points through
the same executors, serially by default.

The files, lowest first:

- :mod:`~hierplan.sweep.points`: :class:`Point`, :func:`run_point`, the row, the parameters.
- :mod:`~hierplan.sweep.config`: the config file (:func:`read_config`).
- :mod:`~hierplan.sweep.store`: the rows on disk (:class:`ResultStore`).
- :mod:`~hierplan.sweep.progress`: points done, failed, time left.
- :mod:`~hierplan.sweep.engine`: :class:`SerialExecutor`, :class:`DaskExecutor`,
  :func:`run_sweep`.
- :mod:`~hierplan.sweep.report`: the tables and figures of ``hierplan sweep-report``.
- :mod:`~hierplan.sweep.robustness`: ``hierplan robustness``.
- :mod:`~hierplan.sweep.cli`: the three commands.
"""
