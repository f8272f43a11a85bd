"""Work counters of the translator: a step budget per stage, and the planner's clock.

Every stage of :func:`secmarl.ltl.translate` whose work is not bounded by the size of its
result counts its elementary steps on a :class:`Work` (the VWAA's transition products and
dominance checks; the GBA products count on :class:`secmarl.ltl.gba.Products`).  Past
``limit`` steps it raises :class:`~secmarl.errors.TranslationBudgetError` naming the stage;
every :data:`CLOCK_EVERY` steps it reads the clock of the active
:class:`~secmarl.util.budget.Budget` (``secmarl plan --timeout``), so a translation inside a
planning run stops with :class:`~secmarl.errors.BudgetExceededError` once the run is out of
time.  Without an active budget the clock is never read.

Examples
--------
>>> w = Work("vwaa", 10, "VWAA construction")
>>> w.charge(4); w.done
4
>>> try:
...     w.charge(7)
... except Exception as err:
...     print(type(err).__name__, err.stage, err.size, err.limit)
TranslationBudgetError vwaa 11 10
"""

from __future__ import annotations

from secmarl.errors import TranslationBudgetError
from secmarl.util.budget import current

__all__ = ["Work", "CLOCK_EVERY", "clock"]

CLOCK_EVERY = 4096
"""Steps between two readings of the clock (a step is one transition product or comparison)."""


class Work:
    """``done`` steps of one stage against ``limit`` (``None``: no limit) and the clock."""

    __slots__ = ("stage", "limit", "what", "done", "size", "_budget", "_next")

    def __init__(self, stage: str, limit: int | None, what: str) -> None:
        self.stage = stage
        self.limit = limit
        self.what = what
        self.done = 0
        self.size = 0  # states built so far, for the timeout message (set by the stage)
        budget = current()
        self._budget = budget if budget is not None and budget.timeout is not None else None
        self._next = CLOCK_EVERY

    def charge(self, steps: int) -> None:
        """Count ``steps`` more steps; raise once over the limit or out of time."""
        self.done += steps
        if self.limit is not None and self.done > self.limit:
            raise TranslationBudgetError(
                f"the {self.what} exceeds the work budget of {self.limit} steps "
                f"({self.stage} stage, {self.done} steps); raise --max-states or simplify "
                "the formula",
                stage=self.stage,
                size=self.done,
                limit=self.limit,
            )
        if self._budget is not None and self.done >= self._next:
            self._next = self.done + CLOCK_EVERY
            self._budget.check_time(f"translation ({self.stage})", self.size, "states built")


def clock(stage: str, size: int = 0, what: str = "states reached") -> None:
    """Read the active budget's clock now (between the steps of a long stage)."""
    budget = current()
    if budget is not None and budget.timeout is not None:
        budget.check_time(f"translation ({stage})", size, what)
