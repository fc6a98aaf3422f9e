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


@dataclass(frozen=True)
class SmallestMargin:
    """The smallest margin of one kind over a plan's steps, and where it is.

    Attributes:
        kind: ``friction`` (``1 - |f_t| / (mu f_n)`` of a sticking contact), ``force``
            (``1 - |f| / max_force`` of a finger) or ``k`` (eq. (3)'s ``k / (m g)`` of a
            non-prehensile transfer).
        value: the margin.
        step: the step's index.
        where: the contact (``finger 0``, ``table``) or ``motion``.
    """

    kind: str
    value: float
    step: int
    where: str

    def __str__(self) -> str:
        unit = " m g" if self.kind == "k" else ""
        return f"{self.kind} {self.value:.3f}{unit} (step {self.step}, {self.where})"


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
        step_margins: per step, its margins computed from its stored forces (``friction``,
            ``force``, ``k``; ``None`` where nothing counts).
        smallest: the smallest margin of each kind over the steps (:class:`SmallestMargin`).
    """

    violations: list[Violation] = field(default_factory=list)
    steps: int = 0
    max_equilibrium_residual: float = 0.0
    max_penetration: float = 0.0
    samples: int = 0
    lp_checks: int = 0
    step_margins: dict[int, dict[str, float | None]] = field(default_factory=dict)
    smallest: dict[str, SmallestMargin] = field(default_factory=dict)

    def margin(self, step: int, kind: str, value: float, where: str) -> None:
        """Records a margin of ``step``, keeping the step's and the plan's smallest."""
        m = self.step_margins.setdefault(step, {"friction": None, "force": None, "k": None})
        if m[kind] is None or value < m[kind]:
            m[kind] = value
        best = self.smallest.get(kind)
        if best is None or value < best.value:
            self.smallest[kind] = SmallestMargin(kind, value, step, where)

    def margins_summary(self) -> str:
        """``smallest margins: friction 0.200 (step 3, finger 0), ...`` (empty without any)."""
        parts = [str(self.smallest[k]) for k in ("friction", "force", "k") if k in self.smallest]
        return "smallest margins: " + ", ".join(parts) if parts else ""

    def __bool__(self) -> bool:
        return not self.violations

    def add(self, step: int | None, check: str, message: str) -> None:
        self.violations.append(Violation(step, check, message))

    def summary(self) -> str:
        if self:
            margins = self.margins_summary()
            return (
                f"valid: {self.steps} steps; largest relative wrench residual "
                f"{self.max_equilibrium_residual:.2g}, largest penetration "
                f"{self.max_penetration:.2g} m over {self.samples} poses; "
                f"{self.lp_checks} stabilisability LPs" + (f"; {margins}" if margins else "")
            )
        return f"invalid: {len(self.violations)} violation(s) in {self.steps} steps"
