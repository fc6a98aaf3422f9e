"""The plan file ``plan.json`` (format ``hierplan.plan/1``): dataclasses, writing and reading.

A plan is the outcome of one planning run: its status (``success``, ``no_plan`` or
``timeout``), why it failed (stage and reason), the parameters, per-stage statistics, the
contact states it passes through and, on success, the steps: ``start``, then ``transit`` and
``transfer`` steps, each with the object pose, the finger contacts and the finger and
environment forces (paper §IV-C and eq. 3). ``docs/usage.md`` shows a whole file;
:mod:`hierplan.plan_file.records` lists the fields.

This package is plain data (no geometry, no solvers), so the independent validator
(:mod:`hierplan.validate_plan`) can read plans without the planner's code. Unknown keys are
kept in each record's ``extra`` mapping and written back, so files with extra fields
round-trip.

- :mod:`hierplan.plan_file.records`: the format's name and enumerations, :class:`PlanFileError`
  and the records (:class:`PlanStep`, :class:`FingerContact`, :class:`EnvironmentForce`,
  :class:`StepMotion`, :class:`PlanContact`, :class:`StageStats`, :class:`PlanStats`,
  :class:`Failure`, :class:`PlanParams`).
- :mod:`hierplan.plan_file.document`: :class:`Plan`, the whole file, and its field-by-field
  reader (:meth:`Plan.from_dict`).
- :mod:`hierplan.plan_file.files`: :func:`plan_to_json`, :func:`write_plan`,
  :func:`read_plan` and :func:`strip_timings`.
"""

from hierplan.plan_file.document import Plan
from hierplan.plan_file.files import plan_to_json, read_plan, strip_timings, write_plan
from hierplan.plan_file.records import (
    FORMAT,
    MODES,
    MOTION_TYPES,
    STAGES,
    STATUSES,
    STEP_KINDS,
    EnvironmentForce,
    EnvironmentMode,
    Failure,
    FingerContact,
    MotionType,
    PlanContact,
    PlanFileError,
    PlanParams,
    PlanStats,
    PlanStep,
    Stage,
    StageStats,
    Status,
    StepKind,
    StepMotion,
)

__all__ = [
    "FORMAT",
    "MODES",
    "MOTION_TYPES",
    "STAGES",
    "STATUSES",
    "STEP_KINDS",
    "EnvironmentForce",
    "EnvironmentMode",
    "Failure",
    "FingerContact",
    "MotionType",
    "Plan",
    "PlanContact",
    "PlanFileError",
    "PlanParams",
    "PlanStats",
    "PlanStep",
    "Stage",
    "StageStats",
    "Status",
    "StepKind",
    "StepMotion",
    "plan_to_json",
    "read_plan",
    "strip_timings",
    "write_plan",
]
