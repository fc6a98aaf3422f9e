"""What the validator judges against and what it reports: tolerances, violations, the report.

:class:`Tolerances` holds the thresholds of every check (residuals relative to the force scale,
penetration depth, contact and point distances, pose and direction agreement, the sampling step
along transfers). A broken rule is a :class:`Violation` (step, check name, message), and
:func:`~hierplan.validate_plan.validate.validate_plan` returns a :class:`ValidationReport`, truthy
when the plan breaks no rule, with the largest residual and penetration it saw.
These are the validator's own bookkeeping; no paper section defines them.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Tolerances:
    """Tolerances of the checks.

    Attributes:
        equilibrium: relative wrench residual (of the force scale; torques also times the
            object's radius).
        friction: relative friction-cone, unilateral and sliding violation.
        force_bound: relative excess over ``max_force``.
        penetration: largest penetration depth (m).
        contact: distance (m) within which points and features count as touching; ``None``
            takes the scenario's ``planner.contact_tolerance``.
        point: distance (m) between a finger's stated point and its ``(edge, s)``, and within
            which two environment points count as one.
        pose: pose agreement (m, rad) with the start and goal and along motions.
        direction: largest angle (rad) between a stated motion direction and the motion's own.
        sample_step: largest vertex travel (m) between samples of a transfer.
    """

    equilibrium: float = 1e-6
    friction: float = 1e-6
    force_bound: float = 1e-6
    penetration: float = 1e-5
    contact: float | None = None
    point: float = 1e-6
    pose: float = 1e-6
    direction: float = 1e-6
    sample_step: float = 2e-4


@dataclass(frozen=True)
class Violation:
    """One rule a plan breaks.

    Attributes:
        step: index of the step (``None`` for the plan as a whole).
        check: the rule's short name (``equilibrium``, ``friction``, ``penetration``, ...).
        message: what is wrong, with the numbers.
    """

    step: int | None
    check: str
    message: str

    def __str__(self) -> str:
        where = "plan" if self.step is None else f"step {self.step}"
        return f"{where}: {self.check}: {self.message}"


@dataclass
class ValidationReport:
    """The result of :func:`validate_plan`; truthy when the plan breaks no rule.

    Attributes:
        violations: every rule broken.
        steps: number of steps checked.
        max_equilibrium_residual: largest relative wrench residual seen.
        max_penetration: largest penetration depth seen (m), over poses and motion samples.
        samples: poses checked for penetration.
        lp_checks: stabilisability linear programs solved.
    """

    violations: list[Violation] = field(default_factory=list)
    steps: int = 0
    max_equilibrium_residual: float = 0.0
    max_penetration: float = 0.0
    samples: int = 0
    lp_checks: int = 0

    def __bool__(self) -> bool:
        return not self.violations

    def add(self, step: int | None, check: str, message: str) -> None:
        self.violations.append(Violation(step, check, message))

    def summary(self) -> str:
        if self:
            return (
                f"valid: {self.steps} steps; largest relative wrench residual "
                f"{self.max_equilibrium_residual:.2g}, largest penetration "
                f"{self.max_penetration:.2g} m over {self.samples} poses; "
                f"{self.lp_checks} stabilisability LPs"
            )
        return f"invalid: {len(self.violations)} violation(s) in {self.steps} steps"
