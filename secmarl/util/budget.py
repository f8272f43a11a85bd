"""Work budgets: stop a stage that blows up with a clean error instead of running until killed.

A :class:`Budget` (``--max-states N``, ``--timeout SECONDS`` on ``secmarl plan``) is made active
for a block with :func:`budget_scope`; the search loops of the planners call
:func:`current` once and then ``budget.check(stage, size)`` per expanded node; stages with few,
long steps (a transition QP, a translation stage) read the clock with :func:`check_time`, and
the LTL translator lowers its own state budget with :func:`state_limit`.  Exceeding it
raises :class:`~secmarl.errors.BudgetExceededError` (an input error: exit code 2) naming the
stage and the size reached.  Without an active budget ``current()`` is ``None`` and the loops
pay nothing.  A context variable (not an argument) carries it, so library entry points keep
their signatures and any stage (translation, product, search) can honour it.

Examples
--------
>>> with budget_scope(Budget(max_states=10)) as b:
...     current() is b
True
>>> current() is None
True
>>> try:
...     Budget(max_states=10).check("search", 11)
... except Exception as err:
...     print(err)
--max-states: search: 11 states reached, above the budget of 10 (raise --max-states ...)
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from collections.abc import Iterator

from secmarl.errors import BudgetExceededError

__all__ = ["Budget", "budget_scope", "current", "check_time", "state_limit"]

_ACTIVE: contextvars.ContextVar[Budget | None] = contextvars.ContextVar(
    "secmarl_budget", default=None
)


class Budget:
    """At most ``max_states`` states per stage and ``timeout`` seconds in all (``None``: no limit).

    The clock starts when the budget is made active (:func:`budget_scope`) or built.
    """

    __slots__ = ("max_states", "timeout", "_start", "_deadline", "_calls")

    def __init__(self, max_states: int | None = None, timeout: float | None = None) -> None:
        self.max_states = max_states
        self.timeout = timeout
        self.restart()

    def restart(self) -> None:
        """Start the clock now."""
        self._start = time.monotonic()
        self._deadline = None if self.timeout is None else self._start + self.timeout
        self._calls = 0

    @property
    def elapsed(self) -> float:
        """Seconds since the clock started."""
        return time.monotonic() - self._start

    def check(self, stage: str, size: int) -> None:
        """Raise :class:`BudgetExceededError` if ``size`` or the elapsed time is over budget.

        The clock is read every 256 calls only (cheap enough for a per-node call).
        """
        if self.max_states is not None and size > self.max_states:
            raise BudgetExceededError(
                f"{stage}: {size} states reached, above the budget of {self.max_states} "
                "(raise --max-states or simplify the scenario)",
                stage=stage,
                field="--max-states",
            )
        self._calls += 1
        if self._deadline is not None and self._calls & 255 == 0:
            self.check_time(stage, size)

    def check_time(self, stage: str, size: int = 0, what: str = "states reached") -> None:
        """Check the clock now (between stages, or in loops with few, long iterations)."""
        if self._deadline is not None and time.monotonic() > self._deadline:
            raise BudgetExceededError(
                f"{stage}: stopped after {self.elapsed:.1f} s (timeout {self.timeout:g} s) "
                f"with {size} {what}",
                stage=stage,
                field="--timeout",
            )


def current() -> Budget | None:
    """The active budget, or ``None``."""
    return _ACTIVE.get()


def check_time(stage: str, size: int = 0, what: str = "states reached") -> None:
    """Check the active budget's clock now (no-op without an active budget or timeout).

    For stages with few, long iterations (one QP, one translation step) that cannot afford to
    wait for :meth:`Budget.check`'s every-256th-call clock reading.
    """
    budget = _ACTIVE.get()
    if budget is not None and budget._deadline is not None:
        budget.check_time(stage, size, what)


def state_limit(default: int | None) -> int | None:
    """``default`` lowered to the active budget's ``max_states`` (``None``: no limit).

    A stage with its own size limit (the LTL translator's state budget) uses this so that
    ``--max-states`` bounds it too.
    """
    budget = _ACTIVE.get()
    if budget is None or budget.max_states is None:
        return default
    return budget.max_states if default is None else min(default, budget.max_states)


@contextlib.contextmanager
def budget_scope(budget: Budget | None, *, restart: bool = True) -> Iterator[Budget | None]:
    """Make ``budget`` active inside the block; ``None`` disables.

    The clock restarts unless ``restart=False`` (resume a budget whose clock already runs, e.g.
    for a later stage of the same command).
    """
    if budget is not None and restart:
        budget.restart()
    token = _ACTIVE.set(budget)
    try:
        yield budget
    finally:
        _ACTIVE.reset(token)
